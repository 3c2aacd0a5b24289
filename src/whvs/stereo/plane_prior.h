// Disparity search around the sea plane ("plane prior").
//
// In a rectified pair the disparity of a plane is exactly affine in the left pixel:
// 1/Z is affine in (u, v) on a plane and d = f B / Z, so d_p(u, v) = a u + b v + c. The sea is
// a plane plus waves, and the waves move the disparity only by a few pixels about d_p, while
// d_p itself runs from ~0 at the horizon to hundreds of pixels in the near field. Searching
// the whole [0, max) range in every pixel (classical SGBM) costs time and, on weak texture,
// lets mismatches pick any value in it. Instead:
//   1. fit d_p to sparse matches (FitDisparityPlane: least median of squares, then least
//      squares on the inliers);
//   2. warp the right image by the plane: right'(u, v) = right(u - d_p(u, v), v)
//      (WarpRightByPlane) — this also undoes the plane's foreshortening between the views;
//   3. match left against right' over a small residual range r in [r_min, r_max)
//      (a few tens of pixels instead of hundreds);
//   4. back to disparity (AddPlaneDisparity): left (u, v) matches right' (u - r, v), i.e.
//      right (u - r - d_p(u - r, v), v), so d = d_p(u, v) + (1 - a) r.
// Works with any DisparityEstimator (the residual may be negative: the estimators accept a
// negative min_disparity).
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

namespace whvs {

struct DisparityPlane {
  double a = 0, b = 0, c = 0;  // d = a u + b v + c, px
  double At(double u, double v) const { return a * u + b * v + c; }
};

struct DisparityPlaneFit {
  DisparityPlane plane;
  int matches = 0, inliers = 0;
  double residual_rms = 0;                // inliers, px
  double residual_low = 0, residual_high = 0;  // 1st / 99th percentile of the inliers' residuals, px
};

// Robust fit of d = a u + b v + c to matches (u_left, v_left, d). LMedS over random triples
// (deterministic for a seed), inliers |residual| < max(min_threshold_px, 4 x 1.4826 x MAD),
// least squares on them, then three more rounds with the threshold 3 x 1.4826 x MAD of the
// current inliers' residuals (mismatches inside a wide band would bias the plane). Throws whvs::Error with fewer than 20 matches or when no
// non-degenerate triple exists.
DisparityPlaneFit FitDisparityPlane(const std::vector<cv::Point3f>& matches, double min_threshold_px = 3.0,
                                    uint64_t seed = 1);

// Steps 1 of the recipe on a rectified pair: sparse matches (EstimateDisparityRange) between
// the rows of `band` (empty: the whole image), in full-image pixels, and the plane fitted to them.
// Throws whvs::Error when too few matches are found.
DisparityPlaneFit EstimateDisparityPlane(const cv::Mat& left, const cv::Mat& right, const cv::Rect& band = {});

// right'(u, v) = right(u - d_p(u, v), v), bilinear, 0 outside. Same size and type (8-bit).
cv::Mat WarpRightByPlane(const cv::Mat& right, const DisparityPlane& plane);
// The same over `window` of the left image's pixel grid (it may reach outside the image),
// window.size() out, with the given cv::remap interpolation and border mode: WHVS-Net's input
// (bicubic, edge pixels replicated) in training crops and at inference alike. 8-bit in and out.
cv::Mat WarpRightByPlane(const cv::Mat& right, const DisparityPlane& plane, const cv::Rect& window, int interpolation,
                         int border);

// The residual disparity r of (left, right') to the disparity of (left, right):
// d = d_p(u, v) + (1 - a) r, NaN stays NaN. CV_32FC1 in and out.
cv::Mat AddPlaneDisparity(const cv::Mat& residual, const DisparityPlane& plane);

// Masked pixels of a rectified pair filled from the other view through the sea plane
// (WHVS-Net with known masks, `whvs reconstruct --mask-cross-fill`): a masked left pixel
// (u, v) takes right(u - d_p(u, v), v) and a masked right pixel (u', v) takes left(u, v) at
// the u with u - d_p(u, v) = u' (bilinear), wherever that pixel of the other view lies in the
// image and is kept (both of its bilinear neighbours). The waves move the true match only a
// few pixels off d_p (above), so the filled pixels show the sea's own texture, at the plane's
// disparity, instead of a featureless patch that the network's convolutions see from
// around it. Pixels that the other view cannot fill (masked there too, or outside it) keep
// their values and stay masked in the returned keep maps (255 = kept or filled), for a
// smooth fill after (PrepareMaskedPixels). keep_left / keep_right: CV_8UC1 of the images'
// size, 0 = masked; either may be empty (nothing masked in that view).
struct CrossFilledPair {
  cv::Mat left, right;            // 8-bit, the inputs with their fillable masked pixels filled
  cv::Mat keep_left, keep_right;  // 255 = kept or filled, 0 = still masked (empty stays empty)
  int64_t filled_left = 0, filled_right = 0;  // pixels filled from the other view
};
CrossFilledPair CrossFillMaskedPixels(const cv::Mat& left, const cv::Mat& right, const cv::Mat& keep_left,
                                      const cv::Mat& keep_right, const DisparityPlane& plane);

// What WHVS-Net is shown at the masked pixels of both views (`whvs reconstruct --mask-fill`):
// with `cross` and a plane, first CrossFillMaskedPixels, then, for what is still masked,
// PrepareMaskedPixels (photometric.h: the smooth fill, or paint for regions holding a disk
// of paint_radius px). An empty mask leaves its view unchanged.
struct MaskFillOptions {
  bool cross = false;
  int paint_radius = 0;  // px; 0 = the smooth fill everywhere
  int paint_dn = 235;
};
void PrepareMaskedPair(cv::Mat* left, cv::Mat* right, const cv::Mat& keep_left, const cv::Mat& keep_right,
                       const MaskFillOptions& options, const DisparityPlane* plane);

}  // namespace whvs
