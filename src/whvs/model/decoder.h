// Coarse-to-fine disparity decoder with convex upsampling (paper §2.2, Fig. 2).
//
// Scales s = num_scales-1 (coarsest, 1/32) ... 0 (1/8). At each scale a small conv head sees
// the context features ctx_s (the reference features F'_s, or the pooled left features in the
// "no attention + reference" ablation), the attention-refined cues d_scale,s, the raw cues
// d_match,s and, below the coarsest scale, the upsampled estimate from the coarser scale; it
// predicts a residual:
//   d_s = base_s + Δ_s,  base_s = 2 · up2(d_{s+1})  (or d_scale,s at the coarsest scale).
// Disparities are in pixels of their own scale, so they are multiplied by 2 per level and by
// 8 at the end (tested). Disparity inputs to the convs are multiplied by disparity_input_scale
// (1/16) only to keep activations O(1); outputs are in pixels.
//
// Full resolution: convex upsampling x8 [Teed & Deng, RAFT 2020]: every full-resolution pixel
// is a convex combination (softmax over 9 weights predicted from the 1/8 head) of the 3x3
// neighbourhood of 8 · d_0, so the output never leaves the range of its neighbours.
#pragma once

#include <vector>

#include <torch/torch.h>

namespace whvs::model {

struct DecoderOptions {
  TORCH_ARG(std::vector<int64_t>, context_channels) = std::vector<int64_t>{96, 128, 160};  // C of ctx_s
  TORCH_ARG(int64_t, num_scales) = 3;
  TORCH_ARG(int64_t, hidden) = 96;
  TORCH_ARG(int64_t, upsample_factor) = 8;  // 0: no convex upsampling, `full` undefined
  TORCH_ARG(double, disparity_input_scale) = 1.0 / 16.0;
};

struct DecoderOutput {
  std::vector<torch::Tensor> per_scale;  // d_s [B, 1, H/8/2^s, W/8/2^s], index s (0 = 1/8), pixels of that scale
  torch::Tensor full;                    // d_pred [B, 1, H, W], full-resolution pixels (undefined when upsample_factor = 0)
};

// up-sampling of d [B, 1, h, w] by `factor` with mask [B, 9*factor^2, h, w] (logits): the
// convex combination described above, applied to factor · d. Exposed for tests.
torch::Tensor ConvexUpsample(const torch::Tensor& d, const torch::Tensor& mask, int64_t factor);
// The same with libtorch operations (differentiable; what ConvexUpsample runs when autograd
// needs it or off the CPU).
torch::Tensor ConvexUpsampleGeneric(const torch::Tensor& d, const torch::Tensor& mask, int64_t factor);

class DecoderImpl : public torch::nn::Module {
 public:
  explicit DecoderImpl(const DecoderOptions& options = {});
  // All vectors indexed by s (0 = 1/8), size num_scales.
  DecoderOutput forward(const std::vector<torch::Tensor>& context, const std::vector<torch::Tensor>& d_scale,
                        const std::vector<torch::Tensor>& d_match);

  DecoderOptions options;

 private:
  std::vector<torch::nn::Sequential> heads_;     // per scale: features -> hidden
  std::vector<torch::nn::Conv2d> residual_;      // per scale: hidden -> 1
  torch::nn::Sequential mask_{nullptr};          // hidden at 1/8 -> 9 * factor^2
};
TORCH_MODULE(Decoder);

}  // namespace whvs::model
