#include "whvs/model/temporal_fusion.h"

#include <cmath>

#include "whvs/core/error.h"
#include "whvs/model/check.h"

namespace whvs::model {

namespace {
double InverseSoftplus(double y) { return std::log(std::expm1(y)); }
double Logit(double p) { return std::log(p / (1.0 - p)); }
}  // namespace

TemporalFusionImpl::TemporalFusionImpl(const TemporalFusionOptions& o) : options(o) {
  WHVS_CHECK(o.sigma_d() > 0, "TemporalFusionOptions.sigma_d: expected > 0 px, got ", o.sigma_d());
  WHVS_CHECK(o.tau_prev() >= 0 && o.tau_prev() <= 1, "TemporalFusionOptions.tau_prev: expected in [0, 1], got ",
             o.tau_prev());
  WHVS_CHECK(o.tau_next() >= 0 && o.tau_next() <= 1, "TemporalFusionOptions.tau_next: expected in [0, 1], got ",
             o.tau_next());
  if (o.learnable()) {
    auto clampt = [](double t) { return std::min(std::max(t, 1e-4), 1.0 - 1e-4); };
    sigma_raw_ = register_parameter("sigma_raw", torch::full({1}, InverseSoftplus(o.sigma_d())));
    tau_prev_raw_ = register_parameter("tau_prev_raw", torch::full({1}, Logit(clampt(o.tau_prev()))));
    tau_next_raw_ = register_parameter("tau_next_raw", torch::full({1}, Logit(clampt(o.tau_next()))));
  }
}

double TemporalFusionImpl::sigma_d() const {
  return options.learnable() ? torch::softplus(sigma_raw_).item<double>() : options.sigma_d();
}
double TemporalFusionImpl::tau_prev() const {
  return options.learnable() ? torch::sigmoid(tau_prev_raw_).item<double>() : options.tau_prev();
}
double TemporalFusionImpl::tau_next() const {
  return options.learnable() ? torch::sigmoid(tau_next_raw_).item<double>() : options.tau_next();
}

torch::Tensor TemporalFusionImpl::forward(const torch::Tensor& d_prev, const torch::Tensor& d_t,
                                          const torch::Tensor& d_next) {
  CheckDim(d_t, 4, "TemporalFusion d_t", "[B, 1, H, W]");
  for (const auto* n : {&d_prev, &d_next}) {
    if (n->defined())
      WHVS_CHECK(n->sizes() == d_t.sizes(), "TemporalFusion neighbour: expected the shape of d_t ",
                 d_t.sizes(), ", got ", n->sizes());
  }
  auto term = [&](const torch::Tensor& n, const torch::Tensor& tau, const torch::Tensor& inv_sigma) {
    if (!n.defined()) return torch::zeros_like(d_t);
    auto diff = n - d_t;
    return tau * torch::exp(-diff.abs() * inv_sigma) * diff;
  };
  torch::Tensor inv_sigma, tp, tn;
  if (options.learnable()) {
    inv_sigma = 1.0 / torch::softplus(sigma_raw_);
    tp = torch::sigmoid(tau_prev_raw_);
    tn = torch::sigmoid(tau_next_raw_);
  } else {
    auto o = d_t.options();
    inv_sigma = torch::full({1}, 1.0 / options.sigma_d(), o);
    tp = torch::full({1}, options.tau_prev(), o);
    tn = torch::full({1}, options.tau_next(), o);
  }
  return d_t + term(d_prev, tp, inv_sigma) + term(d_next, tn, inv_sigma);
}

}  // namespace whvs::model
