// Which pixels of a stereo frame see the sea surface: the cues of the automatic sea mask of
// `whvs reconstruct` (pipeline/frame_reconstructor.cc combines them; each can be measured
// alone on synthetic scenes with a true sea mask, `whvs synth` gt/sea/).
//   motion   The sea moves; rocks, land, piers, a ship's deck and railing seen from cameras on
//            the ship do not. TemporalZncc: the local correlation of a frame with its
//            neighbours in time, insensitive to exposure and lighting changes; MovingMask:
//            pixels that stay correlated (still) are not sea.
//   range    One pixel of disparity error moves a sea point along its ray by a height error of
//            H / d_p, H the cameras' height above the sea plane and d_p the plane's disparity
//            there (a plane's disparity is linear in the rectified pixel). Pixels with
//            d_p < 1 / max_height_error (and the horizon and everything above it, d_p <= 0) are
//            beyond what the stereo resolves: RangeMask.
//   off-sea  After triangulation, in the sea frame (Z up, mean plane Z = 0): blocks of pixels
//            whose median elevation is more than block_sigmas robust standard deviations of
//            the sea's elevations from the plane (rocks, land, piers, a hull, birds), and
//            single points beyond point_sigmas. The scale is trimmed (re-estimated on the
//            points within 3 sigma until it settles), so that what stands out of the sea
//            cannot inflate it: KeepSeaPoints.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

namespace whvs {

// The local zero-normalized cross-correlation of a frame with its neighbours in time (8-bit
// images of one size, each blurred with a Gaussian of sigma 1 px first, so that a shake of a
// pixel does not decorrelate fine texture), over window x window pixels; of the two
// neighbours (whichever are given), the lower. CV_32FC1 in [-1, 1]; empty when neither
// neighbour is given. The sea's texture decorrelates within a fraction of a second (a
// median near 0 between frames 0.25-0.5 s apart), what stands still keeps it near 1; a
// textureless patch is noise and decorrelates too (it gives no stereo match either).
// Throws whvs::Error for images of other sizes or types.
cv::Mat TemporalZncc(const cv::Mat& cur, const cv::Mat& prev, const cv::Mat& next, int window);

// 255 where zncc < still_zncc (moving: sea), 0 where still; opened and closed with a square
// of `clean` px so that single patches do not punch holes or leave islands.
cv::Mat MovingMask(const cv::Mat& zncc, double still_zncc, int clean);

// 255 where the plane disparity a u + b v + c (rectified pixel u, v) is at least
// min_disparity, else 0; CV_8UC1 of `size`.
cv::Mat RangeMask(cv::Size size, double a, double b, double c, double min_disparity);

struct OffSeaOptions {
  int block = 16;             // px of the rectified reference image (block x block)
  double block_sigmas = 4.0;  // a block whose median |Z| exceeds this many sigma is not sea
  double point_sigmas = 8.0;  // a point whose |Z| exceeds this many sigma is not sea
  int min_block_points = 8;   // blocks with fewer points are judged point by point
};

struct OffSeaResult {
  std::vector<uint8_t> keep;  // per point
  double sigma = 0;           // the sea's robust standard deviation of Z
  size_t dropped = 0;
  std::vector<cv::Rect> dropped_blocks;  // rectified-pixel blocks judged not sea
};
// `points` in the sea frame, `pixels` their rectified reference pixels (same length).
OffSeaResult KeepSeaPoints(const std::vector<Eigen::Vector3f>& points, const std::vector<cv::Point>& pixels,
                           const OffSeaOptions& options);

// The robust standard deviation of z: 1.4826 median |z|, then re-estimated on |z| < 3 sigma
// (the median of a Gaussian's |z| below 3 sigma is 0.67237 sigma) until it changes by < 0.1%.
double TrimmedSigma(std::vector<float> abs_z);

}  // namespace whvs
