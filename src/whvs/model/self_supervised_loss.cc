#include "whvs/model/self_supervised_loss.h"

#include <cmath>
#include <vector>

#include "whvs/core/error.h"

namespace whvs::model {
namespace F = torch::nn::functional;

namespace {

// Mean over window x window pixels (borders replicated), same size as x.
torch::Tensor BoxMean(const torch::Tensor& x, int64_t window) {
  const int64_t r = window / 2;
  auto padded = F::pad(x, F::PadFuncOptions({r, r, r, r}).mode(torch::kReplicate));
  return F::avg_pool2d(padded, F::AvgPool2dFuncOptions(window).stride(1));
}

// Gaussian blur of x (sigma px, taps to 3 sigma, normalized; borders replicated), separable.
torch::Tensor GaussianBlur(const torch::Tensor& x, double sigma) {
  const int64_t r = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(3 * sigma)));
  std::vector<float> g(2 * r + 1);
  float sum = 0;
  for (int64_t i = -r; i <= r; ++i) sum += g[i + r] = std::exp(static_cast<float>(-0.5 * i * i / (sigma * sigma)));
  for (float& v : g) v /= sum;
  const auto k = torch::from_blob(g.data(), {2 * r + 1}, torch::kFloat32).clone().to(x.options());
  auto y = F::conv2d(F::pad(x, F::PadFuncOptions({r, r, 0, 0}).mode(torch::kReplicate)), k.view({1, 1, 1, 2 * r + 1}));
  return F::conv2d(F::pad(y, F::PadFuncOptions({0, 0, r, r}).mode(torch::kReplicate)), k.view({1, 1, 2 * r + 1, 1}));
}

}  // namespace

torch::Tensor WarpByDisparity(const torch::Tensor& right, const torch::Tensor& disparity) {
  WHVS_CHECK(right.dim() == 4 && right.size(1) == 1 && disparity.sizes() == right.sizes(),
             "WarpByDisparity: expected right and disparity of the same shape [B, 1, H, W]");
  const int64_t H = right.size(2), W = right.size(3);
  const auto opt = right.options();
  auto u = torch::arange(W, opt).view({1, 1, 1, W}).expand_as(disparity);
  auto v = torch::arange(H, opt).view({1, 1, H, 1}).expand_as(disparity);
  // grid_sample's normalized coordinates with align_corners: -1 = first pixel, +1 = last.
  auto gx = (u - disparity) * (2.0 / std::max<int64_t>(1, W - 1)) - 1.0;
  auto gy = v * (2.0 / std::max<int64_t>(1, H - 1)) - 1.0;
  auto grid = torch::cat({gx, gy}, 1).permute({0, 2, 3, 1});  // [B, H, W, 2]
  return F::grid_sample(right, grid,
                        F::GridSampleFuncOptions().mode(torch::kBilinear).padding_mode(torch::kBorder).align_corners(true));
}

torch::Tensor BandPassTexture(const torch::Tensor& image, double sigma_fine, double sigma_coarse) {
  return GaussianBlur(image, sigma_fine) - GaussianBlur(image, sigma_coarse);
}

