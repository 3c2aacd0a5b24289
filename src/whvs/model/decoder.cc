#include "whvs/model/decoder.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <ATen/Parallel.h>

#include "whvs/core/error.h"
#include "whvs/model/check.h"
#include "whvs/model/precision.h"

namespace whvs::model {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

namespace {

// The weights' softmax and the weighted sum of ConvexUpsampleGeneric for the coarse rows
// [r0, r1) (r = b h + y), in one pass: mask in channels_last order ([B, h, w, 9 f f]), d
// [B, 1, h, w] contiguous, out [B, 1, h f, w f]. Compiled for AVX-512, AVX2 and the baseline,
// picked at run time (the exponentials vectorize; CMakeLists: -fno-math-errno).
__attribute__((target_clones("avx512f", "avx2", "default"))) void ConvexRows(const float* pm, const float* pd,
                                                                             float* po, int64_t h, int64_t w,
                                                                             int64_t f, int64_t r0, int64_t r1) {
  const int64_t ff = f * f, channels = 9 * ff;
  std::vector<float> mx(ff), sum(ff), acc(ff);
  for (int64_t r = r0; r < r1; ++r) {
    const int64_t bi = r / h, y = r % h;
    for (int64_t x = 0; x < w; ++x) {
      const float* m = pm + (r * w + x) * channels;
      float nb[9];  // the 3 x 3 neighbours of (y, x), edge replicated, times f
      for (int ky = 0; ky < 3; ++ky)
        for (int kx = 0; kx < 3; ++kx) {
          const int64_t yy = std::clamp<int64_t>(y + ky - 1, 0, h - 1), xx = std::clamp<int64_t>(x + kx - 1, 0, w - 1);
          nb[ky * 3 + kx] = pd[(bi * h + yy) * w + xx] * static_cast<float>(f);
        }
      for (int64_t s = 0; s < ff; ++s) mx[s] = m[s], sum[s] = 0.f, acc[s] = 0.f;
      for (int k = 1; k < 9; ++k)
        for (int64_t s = 0; s < ff; ++s) mx[s] = std::max(mx[s], m[k * ff + s]);
      for (int k = 0; k < 9; ++k) {
        const float* mk = m + k * ff;
#pragma omp simd
        for (int64_t s = 0; s < ff; ++s) {
          const float e = std::exp(mk[s] - mx[s]);
          sum[s] += e;
          acc[s] += e * nb[k];
        }
      }
      for (int64_t i = 0; i < f; ++i)
        for (int64_t j = 0; j < f; ++j) po[((r * f + i) * w + x) * f + j] = acc[i * f + j] / sum[i * f + j];
    }
  }
}

torch::Tensor ConvexUpsampleFast(const torch::Tensor& d_in, const torch::Tensor& mask_in, int64_t f) {
  const int64_t b = d_in.size(0), h = d_in.size(2), w = d_in.size(3);
  const auto mask = mask_in.contiguous(torch::MemoryFormat::ChannelsLast);
  const auto d = d_in.contiguous();
  auto out = torch::empty({b, 1, h * f, w * f}, d.options());
  const float* pm = mask.data_ptr<float>();
  const float* pd = d.data_ptr<float>();
  float* po = out.data_ptr<float>();
  at::parallel_for(0, b * h, 4, [&](int64_t r0, int64_t r1) { ConvexRows(pm, pd, po, h, w, f, r0, r1); });
  return out;
}

}  // namespace

torch::Tensor ConvexUpsampleGeneric(const torch::Tensor& d, const torch::Tensor& mask, int64_t f) {
  const int64_t b = d.size(0), h = d.size(2), w = d.size(3);
  Float32Scope fp32;  // convex weights and the disparity: float32 (precision.h)
  auto m = torch::softmax(Float(mask).reshape({b, 1, 9, f, f, h, w}), 2);  // reshape: mask may be channels_last
  // Replicate-pad (not zero-pad) so that border pixels stay convex combinations of real values.
  auto padded = F::pad(Float(d) * static_cast<double>(f), F::PadFuncOptions({1, 1, 1, 1}).mode(torch::kReplicate));
  auto u = F::unfold(padded, F::UnfoldFuncOptions({3, 3}));  // [B, 9, h*w]
  u = u.reshape({b, 1, 9, 1, 1, h, w});
  auto out = (m * u).sum(2);                       // [B, 1, f, f, h, w]
  return out.permute({0, 1, 4, 2, 5, 3}).reshape({b, 1, h * f, w * f});
}

torch::Tensor ConvexUpsample(const torch::Tensor& d, const torch::Tensor& mask, int64_t f) {
  CheckDim(d, 4, "ConvexUpsample d", "[B, 1, h, w]");
  CheckSize(d, 1, 1, "ConvexUpsample d", "[B, 1, h, w]");
  CheckDim(mask, 4, "ConvexUpsample mask", "[B, 9*f*f, h, w]");
  WHVS_CHECK(mask.size(0) == d.size(0) && mask.size(1) == 9 * f * f && mask.size(2) == d.size(2) &&
                 mask.size(3) == d.size(3),
             "ConvexUpsample mask: expected [", d.size(0), ", ", 9 * f * f, ", ", d.size(2), ", ",
             d.size(3), "], got ", mask.sizes());
  // Inference on the CPU: one fused pass instead of the generic form's softmax over a 7-D
  // view, its copy and its product (the largest non-convolution cost of a strip).
  const bool grad = torch::GradMode::is_enabled() && (d.requires_grad() || mask.requires_grad());
  if (!grad && d.device().is_cpu() && mask.device().is_cpu()) {
    Float32Scope fp32;
    return ConvexUpsampleFast(Float(d), Float(mask), f);
  }
  return ConvexUpsampleGeneric(d, mask, f);
}

DecoderImpl::DecoderImpl(const DecoderOptions& o) : options(o) {
  WHVS_CHECK(o.num_scales() >= 1 && o.num_scales() <= 3, "DecoderOptions.num_scales: expected 1..3, got ",
             o.num_scales());
  WHVS_CHECK(static_cast<int64_t>(o.context_channels().size()) >= o.num_scales(),
             "DecoderOptions.context_channels: expected at least ", o.num_scales(), " entries");
  for (int64_t s = 0; s < o.num_scales(); ++s) {
    const bool coarsest = s == o.num_scales() - 1;
    const int64_t in = o.context_channels()[s] + 2 + (coarsest ? 0 : 1);
    auto head = nn::Sequential(
        nn::Conv2d(nn::Conv2dOptions(in, o.hidden(), 3).padding(1)), nn::ReLU(nn::ReLUOptions(true)),
        nn::Conv2d(nn::Conv2dOptions(o.hidden(), o.hidden(), 3).padding(1)), nn::ReLU(nn::ReLUOptions(true)));
    heads_.push_back(register_module("head" + std::to_string(s), head));
    auto res = nn::Conv2d(nn::Conv2dOptions(o.hidden(), 1, 3).padding(1));
    {
      // Start as "take the base estimate": zero residual.
      torch::NoGradGuard ng;
      res->weight.zero_();
      res->bias.zero_();
    }
    residual_.push_back(register_module("residual" + std::to_string(s), res));
  }
  const int64_t f = o.upsample_factor();
  WHVS_CHECK(f >= 0, "DecoderOptions.upsample_factor: expected >= 0, got ", f);
  if (f > 0)  // 0: no full-resolution output (WhvsNet with the 1/4 refinement stage)
    mask_ = register_module("mask", nn::Sequential(nn::Conv2d(nn::Conv2dOptions(o.hidden(), 2 * o.hidden(), 3).padding(1)),
                                                 nn::ReLU(nn::ReLUOptions(true)),
                                                 nn::Conv2d(nn::Conv2dOptions(2 * o.hidden(), 9 * f * f, 1))));
}

DecoderOutput DecoderImpl::forward(const std::vector<torch::Tensor>& context,
                                   const std::vector<torch::Tensor>& d_scale,
                                   const std::vector<torch::Tensor>& d_match) {
  const auto ns = static_cast<size_t>(options.num_scales());
  WHVS_CHECK(context.size() == ns && d_scale.size() == ns && d_match.size() == ns,
             "Decoder inputs: expected ", ns, " scales of context, d_scale, d_match; got ", context.size(),
             ", ", d_scale.size(), ", ", d_match.size());
  const double k = options.disparity_input_scale();
  DecoderOutput out;
  out.per_scale.resize(ns);
  torch::Tensor prev, hidden;
  for (int64_t s = options.num_scales() - 1; s >= 0; --s) {
    CheckDim(context[s], 4, "Decoder context[" + std::to_string(s) + "]", "[B, C, h, w]");
    CheckSize(context[s], 1, options.context_channels()[s], "Decoder context[" + std::to_string(s) + "]",
              "[B, C, h, w]");
    const auto sz = context[s].sizes();
    for (const auto* t : {&d_scale[s], &d_match[s]}) {
      CheckDim(*t, 4, "Decoder disparity[" + std::to_string(s) + "]", "[B, 1, h, w]");
      WHVS_CHECK(t->size(0) == sz[0] && t->size(1) == 1 && t->size(2) == sz[2] && t->size(3) == sz[3],
                 "Decoder disparity[", s, "]: expected [", sz[0], ", 1, ", sz[2], ", ", sz[3], "], got ",
                 t->sizes());
    }
    std::vector<torch::Tensor> in{Float(context[s]), d_scale[s] * k, d_match[s] * k};
    torch::Tensor base = d_scale[s];
    if (prev.defined()) {
      base = 2.0 * F::interpolate(prev, F::InterpolateFuncOptions()
                                            .size(std::vector<int64_t>{sz[2], sz[3]})
                                            .mode(torch::kBilinear)
                                            .align_corners(false));
      in.push_back(base * k);
    }
    hidden = heads_[s]->forward(torch::cat(in, 1));
    prev = base + Float(residual_[s]->forward(hidden));
    out.per_scale[s] = prev;
  }
  if (mask_) out.full = ConvexUpsample(prev, mask_->forward(hidden), options.upsample_factor());
  return out;
}

}  // namespace whvs::model
