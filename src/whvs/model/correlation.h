// Row-wise 1D correlation and soft matching (paper Eqs. 9-13).
//
// For rectified features F_L, F_R in R^{B x D x H x W} (one scale):
//   C(i,j,k)    = <F_L(i,j), F_R(i,k)> / sqrt(D)                    (Eq. 9)
//   only k <= j is a physically valid match (the right-image point of a left pixel j lies at
//   k = j - d with d >= 0); the others are masked out of the softmax (score -inf), which is
//   what Eq. 10 means in effect ("C = 0 if k > j" would still give them weight e^0)  (Eq. 10)
//   W(i,j,k)    = softmax_k C(i,j,k)                                 (Eq. 11)
//   Coor_R(i,j) = sum_k W(i,j,k) k                                   (Eq. 12)
//   d_match     = j - Coor_R                                         (Eq. 13)
// d_match is in pixels of the scale the features live at (multiply by 8 for full resolution
// at 1/8); it lies in [0, j] by construction.
//
// Cost: B*H*W*W*D multiply-adds and a [B, H, W, W] float buffer (26 MB at 1/8 of 1632x1280).
// An optional max_disparity (pixels at this scale) also masks k < j - max_disparity.
#pragma once

#include <torch/torch.h>

namespace whvs::model {

struct CorrelationOptions {
  TORCH_ARG(int64_t, max_disparity) = 0;  // 0: all k <= j; else also k >= j - max_disparity
  TORCH_ARG(bool, return_weights) = false;  // keep W(i,j,k) in the output (tests, diagnostics)
};

struct CorrelationOutput {
  torch::Tensor disparity;    // d_match [B, 1, H, W], pixels at this scale
  torch::Tensor coor_right;   // Coor_R  [B, 1, H, W]
  torch::Tensor weights;      // W [B, H, W(j), W(k)] when return_weights, else undefined
};

class CorrelationImpl : public torch::nn::Module {
 public:
  explicit CorrelationImpl(const CorrelationOptions& options = {}) : options(options) {}
  // left, right: [B, D, H, W] features of the same scale. right_weight [B, 1, H, W] in [0, 1]
  // (optional): the weight of each right position as a candidate, W(i,j,k) ∝ w(i,k) e^C
  // (a known occluder in the right view: weight 0 = no candidate; a row without any
  // candidate of weight > 0 falls back to equal weights over its valid k).
  // centre [B, 1, H, W] with half_window > 0 (optional; px of this scale): the candidates of
  // left pixel j are only those with |j - k - centre(j)| <= half_window (a disparity guess
  // and its margin); a pixel whose window holds no valid k keeps all k <= j.
  CorrelationOutput forward(const torch::Tensor& left, const torch::Tensor& right,
                            const torch::Tensor& right_weight = {}, const torch::Tensor& centre = {},
                            double half_window = 0);
  CorrelationOptions options;
};
TORCH_MODULE(Correlation);

}  // namespace whvs::model