SelfSupervisedLoss ComputeSelfSupervisedLoss(const torch::Tensor& left, const torch::Tensor& right,
                                             const torch::Tensor& disparity, const torch::Tensor& usable,
                                             const SelfSupervisedLossOptions& o) {
  WHVS_CHECK(left.dim() == 4 && left.size(1) == 1 && right.sizes() == left.sizes() &&
                 disparity.sizes() == left.sizes(),
             "self-supervised loss: expected left, right and disparity of the same shape [B, 1, H, W]");
  WHVS_CHECK(o.window() >= 3 && o.window() % 2 == 1, "self-supervised loss: window must be odd and >= 3, got ",
             o.window());
  WHVS_CHECK(o.sigma_fine() > 0 && o.sigma_coarse() > o.sigma_fine(),
             "self-supervised loss: expected 0 < sigma_fine < sigma_coarse, got ", o.sigma_fine(), ", ", o.sigma_coarse());
  WHVS_CHECK(o.keep() > 0 && o.keep() <= 1, "self-supervised loss: keep must be in (0, 1], got ", o.keep());
  const int64_t W = left.size(3), w = o.window();
  // Photometric: local ZNCC of the band-passed textures.
  const auto a = BandPassTexture(left, o.sigma_fine(), o.sigma_coarse());
  const auto b = BandPassTexture(WarpByDisparity(right, disparity), o.sigma_fine(), o.sigma_coarse());
  const auto ma = BoxMean(a, w), mb = BoxMean(b, w);
  const auto va = (BoxMean(a * a, w) - ma * ma).clamp_min(0), vb = (BoxMean(b * b, w) - mb * mb).clamp_min(0);
  const auto cov = BoxMean(a * b, w) - ma * mb;
  const auto zncc = cov / (va * vb + 1e-12).sqrt();
  const auto rho = (1 - zncc.clamp(-1, 1)) * 0.5;
  torch::Tensor counted;
  {
    torch::NoGradGuard ng;
    const auto u = torch::arange(W, left.options()).view({1, 1, 1, W});
    const auto target = u - disparity;
    auto ok = (target >= 0) & (target <= W - 1);
    const double t2 = o.min_texture() * o.min_texture();
    ok = ok & (va > t2) & (vb > t2) & torch::isfinite(rho);
    if (usable.defined()) ok = ok & (usable > 0.5);
    counted = ok.to(torch::kFloat32);
    if (o.keep() < 1) {  // per sample: the best-matching `keep` share
      for (int64_t s = 0; s < left.size(0); ++s) {
        auto r = rho[s].detach().masked_select(ok[s]);
        if (r.numel() == 0) continue;
        const int64_t k = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(o.keep() * r.numel())));
        const double cut = std::get<0>(torch::kthvalue(r, k)).item<double>();
        counted[s].mul_((rho[s].detach() <= cut).to(torch::kFloat32));
      }
    }
  }
  SelfSupervisedLoss out;
  const auto n = counted.sum();
  out.photometric = (rho * counted).sum() / n.clamp_min(1.0);
  // Smoothness: edge-aware second differences.
  const auto duu = disparity.narrow(3, 2, W - 2) - 2 * disparity.narrow(3, 1, W - 2) + disparity.narrow(3, 0, W - 2);
  const int64_t H = left.size(2);
  const auto dvv = disparity.narrow(2, 2, H - 2) - 2 * disparity.narrow(2, 1, H - 2) + disparity.narrow(2, 0, H - 2);
  const auto gu = (left.narrow(3, 2, W - 2) - left.narrow(3, 0, W - 2)).abs() * 0.5;
  const auto gv = (left.narrow(2, 2, H - 2) - left.narrow(2, 0, H - 2)).abs() * 0.5;
  out.smoothness = (duu.abs() * torch::exp(-gu / o.edge_scale())).mean() +
                   (dvv.abs() * torch::exp(-gv / o.edge_scale())).mean();
  out.total = out.photometric + o.smoothness_weight() * out.smoothness;
  out.rho = rho.detach();
  out.counted = counted;
  return out;
}

std::pair<torch::Tensor, torch::Tensor> MirroredInputs(const torch::Tensor& left, const torch::Tensor& right) {
  return {torch::flip(right, {3}), torch::flip(left, {3})};
}

torch::Tensor LeftRightConsistency(const torch::Tensor& d, const torch::Tensor& dr, const torch::Tensor& usable,
                                   double max_error_px) {
  WHVS_CHECK(d.dim() == 4 && d.size(1) == 1 && dr.sizes() == d.sizes(),
             "left-right consistency: expected both disparities of the same shape [B, 1, H, W]");
  WHVS_CHECK(max_error_px > 0, "left-right consistency: max_error_px must be > 0, got ", max_error_px);
  const int64_t W = d.size(3);
  const auto e = d - WarpByDisparity(dr, d);
  torch::Tensor counted;
  {
    torch::NoGradGuard ng;
    const auto target = torch::arange(W, d.options()).view({1, 1, 1, W}) - d;
    auto ok = (target >= 0) & (target <= W - 1) & (e.abs() < max_error_px) & torch::isfinite(e);
    if (usable.defined()) ok = ok & (usable > 0.5);
    counted = ok.to(torch::kFloat32);
  }
  return ((e * e + 1e-4).sqrt() * counted).sum() / counted.sum().clamp_min(1.0);
}

torch::Tensor TemporalConsistency(const torch::Tensor& prev, const torch::Tensor& cur, const torch::Tensor& next,
                                  const torch::Tensor& usable, double max_error_px) {
  WHVS_CHECK(cur.dim() == 4 && cur.size(1) == 1 && prev.sizes() == cur.sizes() && next.sizes() == cur.sizes(),
             "temporal consistency: expected three disparities of the same shape [B, 1, H, W]");
  WHVS_CHECK(max_error_px > 0, "temporal consistency: max_error_px must be > 0, got ", max_error_px);
  const auto r = cur - 0.5 * (prev + next);
  torch::Tensor counted;
  {
    torch::NoGradGuard ng;
    auto ok = (r.abs() < max_error_px) & torch::isfinite(r);
    if (usable.defined()) ok = ok & (usable > 0.5);
    counted = ok.to(torch::kFloat32);
  }
  return ((r * r + 1e-4).sqrt() * counted).sum() / counted.sum().clamp_min(1.0);
}

}  // namespace whvs::model
