// Self-supervised stereo loss for pairs without ground truth (`whvs train --unlabeled`): how
// well a predicted disparity explains the two images, and how smooth it is.
//
// Tensors are [B, 1, H, W]; the images in [-1, 1]. `right` is the network's right input, so that
// for the disparity d the network predicts, left(u, v) = right(u - d(u, v), v) (for WHVS-Net's
// residual input, right is the right view warped by the crop's base plane and d the residual
// d', train/dataset.h).
//
// Photometric term. The right view is sampled at u - d (bilinear) and compared with the left on
// the band-passed texture of both (each blurred by a Gaussian of sigma_fine minus its blur by
// sigma_coarse: the fine blur removes sensor noise and 8-bit quantization, the coarse one slow
// shading; sea images from real rigs hold little texture below ~2 px), by the local ZNCC over
// window x window pixels; per pixel rho = (1 - ZNCC) / 2 in [0, 1]. The ZNCC ignores gain and
// offset between the cameras (exposure, white balance).
// Left out of the mean: pixels outside `usable`, pixels whose match u - d falls outside the
// image, textureless windows (local std of either texture below min_texture), and, per
// sample, the pixels above the `keep` quantile of rho: sun glint and highlights move with the
// view and occluded pixels have no match, so the worst-matching share is not asked to match.

// Smoothness term. Edge-aware second differences of d (a sea surface's disparity is smooth,
// its slope is not zero): the mean over pixels of (|d_uu| + |d_vv|) exp(-|grad left| /
// edge_scale), where |grad left| is the central-difference gradient of the left image.
//
// total = photometric + smoothness_weight * smoothness. Both terms are differentiable in d.
//
// Left-right consistency (LeftRightConsistency, a separate term). The right view's map d_r on
// its own pixel grid is the network's output on the mirrored pair (MirroredInputs: left' =
// flip(right), right' = flip(left), flipped about the vertical axis), flipped back: a method
// that takes the left view as reference then takes the right one, with the usual sign of
// disparity (stereo/left_right_check.h). For the residual input, the mirrored pair of (left,
// right warped by the base plane) holds the residual d'_r of the warped right view, so both
// maps are residuals of the same base and e(u) = d(u) - d_r(u - d(u)) (bilinear) is zero where
// they agree. The term is the mean of sqrt(e^2 + 0.01^2) over the usable pixels whose match is
// inside the image and whose |e| < max_error_px: beyond, the pixel is occluded in one view or
// mismatched in one of the maps, and is not asked to agree (occlusion-aware).
//
// Temporal consistency (TemporalConsistency, a separate term) for a rig that stands still over
// the sea (platform, pier, shore; not a ship, whose view moves between frames): the maps of three
// frames in a row at the same pixels, residuals of one base plane, give
// r = d(t) - (d(t - dt) + d(t + dt)) / 2: the maps' errors that change from frame to frame, plus
// the sea's own change, (1 - cos w dt) of the disparity amplitude of a wave of angular
// frequency w (the term pulls that much towards maps too smooth in time: 4.5% at w dt = 0.3, 15%
// at 0.55). The term is the mean of sqrt(r^2 + 0.01^2) over the pixels usable in all three
// frames with |r| < max_error_px (beyond: an occluder or a mismatch in one frame).
#pragma once

#include <torch/torch.h>

namespace whvs::model {

struct SelfSupervisedLossOptions {
  TORCH_ARG(int64_t, window) = 9;            // ZNCC window, px (odd)
  TORCH_ARG(double, sigma_fine) = 0.8;       // px
  TORCH_ARG(double, sigma_coarse) = 4.0;     // px
  TORCH_ARG(double, keep) = 0.8;             // share of the best-matching pixels that count
  TORCH_ARG(double, min_texture) = 0.004;    // local std of the texture, [-1, 1] units (0.5 DN)
  TORCH_ARG(double, smoothness_weight) = 0.1;
  TORCH_ARG(double, edge_scale) = 0.05;      // [-1, 1] units per px
};

struct SelfSupervisedLoss {
  torch::Tensor total, photometric, smoothness;  // scalars
  torch::Tensor rho;                             // [B, 1, H, W] per-pixel dissimilarity (no gradient)
  torch::Tensor counted;                         // [B, 1, H, W] float 0/1: the pixels in the mean
};

// right(u - disparity(u, v), v), bilinear, clamped at the borders; [B, 1, H, W].
torch::Tensor WarpByDisparity(const torch::Tensor& right, const torch::Tensor& disparity);

// The image blurred by sigma_fine minus the image blurred by sigma_coarse (Gaussians, taps to 3
// sigma, borders replicated).
torch::Tensor BandPassTexture(const torch::Tensor& image, double sigma_fine, double sigma_coarse);

// `usable`: [B, 1, H, W] float 0/1 (or undefined: every pixel).
SelfSupervisedLoss ComputeSelfSupervisedLoss(const torch::Tensor& left, const torch::Tensor& right,
                                             const torch::Tensor& disparity, const torch::Tensor& usable,
                                             const SelfSupervisedLossOptions& options = {});

// (flip(right), flip(left)) along W: the pair whose left-reference map is the right view's, flipped.
std::pair<torch::Tensor, torch::Tensor> MirroredInputs(const torch::Tensor& left, const torch::Tensor& right);

// disparity: the left view's map; right_disparity: the right view's on its own grid (the mirrored
// pair's output flipped back along W); usable as above. A scalar (0 when no pixel counts).
torch::Tensor LeftRightConsistency(const torch::Tensor& disparity, const torch::Tensor& right_disparity,
                                   const torch::Tensor& usable, double max_error_px = 3.0);

// prev, cur, next: the maps of frames t - dt, t, t + dt ([B, 1, H, W], one base plane); usable:
// where all three frames have usable pixels (or undefined). A scalar (0 when no pixel counts).
torch::Tensor TemporalConsistency(const torch::Tensor& prev, const torch::Tensor& cur, const torch::Tensor& next,
                                  const torch::Tensor& usable, double max_error_px = 3.0);

}  // namespace whvs::model
