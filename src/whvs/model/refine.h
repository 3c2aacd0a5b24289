// Local-correlation refinement at 1/4 resolution (an addition to the paper's network; docs/whvsnet.md).
//
// Why: everything the paper's decoder knows about the match comes from the soft-argmax of the
// 1/8 correlation (d_match, d_scale); its heads see the left image's context but no matching
// cost, so they cannot make the match itself more precise than ~0.5 px at 1/8 (~4 px at full
// resolution, which is what the first training run plateaued at). This stage looks at the
// images again, at 1/4, around the decoder's estimate:
//
//   f_L, f_R   = FineEncoder(left), FineEncoder(right)          1/4, feature_channels (shared weights)
//   d^0        = 2 · up2(d_decoded,0)                          (1/8 px -> 1/4 px, bilinear)
//   c^i_o(x)   = <f_L(x), f_R(x - d^i(x) - o)> / √C,  o = -radius..radius   (bilinear in x)
//   d^{i+1}    = d^i + Δ(head(c^i, f_L))                       i = 0 .. iterations-1 (shared head)
//   d_pred     = ConvexUpsample(d^n, mask(head hidden), 4)     full resolution
//
// The sign convention is the network's: d = j - Coor_R, the match of left column j is at
// right column j - d. The head's last layer is zero-initialised, so a fresh stage passes the
// decoder's estimate through. Between iterations (and from the decoder) the estimate is
// detached: each iteration learns to correct what it is given (as in RAFT's update loop),
// and the coarse network is trained by its own (deep-supervision) terms.
// Cost at 1632x1280: the encoder ~3.5 GMAC per image, each iteration 9 bilinear samplings of
// a 32-channel 1/4 map and two 3x3 convolutions of 64 channels (~5 GMAC).
#pragma once

#include <vector>

#include <torch/torch.h>

namespace whvs::model {

struct RefineOptions {
  TORCH_ARG(int64_t, in_channels) = 1;
  TORCH_ARG(int64_t, feature_channels) = 32;  // C of f_L, f_R at 1/4
  TORCH_ARG(int64_t, radius) = 4;             // candidates d + o, o = -radius..radius (px at 1/4)
  TORCH_ARG(int64_t, iterations) = 2;         // >= 1
  TORCH_ARG(int64_t, hidden) = 64;
};

struct RefineOutput {
  std::vector<torch::Tensor> quarter;  // d^1 .. d^n [B, 1, H/4, W/4], px of 1/4
  torch::Tensor full;                  // [B, 1, H, W], full-resolution px
};

// f sampled at (x - shift(x), y), bilinear, zero outside: f [B, C, h, w], shift [B, 1, h, w] (px).
torch::Tensor WarpHorizontal(const torch::Tensor& f, const torch::Tensor& shift);

// c_o(x) = <fl(x), fr(x - d(x) - o)> / sqrt(C) for o = -radius..radius: [B, 2 radius + 1, h, w].
// Without gradients (inference, validation) on CPU float32 a direct one-pass kernel computes
// it (~15x faster than the 2 radius + 1 warps); otherwise LocalCorrelationGeneric. They agree
// to float rounding (model_test).
torch::Tensor LocalCorrelation(const torch::Tensor& fl, const torch::Tensor& fr, const torch::Tensor& d,
                               int64_t radius);
// The differentiable form: 2 radius + 1 bilinear warps of fr (WarpHorizontal).
torch::Tensor LocalCorrelationGeneric(const torch::Tensor& fl, const torch::Tensor& fr, const torch::Tensor& d,
                                      int64_t radius);

class RefineImpl : public torch::nn::Module {
 public:
  explicit RefineImpl(const RefineOptions& options = {});
  // left, right [B, C, H, W] (H, W multiples of 8), d8 [B, 1, H/8, W/8] in px of 1/8.
  // position_weight [2B, 1, H, W] (optional): the left then the right images' position weights
  // for the encoder's GroupNorm statistics (encoders.h).
  RefineOutput forward(const torch::Tensor& left, const torch::Tensor& right, const torch::Tensor& d8,
                       const torch::Tensor& position_weight = {});

  RefineOptions options;

 private:
  torch::nn::Sequential encoder_{nullptr}, head_{nullptr}, mask_{nullptr};
  torch::nn::Conv2d delta_{nullptr};
};
TORCH_MODULE(Refine);

}  // namespace whvs::model
