// Reduced-precision inference (bfloat16 convolutions) with float32 where precision matters.
//
// `BFloat16Autocast` turns on libtorch's CPU autocast for a scope: convolutions, linear layers
// and matrix products then run in bfloat16 (8-bit mantissa; with AVX512-BF16 the 3x3
// convolutions of the encoders are ~2.7x faster here). Everything that carries a disparity or
// turns scores into one stays float32, because bfloat16 would quantise a 24-px value at 1/8
// to ~0.1 px (~0.8 px at full resolution):
//   * the row correlation and its soft-argmax (Eqs. 9-13), the attention over disparity cues
//     (Eq. 14), the local correlation of the refinement, the convex-upsampling weights:
//     `Float32Scope` + `Float()` of their inputs;
//   * every disparity sum (base + residual: a float32 tensor plus a bfloat16 one is float32);
//   * GroupNorm statistics (`FloatGroupNorm`; libtorch 1.13 has no mixed-type GroupNorm).
// Outside a BFloat16Autocast scope all of this is the identity (Float() of a float32 tensor
// is the tensor itself), so training and float32 inference are unchanged.
#pragma once

#include <ATen/autocast_mode.h>
#include <torch/torch.h>

namespace whvs::model {

inline torch::Tensor Float(const torch::Tensor& t) {
  return t.scalar_type() == torch::kFloat32 ? t : t.to(torch::kFloat32);
}

// log w of weights w in [0, 1] as an additive softmax-score bias (attention keys, correlation
// candidates), in float32; log 0 -> -1e30 rather than -inf, so that a row whose weights are
// all 0 stays finite (its softmax is then uniform, not NaN).
inline torch::Tensor LogWeight(const torch::Tensor& w) {
  const auto f = Float(w);
  return torch::where(f > 0, torch::log(f.clamp_min(1e-30)), torch::full({}, -1e30, f.options()));
}

// Autocast off inside the scope (restored at its end).
class Float32Scope {
 public:
  Float32Scope() : was_(at::autocast::is_cpu_enabled()) { at::autocast::set_cpu_enabled(false); }
  ~Float32Scope() { at::autocast::set_cpu_enabled(was_); }
  Float32Scope(const Float32Scope&) = delete;
  Float32Scope& operator=(const Float32Scope&) = delete;

 private:
  bool was_;
};

// CPU autocast to bfloat16 inside the scope when `enabled`.
class BFloat16Autocast {
 public:
  explicit BFloat16Autocast(bool enabled) : enabled_(enabled) {
    if (!enabled_) return;
    at::autocast::set_autocast_cpu_dtype(at::kBFloat16);
    at::autocast::set_cpu_enabled(true);
  }
  ~BFloat16Autocast() {
    if (!enabled_) return;
    at::autocast::set_cpu_enabled(false);
    at::autocast::clear_cache();
  }
  BFloat16Autocast(const BFloat16Autocast&) = delete;
  BFloat16Autocast& operator=(const BFloat16Autocast&) = delete;

 private:
  bool enabled_;
};

// GroupNorm that normalises in float32 whatever the input's type (same parameters and
// checkpoint names as torch::nn::GroupNorm).
//
// forward(x, position_weight): the group statistics (mean, variance) are weighted means over
// the positions, position_weight [B, 1, h, w] in [0, 1] at the input's resolution or at a
// multiple of it (then average-pooled to it), so that masked positions (weight 0: an
// occluder, a crop) do not shift the normalisation of every other position of the image;
// every position is still normalised. A sample whose weights sum to under 1% of its positions uses plain statistics.
// Without a weight it is torch's GroupNorm; with all weights 1 the same within rounding.
class FloatGroupNormImpl : public torch::nn::GroupNormImpl {
 public:
  using torch::nn::GroupNormImpl::GroupNormImpl;
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& position_weight = {}) {
    if (!position_weight.defined()) return torch::nn::GroupNormImpl::forward(Float(x));
    namespace F = torch::nn::functional;
    const auto xf = Float(x);
    const int64_t b = xf.size(0), c = xf.size(1), h = xf.size(2), w = xf.size(3), g = options.num_groups();
    auto wt = Float(position_weight);
    if (wt.size(2) != h || wt.size(3) != w) wt = F::adaptive_avg_pool2d(wt, F::AdaptiveAvgPool2dFuncOptions({h, w}));
    wt = wt.reshape({b, 1, 1, h * w});
    const auto total = wt.sum(-1, true);  // [b, 1, 1, 1]
    wt = torch::where(total < 0.01 * double(h * w), torch::ones_like(wt), wt);
    const auto n = wt.sum(-1, true) * double(c / g);
    const auto xg = xf.reshape({b, g, c / g, h * w});
    const auto mean = (xg * wt).sum({2, 3}, true) / n;
    const auto centred = xg - mean;
    const auto var = (centred * centred * wt).sum({2, 3}, true) / n;
    auto y = (centred * torch::rsqrt(var + options.eps())).reshape({b, c, h, w});
    if (options.affine()) y = y * this->weight.view({1, c, 1, 1}) + bias.view({1, c, 1, 1});
    return y.contiguous(x.suggest_memory_format());
  }

 protected:
  FORWARD_HAS_DEFAULT_ARGS({1, torch::nn::AnyValue(torch::Tensor())})  // so a Sequential can call forward(x)
};
TORCH_MODULE(FloatGroupNorm);

}  // namespace whvs::model
