#include "whvs/synth/sensor_effects.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "whvs/core/error.h"

namespace whvs {
namespace {

using synth_random::Gaussian;
using synth_random::SplitMix;
using synth_random::Uniform01;

constexpr double kDropRadiusMin = 0.7, kDropRadiusMax = 3.0;     // px
constexpr double kDropRadianceMin = 0.3, kDropRadianceMax = 1.5;  // x the horizon sky

// clamp(lround(dn), 0, max_code) without the libm call: lround rounds half away from zero,
// so every dn < 0.5 (and NaN) gives 0, and dn >= 0 gives its integer part plus one when the
// exact fraction dn - k is at least 1/2.
inline long RoundToCode(double dn, long max_code) {
  if (!(dn >= 0)) return 0;
  if (dn >= double(max_code)) return max_code;
  const long k = static_cast<long>(dn);
  return k + (dn - static_cast<double>(k) >= 0.5);
}

// The per-pixel encoding loop of EncodeSensor, writing pixels of type T.
template <typename T>
void EncodePixels(const cv::Mat& radiance, const SensorEncoding& e, const std::vector<double>& lut, cv::Mat* image) {
  const int W = radiance.cols, H = radiance.rows;
  const int kLut = int(lut.size()) - 1;
  const long max_code = (1l << e.bits) - 1;
  const int shift = e.bits == 8 ? 0 : 16 - e.bits;
  const double read = e.bits == 8 ? e.read_noise_dn : e.read_noise_dn * double(max_code) / 255.0;
  const uint64_t base = e.noise_key;
#pragma omp parallel for schedule(static)
  for (int v = 0; v < H; ++v) {
    const float* in = radiance.ptr<float>(v);
    T* row = image->ptr<T>(v);
    for (int u = 0; u < W; ++u) {
      const size_t i = size_t(v) * W + u;
      const double lin = e.exposure * in[u];
      const double electrons = lin * e.full_well;
      const double noisy = electrons + std::sqrt(std::max(electrons, 0.0)) * Gaussian(base ^ (2 * i));
      const double x = std::clamp(noisy / e.full_well, 0.0, 1.0) * kLut;
      const int k = std::min(int(x), kLut - 1);
      const double enc = lut[k] + (x - k) * (lut[k + 1] - lut[k]);
      const double dn = enc + read * Gaussian(base ^ (2 * i + 1));
      row[u] = static_cast<T>(RoundToCode(dn, max_code) << shift);
    }
  }
}

}  // namespace

void AddSprayDrops(cv::Mat* radiance, double density, uint64_t seed) {
  WHVS_CHECK(radiance->type() == CV_32FC1, "AddSprayDrops: expected a CV_32FC1 radiance image");
  if (!(density > 0)) return;
  const int W = radiance->cols, H = radiance->rows;
  // Mean disk area for r uniform in [a, b]: pi (b^3 - a^3) / (3 (b - a)).
  const double a = kDropRadiusMin, b = kDropRadiusMax;
  const double mean_area = M_PI * (b * b * b - a * a * a) / (3 * (b - a));
  const long n = std::lround(density * double(W) * H / mean_area);
  const uint64_t key = SplitMix(seed);
  for (long k = 0; k < n; ++k) {
    const uint64_t q = key + 4 * uint64_t(k);
    const double cx = Uniform01(SplitMix(q)) * W - 0.5, cy = Uniform01(SplitMix(q + 1)) * H - 0.5;
    const double r = a + (b - a) * Uniform01(SplitMix(q + 2));
    const double peak = kDropRadianceMin + (kDropRadianceMax - kDropRadianceMin) * Uniform01(SplitMix(q + 3));
    const int u0 = std::max(0, int(std::floor(cx - r - 0.5))), u1 = std::min(W - 1, int(std::ceil(cx + r + 0.5)));
    const int v0 = std::max(0, int(std::floor(cy - r - 0.5))), v1 = std::min(H - 1, int(std::ceil(cy + r + 0.5)));
    for (int v = v0; v <= v1; ++v) {
      float* row = radiance->ptr<float>(v);
      for (int u = u0; u <= u1; ++u) {
        // Soft edge: 1 inside r - 0.5, 0 outside r + 0.5, smoothstep between (1/2 at r).
        const double t = std::clamp((std::hypot(u - cx, v - cy) - (r - 0.5)), 0.0, 1.0);
        const double w = 1 - t * t * (3 - 2 * t);
        row[u] += float(peak * w);
      }
    }
  }
}

void GaussianDefocus(cv::Mat* radiance, double sigma) {
  WHVS_CHECK(radiance->type() == CV_32FC1, "GaussianDefocus: expected a CV_32FC1 radiance image");
  if (!(sigma > 0)) return;
  cv::Mat out;
  cv::GaussianBlur(*radiance, out, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT_101);
  out.copyTo(*radiance);
}

cv::Mat MotionBlurKernel(double length_px, double angle_deg) {
  if (!(length_px > 0)) return cv::Mat(1, 1, CV_32FC1, cv::Scalar(1.0f));
  const double th = angle_deg * M_PI / 180.0;
  const double dx = std::cos(th), dy = std::sin(th);
  const int R = int(std::ceil(0.5 * length_px)) + 1;
  cv::Mat k(2 * R + 1, 2 * R + 1, CV_64FC1, cv::Scalar(0.0));
  const int n = std::max(2, int(std::ceil(4 * length_px)));
  for (int s = 0; s < n; ++s) {
    // Midpoints of n equal parts of the segment (symmetric about the centre).
    const double t = length_px * ((s + 0.5) / n - 0.5);
    const double x = R + t * dx, y = R + t * dy;
    const int ix = int(std::floor(x)), iy = int(std::floor(y));
    const double fx = x - ix, fy = y - iy;
    k.at<double>(iy, ix) += (1 - fx) * (1 - fy);
    k.at<double>(iy, ix + 1) += fx * (1 - fy);
    k.at<double>(iy + 1, ix) += (1 - fx) * fy;
    k.at<double>(iy + 1, ix + 1) += fx * fy;
  }
  k /= cv::sum(k)[0];
  cv::Mat kf;
  k.convertTo(kf, CV_32FC1);
  return kf;
}

void MotionBlur(cv::Mat* radiance, double length_px, double angle_deg) {
  WHVS_CHECK(radiance->type() == CV_32FC1, "MotionBlur: expected a CV_32FC1 radiance image");
  if (!(length_px > 0)) return;
  cv::Mat out;
  cv::filter2D(*radiance, out, CV_32F, MotionBlurKernel(length_px, angle_deg), cv::Point(-1, -1), 0,
               cv::BORDER_REFLECT_101);
  out.copyTo(*radiance);
}

cv::Mat EncodeSensor(const cv::Mat& radiance, const SensorEncoding& e) {
  WHVS_CHECK(radiance.type() == CV_32FC1 && radiance.isContinuous(),
             "EncodeSensor: expected a continuous CV_32FC1 radiance image");
  WHVS_CHECK(e.bits == 8 || e.bits == 10 || e.bits == 12 || e.bits == 16, "EncodeSensor: bits must be 8, 10, 12 or 16");
  // Gamma encoding by table: max_code x^(1/gamma) on kLut + 1 knots, linear in between
  // (8 bits: error < 0.05 DN above 1% of full scale; up to ~1 DN in the darkest 0.05%).
  const int kLut = e.bits == 8 ? 4096 : 65536;
  const double full = double((1l << e.bits) - 1);
  std::vector<double> lut(size_t(kLut) + 1);
  for (int k = 0; k <= kLut; ++k) lut[k] = full * std::pow(double(k) / kLut, 1.0 / e.gamma);
  cv::Mat image(radiance.size(), e.bits == 8 ? CV_8UC1 : CV_16UC1);
  if (e.bits == 8) {
    EncodePixels<uint8_t>(radiance, e, lut, &image);
  } else {
    EncodePixels<uint16_t>(radiance, e, lut, &image);
  }
  return image;
}

cv::Mat BayerRoundTrip(const cv::Mat& image, int bits, double wb_r, double wb_b) {
  const bool eight = image.type() == CV_8UC1;
  WHVS_CHECK(eight ? bits == 8 : (image.type() == CV_16UC1 && bits > 8 && bits <= 16),
             "BayerRoundTrip: expected CV_8UC1 with 8 bits or CV_16UC1 with 10-16 bits");
  const int shift = eight ? 0 : 16 - bits;
  const long max_code = (1l << bits) - 1;
  const double full = double(max_code << shift);  // stored value of full scale
  const double gain[2][2] = {{1.0 / wb_r, 1.0}, {1.0, 1.0 / wb_b}};  // RGGB: [row parity][column parity]
  cv::Mat mosaic(image.size(), CV_16UC1);
  for (int v = 0; v < image.rows; ++v) {
    uint16_t* out = mosaic.ptr<uint16_t>(v);
    for (int u = 0; u < image.cols; ++u) {
      const double s = (eight ? image.at<uint8_t>(v, u) : image.at<uint16_t>(v, u)) / full;
      out[u] = cv::saturate_cast<uint16_t>(s * gain[v & 1][u & 1] * 65535.0);
    }
  }
  // OpenCV names Bayer patterns by the second row's second and third pixels: R at (0, 0)
  // (RGGB) is its BayerBG.
  cv::Mat bgr;
  cv::demosaicing(mosaic, bgr, cv::COLOR_BayerBG2BGR);
  cv::Mat result(image.size(), image.type());
  for (int v = 0; v < image.rows; ++v) {
    const cv::Vec3w* in = bgr.ptr<cv::Vec3w>(v);
    for (int u = 0; u < image.cols; ++u) {
      const double y = (0.299 * wb_r * in[u][2] + 0.587 * in[u][1] + 0.114 * wb_b * in[u][0]) / 65535.0;
      const long code = std::clamp(std::lround(y * double(max_code)), 0l, max_code);
      if (eight) {
        result.at<uint8_t>(v, u) = uint8_t(code);
      } else {
        result.at<uint16_t>(v, u) = uint16_t(code << shift);
      }
    }
  }
  return result;
}

cv::Mat JpegRoundTrip(const cv::Mat& image, int quality) {
  WHVS_CHECK(image.type() == CV_8UC1, "JpegRoundTrip: expected an 8-bit grey image");
  WHVS_CHECK(quality >= 1 && quality <= 100, "JpegRoundTrip: quality must be in [1, 100], got ", quality);
  std::vector<uchar> buffer;
  WHVS_CHECK(cv::imencode(".jpg", image, buffer, {cv::IMWRITE_JPEG_QUALITY, quality}), "JPEG encoding failed");
  cv::Mat decoded = cv::imdecode(buffer, cv::IMREAD_GRAYSCALE);
  WHVS_CHECK(!decoded.empty() && decoded.size() == image.size(), "JPEG decoding failed");
  return decoded;
}

}  // namespace whvs
