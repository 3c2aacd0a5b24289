// Position-aware weighted L1 disparity loss (paper Eqs. 17-18, as defined in DESIGN.md):
//   L = (1/|Ω|) Σ_{(u,v) ∈ Ω} ω(v) |d_pred(u,v) - d_GT(u,v)|
//   ω = α + (1-α)(1-r)^β,  α = 0.3, β = 2,
// r ∈ [0, 1] runs over the image rows from the far-field edge (r = 0, small disparity,
// weight 1) to the near-field edge (r = 1, weight α). Which edge is far depends on the rig:
// for a camera looking down at the sea towards the horizon it is the top row (FarEdge::kTop,
// the default); FarEdge::kFromTruth picks, per sample, the edge whose row-mean GT disparity
// (over valid pixels) is smaller (the top for a single-row image). With H rows, r(v) = v / (H-1) for kTop, 1 - v/(H-1) for
// kBottom. Ω = valid GT pixels (valid mask > 0.5 and finite GT); an empty Ω gives loss 0.
#pragma once

#include <vector>

#include <torch/torch.h>

namespace whvs::model {

enum class FarEdge { kTop, kBottom, kFromTruth };

struct DisparityLossOptions {
  TORCH_ARG(double, alpha) = 0.3;
  TORCH_ARG(double, beta) = 2.0;
  TORCH_ARG(FarEdge, far_edge) = FarEdge::kTop;
};

// ω per row, [H]: r = 0 at the far edge (row 0 for kTop, row H-1 for kBottom).
torch::Tensor RowWeights(int64_t height, double alpha, double beta, bool far_at_top,
                         const torch::TensorOptions& options = {});

// pred, gt: [B, 1, H, W]; valid: [B, 1, H, W] (bool or float) or undefined (= all finite gt).
torch::Tensor DisparityLoss(const torch::Tensor& pred, const torch::Tensor& gt, const torch::Tensor& valid,
                            const DisparityLossOptions& options = {});

}  // namespace whvs::model
