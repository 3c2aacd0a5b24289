#include "whvs/model/loss.h"

#include <algorithm>

#include "whvs/core/error.h"
#include "whvs/model/check.h"

namespace whvs::model {

torch::Tensor RowWeights(int64_t height, double alpha, double beta, bool far_at_top,
                         const torch::TensorOptions& options) {
  WHVS_CHECK(height >= 1, "RowWeights height: expected >= 1, got ", height);
  auto o = options.dtype(torch::kFloat);
  auto r = height == 1 ? torch::zeros({1}, o) : torch::linspace(0.0, 1.0, height, o);
  if (!far_at_top) r = r.flip(0);
  return alpha + (1.0 - alpha) * torch::pow(1.0 - r, beta);
}

torch::Tensor DisparityLoss(const torch::Tensor& pred, const torch::Tensor& gt, const torch::Tensor& valid_in,
                            const DisparityLossOptions& o) {
  CheckDim(pred, 4, "DisparityLoss pred", "[B, 1, H, W]");
  CheckSize(pred, 1, 1, "DisparityLoss pred", "[B, 1, H, W]");
  WHVS_CHECK(gt.defined() && gt.sizes() == pred.sizes(), "DisparityLoss gt: expected shape ", pred.sizes(),
             ", got ", gt.defined() ? gt.sizes() : torch::IntArrayRef{});
  WHVS_CHECK(o.alpha() >= 0 && o.alpha() <= 1, "DisparityLossOptions.alpha: expected in [0, 1], got ", o.alpha());
  auto valid = torch::isfinite(gt);
  if (valid_in.defined()) {
    WHVS_CHECK(valid_in.sizes() == pred.sizes(), "DisparityLoss valid: expected shape ", pred.sizes(), ", got ",
               valid_in.sizes());
    valid = valid & (valid_in.to(torch::kFloat) > 0.5);
  }
  const int64_t b = pred.size(0), h = pred.size(2);
  auto top = RowWeights(h, o.alpha(), o.beta(), true, pred.options()).view({1, 1, h, 1});
  torch::Tensor w = top.expand({b, 1, h, 1});
  if (o.far_edge() == FarEdge::kBottom) {
    w = top.flip(2).expand({b, 1, h, 1});
  } else if (o.far_edge() == FarEdge::kFromTruth && h >= 2) {
    // Per sample: compare the mean valid GT disparity of the top and the bottom half.
    torch::NoGradGuard ng;
    auto g = torch::where(valid, gt, torch::zeros_like(gt)).to(torch::kFloat);
    auto vf = valid.to(torch::kFloat);
    auto half = h / 2;
    auto mean = [&](int64_t s, int64_t len) {
      return g.narrow(2, s, len).sum({1, 2, 3}) / vf.narrow(2, s, len).sum({1, 2, 3}).clamp_min(1);
    };
    auto top_far = (mean(0, half) <= mean(h - half, half))
                       .view({b, 1, 1, 1});
    w = torch::where(top_far, top, top.flip(2)).expand({b, 1, h, 1});
  }
  auto err = (pred - torch::where(valid, gt, pred.detach())).abs() * w;
  auto count = valid.sum().clamp_min(1).to(pred.dtype());
  return torch::where(valid, err, torch::zeros_like(err)).sum() / count;
}

}  // namespace whvs::model
