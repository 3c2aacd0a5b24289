// What the images themselves say about a disparity map, whatever method made it: the right
// view warped by the map is compared with the left one.
//
// Both views are reduced to their fine texture, T = I - G_s * I (s = texture_sigma px): exposure,
// gain and vignetting differences between the cameras are smooth and drop out. The right
// view's texture is sampled at (u - d(u, v), v) (bilinear), e = T_L - T_R(u - d).
//
// Disparity uncertainty (1 sigma, px), per pixel, from one Lucas-Kanade step over a window W
// of `window` x `window` px around it. If the map is off by delta over W, e = -g delta + n
// with g = dT_L/du and n the images' noise (and whatever brightness constancy misses: glint,
// specular changes between the views). The least-squares step and its variance are
//   step  = -sum(e g) / sum(g^2)
//   var   = s_n^2 / sum(g^2),  s_n^2 = (sum(e^2) - sum(e g)^2 / sum(g^2)) / (n - 1)
// over the valid pixels of W (n of them). step estimates the map's local error itself, with
// variance var (var is how well the window's texture can fix a disparity at all: a smooth,
// textureless or glinting window gives a large var), so E[step^2] = error^2 + var. Over a
// window of 3 W (<.> the mean there; one step is one noisy sample of the error):
//   sigma_d^2 = scale^2 (max(<step^2> - <var>, <var>) + w_m^2 m^2)
// the map's mean square error where it exceeds the noise of the step, never less than what
// the texture allows a matcher of this window, plus the map's own noise m^2: the mean over W
// of the squared second differences d - (d(-l) + d(+l)) / 2 along rows and columns (l =
// map_noise_lag px) over 1.5, which is the variance of uncorrelated noise of the map and
// nearly blind to the surface itself (a linear trend gives 0; the sea's curvature over a few
// px is far below a matcher's noise). It sees what the texture test cannot: a matcher that
// settles on a consistent-looking but noisy answer (far field, foreshortened windows); w_m
// and scale were fitted per pixel against exact truth (docs/methods.md). Errors of neighbouring pixels are
// correlated over about W, which the gridding of heights takes into account
// (geometry/gridding.h PointErrors).
// scale calibrates the model against exact truth (docs/methods.md, "Uncertainty of eta").
//
// Fine-texture ZNCC (the photometric agreement of the map): the zero-mean normalized cross
// correlation of T_L and the warped T_R over zncc_window x zncc_window px; high where the map
// lines the views' texture up, low where it does not (or where the views differ).
#pragma once

#include <opencv2/core.hpp>

namespace whvs {

struct DisparityCheckOptions {
  int window = 13;               // px (odd), W of the error model; also the errors' correlation length
  double texture_sigma = 1.5;    // px, the Gaussian removed to keep the fine texture
  int zncc_window = 9;           // px (odd)
  // The calibration of sigma_d (1 = the model alone). The photometric model sees the noise
  // and the misalignment of the views' texture, not the errors that view-dependent
  // reflections make look consistent, nor how well a method does within what the images allow;
  // each method has its calibrated factor (stereo/disparity_method.h uncertainty_scale).
  double scale = 1.0;
  double map_noise_weight = 0.35;  // w_m (0: the texture test alone)
  int map_noise_lag = 4;           // px, l
  void Check() const;            // throws whvs::Error naming the field
};

struct DisparityCheck {
  cv::Mat sigma_d;   // CV_32FC1, px, 1 sigma; NaN where the disparity is NaN or not judged
  cv::Mat zncc;      // CV_32FC1, fine-texture ZNCC in [-1, 1]; NaN likewise
};

// left, right: the rectified 8-bit pair; disparity: CV_32FC1 of their size (NaN invalid);
// region: the left pixels judged (empty: all). Pixels whose match falls outside the right
// image, and windows with fewer than half of their pixels valid, are NaN. Throws whvs::Error
// on bad sizes or types.
DisparityCheck CheckDisparity(const cv::Mat& left, const cv::Mat& right, const cv::Mat& disparity,
                              const cv::Rect& region, const DisparityCheckOptions& options = {});

// A frame's summary of a check over the pixels where both maps are finite.
struct DisparityCheckSummary {
  long pixels = 0;
  double zncc_median = 0;        // NaN when no pixel
  double zncc_low_fraction = 0;  // share of the pixels with ZNCC < 0.5
  double sigma_d_median = 0;     // px
};
DisparityCheckSummary SummarizeCheck(const DisparityCheck& check);

}  // namespace whvs
