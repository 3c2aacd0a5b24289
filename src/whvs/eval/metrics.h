// Metrics that compare a stage's output with ground truth, with the definitions of
// DESIGN.md ("Definitions"), so that every number means one thing.
//
// Disparity (px, rectified left image): d and d_gt are single-channel float images
// (CV_32F or CV_64F) of the same size; NaN (or any non-finite value) marks "no value".
// Eta (m): flat (nt, ny, nx) arrays on the sea-frame grid, row-major, NaN where no value.
// Bad input (different sizes, a region outside the image, no valid ground truth) throws
// whvs::Error naming the argument.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace whvs {

// Disparity metrics over the ground-truth-valid pixels of a region.
struct DisparityMetrics {
  double epe = 0;       // px, mean |d - d_gt| over the evaluated pixels
  double far_epe = 0;   // px, EPE over the far third: the ceil(N/3) GT-valid pixels of the
                        // region with the smallest d_gt, ties in raster order (N = GT-valid
                        // pixels; the third is chosen from the ground truth alone, so it is
                        // the same for every method; its pixels where d is not finite are left
                        // out of the mean)
  double bad1_pct = 0;  // %, evaluated pixels with |d - d_gt| > 1 px
  double d1_pct = 0;    // %, evaluated pixels with |d - d_gt| > 3 px and > 5% of |d_gt|
  long pixels = 0;      // evaluated pixels: GT-valid pixels of the region where d is finite
  double coverage = 0;  // fraction of GT-valid region pixels where the estimate is finite
};

// Compares a disparity estimate with ground truth over `region` (must lie inside the images).
// GT-valid pixels: gt_valid != 0 (CV_8U, same size; empty: every pixel) and d_gt finite.
// Pixels where d is NaN/inf count as not covered (coverage < 1) and are excluded from EPE,
// far-field EPE, Bad 1px and D1 (all of which are then relative to `pixels`); an estimate
// with no finite pixel gives NaN for those four and coverage 0. No GT-valid pixel in the
// region is an error.
DisparityMetrics CompareDisparity(const cv::Mat& d, const cv::Mat& d_gt, const cv::Mat& gt_valid,
                                  const cv::Rect& region);

// sigma_t (px) of DESIGN.md: the mean over t = 1..T-1 of
//   RMS over the region of ((d_t - d_{t-1}) - (d_gt,t - d_gt,t-1)),
// over the pixels where all four values are finite; a step with no such pixel is skipped.
// A constant error gives 0, an error alternating +e/-e from frame to frame gives 2e.
// Needs T >= 2 frames of one size (d and d_gt the same length); returns NaN if no step has
// a usable pixel.
double TemporalSigma(const std::vector<cv::Mat>& d, const std::vector<cv::Mat>& d_gt,
                     const cv::Rect& region);

// Surface elevation metrics. A sample is a (t, y, x) where both eta and eta_gt are finite.
struct EtaMetrics {
  double r2 = 0;            // 1 - sum (eta - gt)^2 / sum (gt - mean gt)^2 (NaN if gt constant)
  double rmse = 0;          // m, sqrt(mean (eta - gt)^2)
  double nrmse = 0;         // rmse / (max gt - min gt) over the samples (NaN if gt constant)
  double mae = 0;           // m, mean |eta - gt|
  double bias = 0;          // m, mean (eta - gt)
  double hs_pred = 0;       // m, 4 * std(eta) over all samples
  double hs_gt = 0;         // m, 4 * std(eta_gt) over the same samples
  double hs_error_pct = 0;  // %, 100 (hs_pred - hs_gt) / hs_gt (signed; NaN if hs_gt = 0)
  long samples = 0;         // number of samples
  // The wave-height gain: the least-squares slope of eta on gt and their correlation, each
  // frame's mean (over its samples) removed from both so that a sea-level offset does not count.
  // gain 1: wave heights neither shrunk nor inflated (noise leaves it at 1 but lowers the
  // correlation); gain 0.9: the estimate holds 90% of the waves' amplitude. NaN if gt is flat.
  double gain = 0, correlation = 0;
  // m, the RMSE after removing from each frame the plane a + b x + c y fitted (least squares)
  // to its error eta - gt: the stereo error alone, without the sea-plane (calibration) error,
  // which tilts or lifts a whole frame; NaN where a frame has under 3 samples.
  double rmse_plane_removed = 0;
  // Those error planes (the sea plane's own error): their height at (centre_x, centre_y), mean
  // and rms over the frames (m), and their rms tilt (deg); NaN as rmse_plane_removed.
  double plane_height_mean = 0, plane_height_rms = 0, plane_tilt_rms_deg = 0;
  std::vector<float> mae_map;  // (ny, nx), m, mean over t of |eta - gt|; NaN where no sample
  std::vector<double> radial_r;    // m, mean distance from the centre of the ring's samples
  std::vector<double> radial_mae;  // m, MAE over the ring's samples (all t)
  std::vector<long> radial_count;  // samples in the ring
};

// Compares eta (nt, ny, nx) with eta_gt on the grid x (nx, m) by y (ny, m).
// Hs = 4 sqrt(m0) with m0 taken as the spatio-temporal variance of all samples (about their
// mean, 1/n), not the integral of a point PSD: over a grid and a record this is the same
// quantity estimated with many more degrees of freedom, and it needs no frame rate.
// Radial MAE: rings [k w, (k+1) w) of width w = ring_width (> 0) about (centre_x, centre_y);
// only rings that hold samples are listed, in increasing radius. radial_r is the mean radius
// of the samples of the ring (not the ring's mid radius), so an error proportional to the
// radius gives radial_mae = slope * radial_r exactly.
// No sample at all is an error.
EtaMetrics CompareEta(const std::vector<float>& eta, const std::vector<float>& eta_gt, int nt,
                      int ny, int nx, const std::vector<double>& x, const std::vector<double>& y,
                      double centre_x, double centre_y, double ring_width);

// How well a claimed 1-sigma uncertainty eta_std describes the error eta - gt, the error
// taken with each frame's error plane removed (as rmse_plane_removed: the stereo error alone).
// A sample is a (t, y, x) where eta, eta_std (> 0) and gt are finite. For a Gaussian error
// with the claimed sigma, 68.3% of the samples lie within 1 sigma and 95.4% within 2.
struct UncertaintyMetrics {
  long samples = 0;
  double within_1sigma = 0, within_2sigma = 0;  // fractions of the samples
  double rms_z = 0;          // rms of (error / eta_std): 1 for a calibrated Gaussian claim
  double median_std = 0;     // m, median eta_std over the samples
  double rmse = 0;           // m, rms error (plane removed) over the same samples
  // The same fractions in four bins of x (the range direction) with equal numbers of samples:
  // the bins' upper x edges (m) and their fractions.
  std::vector<double> bin_x_max, bin_within_1sigma, bin_within_2sigma, bin_median_std, bin_rmse;
};
// NaN fields when no frame can have its plane removed; no sample at all is an error.
UncertaintyMetrics CompareEtaStd(const std::vector<float>& eta, const std::vector<float>& eta_std,
                                 const std::vector<float>& eta_gt, int nt, int ny, int nx, const std::vector<double>& x,
                                 const std::vector<double>& y);

// Colour-mapped |error| for quick looks: CV_8UC3 (BGR), |error| / max_abs clipped to [0, 1]
// through OpenCV's TURBO colour map (dark blue = 0, dark red >= max_abs); non-finite pixels
// are black. error: single-channel CV_32F or CV_64F. max_abs <= 0: the largest finite |error|.
cv::Mat ErrorImage(const cv::Mat& error, double max_abs);

}  // namespace whvs
