// WHVS-Net feature encoders (paper §4.1, Eqs. 6-7).
//
//  * ResidualBlock: two 3x3 convolutions, each followed by GroupNorm (and ReLU), with an identity (or
//    1x1 strided projection) shortcut, the ResNet basic block [He et al. 2016].
//  * SharedEncoder (Eq. 6): the same weights applied to the left and the right image; a
//    stride-2 7x7 stem, residual stages to 1/4 and 1/8 and a 1x1 projection give F_L, F_R at 1/8 with
//    `out_channels` (= D of the correlation, Eq. 9) channels.
//  * ReferenceEncoder (Eq. 7): a separate, multi-scale residual network on the left image
//    only; it returns the reference features F'_s at 1/8, 1/16 and 1/32 (s = 0, 1, 2; fewer
//    with num_scales < 3), which drive the attention (Eq. 14) and the decoder.
//
// Normalisation: GroupNorm (8 groups) rather than BatchNorm, so that training with batch 1-2
// on 1632x1280 crops behaves the same as inference; the choice can be revisited with the
// training loop. GroupNorm's statistics span the whole image, so an occluder changes the
// features everywhere; every forward() therefore takes an optional position weight
// [B, 1, H, W] in [0, 1] at the input's resolution (0 = masked: occluded or cropped), which
// the GroupNorms use for their statistics (FloatGroupNorm, precision.h). Without it, or with
// all weights 1, the encoders are as trained. Inputs are [B, C, H, W] images in [-1, 1] with H, W multiples of 8 (32 for
// the reference encoder at 3 scales).
#pragma once

#include <vector>

#include <torch/torch.h>

#include "whvs/model/precision.h"

namespace whvs::model {

struct ResidualBlockOptions {
  ResidualBlockOptions(int64_t in, int64_t out, int64_t stride = 1)
      : in_channels_(in), out_channels_(out), stride_(stride) {}
  TORCH_ARG(int64_t, in_channels);
  TORCH_ARG(int64_t, out_channels);
  TORCH_ARG(int64_t, stride);  // 1 or 2
};

class ResidualBlockImpl : public torch::nn::Module {
 public:
  explicit ResidualBlockImpl(const ResidualBlockOptions& options);
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& position_weight = {});

  ResidualBlockOptions options;

 protected:
  FORWARD_HAS_DEFAULT_ARGS({1, torch::nn::AnyValue(torch::Tensor())})  // so a Sequential can call forward(x)

 private:
  torch::nn::Conv2d conv1_{nullptr}, conv2_{nullptr}, shortcut_{nullptr};
  FloatGroupNorm norm1_{nullptr}, norm2_{nullptr}, norm_shortcut_{nullptr};
};
TORCH_MODULE(ResidualBlock);

// seq->forward(x), with the position weight (may be undefined) handed to every FloatGroupNorm
// and ResidualBlock of the sequence.
torch::Tensor ForwardWeighted(torch::nn::Sequential& seq, torch::Tensor x, const torch::Tensor& position_weight);

// x [B, C, H, W] with channels_last strides, also when C = 1: `contiguous(ChannelsLast)` keeps
// a one-channel image's NCHW strides (it is contiguous in both senses), and a convolution then
// runs in NCHW and hands its output to the next, channels_last, layer through a copy at full
// size.
torch::Tensor ChannelsLast(const torch::Tensor& x);

// Widths and depths are set by cost: at 1632x1280 one 3x3 32->32 conv at 1/2 resolution is
// 4.8 GMAC, so a RAFT-like encoder with residual blocks at 1/2 costs ~100 GFLOP per image and
// ~2 s for the three encoder passes on 2 cores (measured, first version). The defaults put
// no residual block at 1/2, one at 1/4 and two at 1/8 (~29 GFLOP per image).
struct SharedEncoderOptions {
  TORCH_ARG(int64_t, in_channels) = 1;      // 1 (grayscale) or 3
  TORCH_ARG(int64_t, stem_channels) = 24;   // 7x7 stride-2 stem, at 1/2
  TORCH_ARG(int64_t, half_blocks) = 0;      // residual blocks at 1/2
  TORCH_ARG(int64_t, mid_channels) = 48;    // at 1/4
  TORCH_ARG(int64_t, quarter_blocks) = 1;   // residual blocks at 1/4 (the first one strides)
  TORCH_ARG(int64_t, eighth_channels) = 96; // at 1/8, before the output projection
  TORCH_ARG(int64_t, eighth_blocks) = 2;    // residual blocks at 1/8 (the first one strides)
  TORCH_ARG(int64_t, out_channels) = 128;   // 1x1 projection at 1/8: D of the correlation (Eq. 9)
};

// F = SharedEncoder(I) in R^{B x D x H/8 x W/8}. Call once per image (or once on the
// concatenated batch [left; right], which is what WhvsNet does).
class SharedEncoderImpl : public torch::nn::Module {
 public:
  explicit SharedEncoderImpl(const SharedEncoderOptions& options = {});
  torch::Tensor forward(const torch::Tensor& image, const torch::Tensor& position_weight = {});

  SharedEncoderOptions options;

 private:
  torch::nn::Sequential net_{nullptr};
};
TORCH_MODULE(SharedEncoder);

struct ReferenceEncoderOptions {
  TORCH_ARG(int64_t, in_channels) = 1;
  TORCH_ARG(int64_t, stem_channels) = 24;          // at 1/2 (no residual block there)
  TORCH_ARG(int64_t, mid_channels) = 48;           // at 1/4 (one block)
  TORCH_ARG(std::vector<int64_t>, scale_channels) = std::vector<int64_t>{96, 128, 160};  // at 1/8, 1/16, 1/32
  TORCH_ARG(int64_t, num_scales) = 3;              // 1..3 (Table 3 "MS depth")
  TORCH_ARG(int64_t, blocks_per_stage) = 2;        // at 1/8, 1/16, 1/32 (the first one strides)
};

// F'_s = ReferenceEncoder(I_L), s = 0..num_scales-1 at 1/8 * 2^-s.
class ReferenceEncoderImpl : public torch::nn::Module {
 public:
  explicit ReferenceEncoderImpl(const ReferenceEncoderOptions& options = {});
  std::vector<torch::Tensor> forward(const torch::Tensor& left, const torch::Tensor& position_weight = {});

  ReferenceEncoderOptions options;

 private:
  torch::nn::Sequential stem_{nullptr};               // to 1/8
  std::vector<torch::nn::Sequential> down_;           // 1/8 -> 1/16 -> 1/32
};
TORCH_MODULE(ReferenceEncoder);

}  // namespace whvs::model
