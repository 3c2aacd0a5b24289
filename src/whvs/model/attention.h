// Reference-guided attention refinement (paper Eq. 14):
//   d_scale,s = softmax(Q K^T / sqrt(D_a)) d_match,s,  Q = W_q F'_s,  K = W_k F'_s
// queries and keys are 1x1 projections (width D_a = key_dim) of the reference features F'_s,
// the values are the disparity cues d_match,s ([B, Cv, H, W], Cv = 1 in WhvsNet); the
// attention is global over all H*W positions of the scale.
//
// Exact attention is computed in blocks of `block_size` queries: each block's [block, N]
// score rows are formed, soft-maxed in place (max-subtracted, exp, row sums) and multiplied
// with V, so memory is block*N floats instead of N*N (N = 32,640 at 1/8 of 1632x1280: the
// full matrix would be 4.3 GB; a 512-query block is 67 MB). The result equals naive
// attention to float rounding (tested against NaiveAttention).
//
// Cost and design choice (measured on the 2-vCPU dev machine, see docs/whvsnet.md): exact global
// attention is O(N^2 D_a); at 1/8 it costs ~N^2 = 1.07e9 exp() alone, i.e. more than a second
// on 2 cores whatever D_a is, while at 1/16 (N = 8,160) it is 16x cheaper. Hence WhvsNet's
// default: D_a = 32, exact global attention at 1/16 and 1/32, and at 1/8 the linear
// (kernelised, φ = elu + 1) variant, which is also global but O(N D_a Cv)
// [Katharopoulos et al. 2020]; `kind` selects per module. Accuracy of this choice versus
// exact attention at 1/8 is an ablation for the training loop (not yet measured).
#pragma once

#include <torch/torch.h>

namespace whvs::model {

enum class AttentionKind : int64_t {
  kExact = 0,   // softmax(QK^T/sqrt(D)) V, blocked over queries
  kLinear = 1,  // φ(Q) (φ(K)^T V) / (φ(Q) φ(K)^T 1), φ = elu + 1
};

struct AttentionOptions {
  explicit AttentionOptions(int64_t feature_channels = 128) : feature_channels_(feature_channels) {}
  TORCH_ARG(int64_t, feature_channels);  // C of F'_s
  TORCH_ARG(int64_t, key_dim) = 32;      // D_a, the query/key projection width
  TORCH_ARG(int64_t, block_size) = 512;  // queries per block (exact kind)
  TORCH_ARG(AttentionKind, kind) = AttentionKind::kExact;
};

// Key weights w [B, M] in [0, 1] (optional; undefined = all 1): key j enters every query's
// weighted mean with weight w_j, i.e. softmax scores w_j exp(s_ij) / sum_j w_j exp(s_ij) and,
// for linear attention, φ(k_j) w_j in numerator and normaliser alike. A key of weight 0 is
// as if absent; a query whose keys all have weight 0 gets 0 (exact) or 0 / eps (linear).
// WhvsNet uses them for known occlusion masks (whvs_net.h forward's key_weight).
//
// Exact attention, q [B, N, D], k [B, M, D], v [B, M, Cv] -> [B, N, Cv], with the scores
// scaled by `scale`, computed over blocks of `block_size` queries (never forms N x M).
torch::Tensor BlockedAttention(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                               double scale, int64_t block_size, const torch::Tensor& w = {});
// The same by forming the full N x M matrix: the reference for tests; small N only.
torch::Tensor NaiveAttention(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                             double scale, const torch::Tensor& w = {});
// Linear attention with φ = elu + 1 (no softmax; not equal to the exact one).
torch::Tensor LinearAttention(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                              const torch::Tensor& w = {});

class AttentionImpl : public torch::nn::Module {
 public:
  explicit AttentionImpl(const AttentionOptions& options = AttentionOptions());
  // reference F'_s [B, C, H, W], values [B, Cv, H, W] -> refined values [B, Cv, H, W];
  // key_weight [B, 1, H, W] in [0, 1] (optional): the weight of each position as a key.
  torch::Tensor forward(const torch::Tensor& reference, const torch::Tensor& values,
                        const torch::Tensor& key_weight = {});

  AttentionOptions options;
  torch::nn::Conv2d query{nullptr}, key{nullptr};
};
TORCH_MODULE(Attention);

}  // namespace whvs::model
