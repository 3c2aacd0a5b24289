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

}  // namespace whvs::model
