#include "whvs/model/correlation.h"

#include <cmath>
#include <limits>

#include "whvs/core/error.h"
#include "whvs/model/check.h"
#include "whvs/model/precision.h"

namespace whvs::model {

CorrelationOutput CorrelationImpl::forward(const torch::Tensor& left, const torch::Tensor& right,
                                           const torch::Tensor& right_weight, const torch::Tensor& centre,
                                           double half_window) {
  CheckDim(left, 4, "Correlation left", "[B, D, H, W]");
  CheckDim(right, 4, "Correlation right", "[B, D, H, W]");
  WHVS_CHECK(left.sizes() == right.sizes(), "Correlation right: expected the shape of left ",
             left.sizes(), ", got ", right.sizes());
  const int64_t d = left.size(1), w = left.size(3);
  Float32Scope fp32;  // scores and soft-argmax in float32 (precision.h)
  // [B, H, W, D] x [B, H, D, W] -> [B, H, W(j), W(k)]
  auto fl = Float(left).permute({0, 2, 3, 1});
  auto fr = Float(right).permute({0, 2, 1, 3});
  auto scores = torch::matmul(fl, fr).div_(std::sqrt(static_cast<double>(d)));

  auto opts = torch::TensorOptions().device(left.device());
  auto j = torch::arange(w, opts.dtype(torch::kLong)).view({w, 1});
  auto k = torch::arange(w, opts.dtype(torch::kLong)).view({1, w});
  auto invalid = k > j;
  if (options.max_disparity() > 0) invalid = invalid | (k < j - options.max_disparity());
  if (centre.defined() && half_window > 0) {
    CheckMap(centre, left.size(0), left.size(2), w, "Correlation centre");
    // |j - k - c(j)| <= half_window, [B, H, W(j), W(k)]; rows left without a candidate keep the old mask
    const auto c = Float(centre).squeeze(1).unsqueeze(-1);  // [B, H, W, 1]
    const auto dist = ((j - k).to(torch::kFloat32).view({1, 1, w, w}) - c).abs();
    auto windowed = invalid.view({1, 1, w, w}) | (dist > half_window);
    const auto empty = windowed.all(-1, true);
    invalid = torch::where(empty, invalid.view({1, 1, w, w}).expand_as(windowed), windowed);
  }
  if (right_weight.defined()) {
    WHVS_CHECK(right_weight.dim() == 4 && right_weight.size(0) == left.size(0) && right_weight.size(1) == 1 &&
                   right_weight.size(2) == left.size(2) && right_weight.size(3) == w,
               "Correlation right_weight: expected [", left.size(0), ", 1, ", left.size(2), ", ", w, "], got ",
               right_weight.sizes());
    // log w per candidate k, [B, H, 1, W(k)] (precision.h LogWeight: an all-occluded row stays finite)
    scores.add_(LogWeight(right_weight).permute({0, 2, 1, 3}));
  }
  scores.masked_fill_(invalid, -std::numeric_limits<float>::infinity());
  auto weights = torch::softmax(scores, -1);

  auto pos = torch::arange(w, opts.dtype(weights.dtype()));
  auto coor = torch::matmul(weights, pos);  // [B, H, W]
  CorrelationOutput out;
  out.coor_right = coor.unsqueeze(1);
  out.disparity = (pos.view({1, 1, w}) - coor).unsqueeze(1);
  if (options.return_weights()) out.weights = weights;
  return out;
}

}  // namespace whvs::model
