#include "whvs/model/attention.h"

#include <algorithm>
#include <cmath>

#include "whvs/core/error.h"
#include "whvs/model/check.h"
#include "whvs/model/precision.h"

namespace whvs::model {

namespace {
void CheckQkv(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v) {
  CheckDim(q, 3, "attention q", "[B, N, D]");
  CheckDim(k, 3, "attention k", "[B, M, D]");
  CheckDim(v, 3, "attention v", "[B, M, Cv]");
  WHVS_CHECK(k.size(0) == q.size(0) && k.size(2) == q.size(2), "attention k: expected [",
             q.size(0), ", M, ", q.size(2), "], got ", k.sizes());
  WHVS_CHECK(v.size(0) == k.size(0) && v.size(1) == k.size(1), "attention v: expected [",
             k.size(0), ", ", k.size(1), ", Cv], got ", v.sizes());
}
// log w as an additive score bias [B, 1, M] (undefined without weights; precision.h LogWeight).
torch::Tensor LogWeights(const torch::Tensor& w, const torch::Tensor& k) {
  if (!w.defined()) return {};
  WHVS_CHECK(w.dim() == 2 && w.size(0) == k.size(0) && w.size(1) == k.size(1), "attention key weights: expected [",
             k.size(0), ", ", k.size(1), "], got ", w.sizes());
  return LogWeight(w).unsqueeze(1);
}
}  // namespace

torch::Tensor BlockedAttention(const torch::Tensor& q_in, const torch::Tensor& k_in,
                               const torch::Tensor& v_in, double scale, int64_t block_size,
                               const torch::Tensor& w) {
  CheckQkv(q_in, k_in, v_in);
  const torch::Tensor logw = LogWeights(w, k_in);
  WHVS_CHECK(block_size > 0, "attention block_size: expected > 0, got ", block_size);
  const int64_t b = q_in.size(0), n = q_in.size(1), m = k_in.size(1);
  // Fold the scale into q once (N*D multiplies instead of N*M).
  auto q = (q_in * scale).contiguous();
  auto kt = k_in.transpose(1, 2).contiguous();  // [B, D, M]
  auto v = v_in.contiguous();
  auto out = torch::empty({b, n, v.size(2)}, v.options());
  const int64_t bs = std::min(block_size, n);
  auto buf = torch::empty({bs, m}, q.options());  // reused for every block
  for (int64_t bi = 0; bi < b; ++bi) {
    auto qb = q[bi], ktb = kt[bi], vb = v[bi], ob = out[bi];
    const torch::Tensor bias = logw.defined() ? logw[bi] : torch::Tensor();  // [1, M]
    for (int64_t s = 0; s < n; s += bs) {
      const int64_t len = std::min(bs, n - s);
      auto scores = buf.narrow(0, 0, len);  // contiguous rows
      torch::mm_out(scores, qb.narrow(0, s, len), ktb);
      if (bias.defined()) scores.add_(bias);
      // In-place row softmax: ATen's vectorised kernel does max, exp and normalisation per
      // row (reading each element before writing it), about 2x faster here than separate
      // max / sub_ / exp_ / sum passes over the block (measured at 1/16).
      at::softmax_out(scores, scores, 1);
      auto o = ob.narrow(0, s, len);
      torch::mm_out(o, scores, vb);
    }
  }
  return out;
}

torch::Tensor NaiveAttention(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                             double scale, const torch::Tensor& w) {
  CheckQkv(q, k, v);
  auto scores = torch::matmul(q, k.transpose(1, 2)) * scale;
  if (w.defined()) scores = scores + LogWeights(w, k);
  return torch::matmul(torch::softmax(scores, -1), v);
}

torch::Tensor LinearAttention(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                              const torch::Tensor& w) {
  CheckQkv(q, k, v);
  auto pq = torch::elu(q) + 1, pk = torch::elu(k) + 1;        // [B, N, D], [B, M, D]
  if (w.defined()) {
    WHVS_CHECK(w.dim() == 2 && w.size(0) == k.size(0) && w.size(1) == k.size(1), "attention key weights: expected [",
               k.size(0), ", ", k.size(1), "], got ", w.sizes());
    pk = pk * w.unsqueeze(2);
  }
  auto kv = torch::matmul(pk.transpose(1, 2), v);               // [B, D, Cv]
  auto z = pk.sum(1, /*keepdim=*/true).transpose(1, 2);         // [B, D, 1]
  return torch::matmul(pq, kv) / torch::matmul(pq, z).clamp_min(1e-6);
}

AttentionImpl::AttentionImpl(const AttentionOptions& o) : options(o) {
  WHVS_CHECK(o.key_dim() > 0, "AttentionOptions.key_dim: expected > 0, got ", o.key_dim());
  WHVS_CHECK(o.block_size() > 0, "AttentionOptions.block_size: expected > 0, got ", o.block_size());
  namespace nn = torch::nn;
  query = register_module("query", nn::Conv2d(nn::Conv2dOptions(o.feature_channels(), o.key_dim(), 1)));
  key = register_module("key", nn::Conv2d(nn::Conv2dOptions(o.feature_channels(), o.key_dim(), 1)));
}

torch::Tensor AttentionImpl::forward(const torch::Tensor& reference, const torch::Tensor& values,
                                     const torch::Tensor& key_weight) {
  CheckDim(reference, 4, "Attention reference", "[B, C, H, W]");
  CheckSize(reference, 1, options.feature_channels(), "Attention reference", "[B, C, H, W]");
  CheckDim(values, 4, "Attention values", "[B, Cv, H, W]");
  WHVS_CHECK(values.size(0) == reference.size(0) && values.size(2) == reference.size(2) &&
                 values.size(3) == reference.size(3),
             "Attention values: expected [", reference.size(0), ", Cv, ", reference.size(2), ", ",
             reference.size(3), "], got ", values.sizes());
  const int64_t b = values.size(0), cv = values.size(1), h = values.size(2), w = values.size(3);
  Float32Scope fp32;  // a weighted mean of disparities: float32 (precision.h)
  auto q = query(Float(reference)).flatten(2).transpose(1, 2);  // [B, N, D]
  auto k = key(Float(reference)).flatten(2).transpose(1, 2);
  auto v = Float(values).flatten(2).transpose(1, 2);            // [B, N, Cv]
  torch::Tensor kw;
  if (key_weight.defined()) {
    WHVS_CHECK(key_weight.dim() == 4 && key_weight.size(0) == b && key_weight.size(1) == 1 &&
                   key_weight.size(2) == h && key_weight.size(3) == values.size(3),
               "Attention key_weight: expected [", b, ", 1, ", h, ", ", values.size(3), "], got ", key_weight.sizes());
    kw = Float(key_weight).flatten(1);  // [B, N]
  }
  torch::Tensor out;
  if (options.kind() == AttentionKind::kLinear) {
    out = LinearAttention(q, k, v, kw);
  } else if (torch::GradMode::is_enabled()) {
    // Training: autograd through the blocked loop would keep every block's scores anyway;
    // use the plain formulation (fine for training crops, not for full-frame inference).
    out = NaiveAttention(q, k, v, 1.0 / std::sqrt(static_cast<double>(options.key_dim())), kw);
  } else {
    out = BlockedAttention(q, k, v, 1.0 / std::sqrt(static_cast<double>(options.key_dim())),
                           options.block_size(), kw);
  }
  return out.transpose(1, 2).reshape({b, cv, h, w});
}

}  // namespace whvs::model
