// Image-space effects of the synthetic cameras: spray drops on the lenses, defocus and
// motion blur of the linear radiance, the sensor's encoding (exposure, shot noise, gamma,
// read noise, quantization to 8-16 bits), the colour-filter-array round trip and the JPEG
// round trip. Each is a plain function of its inputs (deterministic for a given seed), so
// the renderer composes them in the physical order and tests check each on a known answer.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>

namespace whvs {
namespace synth_random {

// Counter-based random numbers: deterministic per (seed, stream, index), thread-safe.
inline uint64_t SplitMix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
// Uniform in (0, 1) from the top 53 bits of a hash.
inline double Uniform01(uint64_t h) { return ((h >> 11) + 0.5) * (1.0 / 9007199254740992.0); }
// Unit normal deviate for sensor noise: Irwin-Hall sum of four 16-bit uniforms from one
// hash (variance 1, tails cut at 3.5 sigma; cheaper than Box-Muller by ~5x per pixel).
inline double Gaussian(uint64_t key) {
  const uint64_t h = SplitMix(key);
  const double s = double(h & 0xFFFF) + double((h >> 16) & 0xFFFF) + double((h >> 32) & 0xFFFF) + double(h >> 48);
  return (s * (1.0 / 65536.0) + 2.0 / 65536.0 - 2.0) * 1.7320508075688772;
}

}  // namespace synth_random

// Adds spray / rain drops to a linear radiance image (CV_32FC1): soft disks of radius
// uniform in [0.7, 3] px (edge ramp 1 px wide, centred on the radius) and peak radiance
// uniform in [0.3, 1.5] (horizon sky = 1), centres uniform over the image, as many as cover
// `density` of the pixels on average. density <= 0 adds nothing.
void AddSprayDrops(cv::Mat* radiance, double density, uint64_t seed);

// Gaussian blur of standard deviation sigma px (a defocused lens) of a CV_32FC1 image,
// mirrored borders; sigma <= 0 leaves it unchanged.
void GaussianDefocus(cv::Mat* radiance, double sigma);

// The normalized line kernel of a motion blur of length_px along angle_deg (0 = image +x,
// 90 = image +y): the segment's points (4 per px) splatted bilinearly, symmetric about the
// centre. length_px <= 0 gives the 1x1 identity.
cv::Mat MotionBlurKernel(double length_px, double angle_deg);

// Motion blur of a CV_32FC1 image with MotionBlurKernel, mirrored borders.
void MotionBlur(cv::Mat* radiance, double length_px, double angle_deg);

// The sensor's encoding of one image.
struct SensorEncoding {
  double exposure = 1;      // linear radiance -> fraction of full well
  double full_well = 12000; // electrons at saturation (shot noise)
  double gamma = 2.2;       // encoding gamma
  double read_noise_dn = 0; // read noise in 8-bit DN of full scale
  int bits = 8;             // 8 (CV_8UC1) or 10, 12, 16 (CV_16UC1, shifted to the top bits)
  uint64_t noise_key = 0;   // seeds the per-pixel noise (pixel i uses keys 2i and 2i + 1)
};

// Exposure, shot noise (Gaussian with the Poisson variance), gamma encoding (a table of
// 4097 knots for 8 bits, 65537 above), read noise, rounding to `bits` and clipping to full
// scale. Above 8 bits the values 0..2^bits - 1 are shifted left by 16 - bits.
cv::Mat EncodeSensor(const cv::Mat& radiance, const SensorEncoding& e);

// Colour-filter-array round trip of an encoded grey image (CV_8UC1, or CV_16UC1 holding
// `bits` bits in the top bits): the grey value as luminance, an RGGB mosaic (R at even rows
// and columns) with the channel gains 1 / wb_r, 1, 1 / wb_b (16-bit, clipped at full
// scale), bilinear demosaicing (OpenCV), white balance by wb_r, wb_b, back to grey
// (0.299 R + 0.587 G + 0.114 B) and requantized to `bits`.
cv::Mat BayerRoundTrip(const cv::Mat& image, int bits, double wb_r, double wb_b);

// JPEG encode / decode round trip of a CV_8UC1 image at quality 1..100.
cv::Mat JpegRoundTrip(const cv::Mat& image, int quality);

}  // namespace whvs
