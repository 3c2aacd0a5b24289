#include "whvs/model/refine.h"

#include <cmath>
#include <vector>

#include <ATen/Parallel.h>

#include "whvs/core/error.h"
#include "whvs/model/check.h"
#include "whvs/model/decoder.h"
#include "whvs/model/encoders.h"
#include "whvs/model/precision.h"

namespace whvs::model {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

torch::Tensor WarpHorizontal(const torch::Tensor& f, const torch::Tensor& shift) {
  CheckDim(f, 4, "WarpHorizontal f", "[B, C, h, w]");
  CheckDim(shift, 4, "WarpHorizontal shift", "[B, 1, h, w]");
  const int64_t b = f.size(0), h = f.size(2), w = f.size(3);
  WHVS_CHECK(shift.size(0) == b && shift.size(1) == 1 && shift.size(2) == h && shift.size(3) == w,
             "WarpHorizontal shift: expected [", b, ", 1, ", h, ", ", w, "], got ", shift.sizes());
  // grid_sample with align_corners = true: pixel x <-> 2 x / (w - 1) - 1.
  const auto opt = torch::TensorOptions().dtype(f.dtype()).device(f.device());
  auto xs = torch::arange(w, opt).view({1, 1, w}).expand({b, h, w});
  auto ys = torch::arange(h, opt).view({1, h, 1}).expand({b, h, w});
  auto gx = (xs - shift.squeeze(1)) * (2.0 / std::max<int64_t>(1, w - 1)) - 1.0;
  auto gy = ys * (2.0 / std::max<int64_t>(1, h - 1)) - 1.0;
  auto grid = torch::stack({gx, gy}, 3);
  return F::grid_sample(f, grid, F::GridSampleFuncOptions().mode(torch::kBilinear).padding_mode(torch::kZeros).align_corners(true));
}

torch::Tensor LocalCorrelationGeneric(const torch::Tensor& fl, const torch::Tensor& fr, const torch::Tensor& d,
                                      int64_t radius) {
  const double norm = 1.0 / std::sqrt(static_cast<double>(fl.size(1)));
  std::vector<torch::Tensor> c;
  c.reserve(2 * radius + 1);
  for (int64_t o = -radius; o <= radius; ++o)
    c.push_back((fl * WarpHorizontal(fr, d + static_cast<double>(o))).sum(1, true) * norm);
  return torch::cat(c, 1);
}

namespace {

// The same numbers without autograd, in one pass. The sample of candidate o lies at
// p - o with p = x - d(x): its bilinear weights (1 - a, a), a = p - floor(p), are the same for
// every o, so c_o = (1 - a) D(x0 - o) + a D(x0 - o + 1) with x0 = floor(p) and
// D(k) = <fl(x), fr(k)> (zero for k outside the row): 2 radius + 2 dot products per pixel
// instead of 2 radius + 1 warped copies of fr.
torch::Tensor LocalCorrelationFast(const torch::Tensor& fl_in, const torch::Tensor& fr_in, const torch::Tensor& d_in,
                                   int64_t radius) {
  const int64_t b = fl_in.size(0), c = fl_in.size(1), h = fl_in.size(2), w = fl_in.size(3);
  auto fl = fl_in.permute({0, 2, 3, 1}).contiguous(), fr = fr_in.permute({0, 2, 3, 1}).contiguous();  // [B,h,w,C]
  auto d = d_in.contiguous();
  const int64_t n = 2 * radius + 1;
  auto out = torch::empty({b, n, h, w}, fl.options());
  const float* pl = fl.data_ptr<float>();
  const float* pr = fr.data_ptr<float>();
  const float* pd = d.data_ptr<float>();
  float* po = out.data_ptr<float>();
  const float norm = static_cast<float>(1.0 / std::sqrt(static_cast<double>(c)));
  at::parallel_for(0, b * h, 8, [&](int64_t r0, int64_t r1) {
    std::vector<float> dots(static_cast<size_t>(n + 1));
    for (int64_t r = r0; r < r1; ++r) {
      const int64_t bi = r / h, y = r % h;
      const float* lrow = pl + r * w * c;
      const float* rrow = pr + r * w * c;
      const float* drow = pd + r * w;
      for (int64_t x = 0; x < w; ++x) {
        const float p = static_cast<float>(x) - drow[x];
        const float x0f = std::floor(p);
        const float a = p - x0f;
        const int64_t x0 = static_cast<int64_t>(x0f);
        const float* l = lrow + x * c;
        // dots[i] = D(x0 - radius + i), i = 0 .. 2 radius + 1
        for (int64_t i = 0; i <= n; ++i) {
          const int64_t k = x0 - radius + i;
          float s = 0.f;
          if (k >= 0 && k < w) {
            const float* q = rrow + k * c;
            for (int64_t ch = 0; ch < c; ++ch) s += l[ch] * q[ch];
          }
          dots[static_cast<size_t>(i)] = s;
        }
        // candidate o (channel o + radius) uses D(x0 - o) = dots[radius - o], D(x0 - o + 1) = dots[radius - o + 1]
        for (int64_t o = -radius; o <= radius; ++o) {
          const size_t i = static_cast<size_t>(radius - o);
          po[((bi * n + (o + radius)) * h + y) * w + x] = ((1.f - a) * dots[i] + a * dots[i + 1]) * norm;
        }
      }
    }
  });
  return out;
}

}  // namespace

torch::Tensor LocalCorrelation(const torch::Tensor& fl, const torch::Tensor& fr, const torch::Tensor& d,
                               int64_t radius) {
  CheckDim(fl, 4, "LocalCorrelation fl", "[B, C, h, w]");
  WHVS_CHECK(fr.sizes() == fl.sizes(), "LocalCorrelation fr: expected the shape of fl ", fl.sizes(), ", got ",
             fr.sizes());
  CheckDim(d, 4, "LocalCorrelation d", "[B, 1, h, w]");
  WHVS_CHECK(d.size(0) == fl.size(0) && d.size(1) == 1 && d.size(2) == fl.size(2) && d.size(3) == fl.size(3),
             "LocalCorrelation d: expected [", fl.size(0), ", 1, ", fl.size(2), ", ", fl.size(3), "], got ", d.sizes());
  WHVS_CHECK(radius >= 0, "LocalCorrelation radius: expected >= 0, got ", radius);
  const bool grad = torch::GradMode::is_enabled() && (fl.requires_grad() || fr.requires_grad() || d.requires_grad());
  const bool fast = !grad && fl.device().is_cpu() && fl.scalar_type() == torch::kFloat32 &&
                    fr.scalar_type() == torch::kFloat32 && d.scalar_type() == torch::kFloat32;
  return fast ? LocalCorrelationFast(fl, fr, d, radius) : LocalCorrelationGeneric(fl, fr, d, radius);
}

RefineImpl::RefineImpl(const RefineOptions& o) : options(o) {
  WHVS_CHECK(o.in_channels() == 1 || o.in_channels() == 3, "RefineOptions.in_channels: expected 1 or 3, got ",
             o.in_channels());
  WHVS_CHECK(o.iterations() >= 1, "RefineOptions.iterations: expected >= 1, got ", o.iterations());
  WHVS_CHECK(o.radius() >= 1 && o.radius() <= 16, "RefineOptions.radius: expected 1..16, got ", o.radius());
  WHVS_CHECK(o.feature_channels() >= 8 && o.hidden() >= 8, "RefineOptions: feature_channels and hidden must be >= 8");
  const int64_t c = o.feature_channels(), hdn = o.hidden();
  const int64_t mid = std::max<int64_t>(8, c * 3 / 4) / 8 * 8;
  encoder_ = register_module(
      "encoder", nn::Sequential(nn::Conv2d(nn::Conv2dOptions(o.in_channels(), mid, 5).stride(2).padding(2)),
                                nn::ReLU(nn::ReLUOptions(true)),
                                nn::Conv2d(nn::Conv2dOptions(mid, c, 3).stride(2).padding(1)),
                                nn::ReLU(nn::ReLUOptions(true)), ResidualBlock(ResidualBlockOptions(c, c, 1)),
                                nn::Conv2d(nn::Conv2dOptions(c, c, 3).padding(1))));
  const int64_t in = 2 * o.radius() + 1 + c;
  head_ = register_module("head", nn::Sequential(nn::Conv2d(nn::Conv2dOptions(in, hdn, 3).padding(1)),
                                                 nn::ReLU(nn::ReLUOptions(true)),
                                                 nn::Conv2d(nn::Conv2dOptions(hdn, hdn, 3).padding(1)),
                                                 nn::ReLU(nn::ReLUOptions(true))));
  delta_ = register_module("delta", nn::Conv2d(nn::Conv2dOptions(hdn, 1, 3).padding(1)));
  {
    torch::NoGradGuard ng;  // a fresh stage passes its input through
    delta_->weight.zero_();
    delta_->bias.zero_();
  }
  mask_ = register_module("mask", nn::Sequential(nn::Conv2d(nn::Conv2dOptions(hdn, 2 * hdn, 3).padding(1)),
                                                 nn::ReLU(nn::ReLUOptions(true)),
                                                 nn::Conv2d(nn::Conv2dOptions(2 * hdn, 9 * 16, 1))));
}

RefineOutput RefineImpl::forward(const torch::Tensor& left, const torch::Tensor& right, const torch::Tensor& d8,
                                 const torch::Tensor& position_weight) {
  CheckDim(left, 4, "Refine left", "[B, C, H, W]");
  WHVS_CHECK(right.sizes() == left.sizes(), "Refine right: expected the shape of left ", left.sizes(), ", got ",
             right.sizes());
  CheckSize(left, 1, options.in_channels(), "Refine left", "[B, C, H, W]");
  WHVS_CHECK(left.size(2) % 8 == 0 && left.size(3) % 8 == 0, "Refine left: height and width must be multiples of 8, got ",
             left.sizes());
  CheckDim(d8, 4, "Refine d8", "[B, 1, H/8, W/8]");
  const int64_t b = left.size(0), h = left.size(2) / 4, w = left.size(3) / 4;
  WHVS_CHECK(d8.size(0) == b && d8.size(1) == 1 && d8.size(2) * 2 == h && d8.size(3) * 2 == w,
             "Refine d8: expected [", b, ", 1, ", h / 2, ", ", w / 2, "], got ", d8.sizes());
  CheckMap(position_weight, 2 * b, left.size(2), left.size(3), "Refine position_weight");
  auto feats = Float(ForwardWeighted(encoder_, ChannelsLast(torch::cat({left, right}, 0)),
                                     position_weight))
                   .contiguous();
  auto fl = feats.narrow(0, 0, b), fr = feats.narrow(0, b, b);
  auto d = 2.0 * F::interpolate(d8.detach(), F::InterpolateFuncOptions()
                                                 .size(std::vector<int64_t>{h, w})
                                                 .mode(torch::kBilinear)
                                                 .align_corners(false));
  RefineOutput out;
  torch::Tensor hidden;
  for (int64_t i = 0; i < options.iterations(); ++i) {
    if (i > 0) d = d.detach();
    auto cost = LocalCorrelation(fl, fr, d, options.radius());
    hidden = head_->forward(torch::cat({cost, fl}, 1).contiguous(torch::MemoryFormat::ChannelsLast));
    d = d + Float(delta_->forward(hidden));
    out.quarter.push_back(d);
  }
  out.full = ConvexUpsample(d, mask_->forward(hidden), 4);
  return out;
}

}  // namespace whvs::model
