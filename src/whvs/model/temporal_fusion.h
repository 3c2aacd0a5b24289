// Temporal fusion of three consecutive disparity maps (paper §4.3, Eqs. 15-16):
//   m_{a->b} = exp(-|d_a^0 - d_b^0| / σ_d)                                     (Eq. 15)
//   d_t = d_t^0 + τ_{-1} m_{t-1->t} (d_{t-1}^0 - d_t^0) + τ_1 m_{t+1->t} (d_{t+1}^0 - d_t^0)  (Eq. 16)
// Pixels where a neighbour disagrees by much more than σ_d (a moving crest, an occlusion)
// keep their own value; where the neighbours agree the frame is pulled towards them, which
// suppresses frame-to-frame matching noise (σ_t in Table 3).
//
// σ_d, τ_{-1}, τ_1 are set (defaults below, in full-resolution pixels) or learned
// (`learnable`): then they are parameters, σ_d = softplus(raw) > 0 and τ = sigmoid(raw) in
// (0, 1), initialised at the set values. The defaults σ_d = 1 px, τ = 0.25 are a starting
// point, not a measurement; tune them on the synthetic sequences' σ_t and EPE.
// The sequence pipeline applies this at inference to the network outputs of t-1, t, t+1;
// at the first/last frame of a sequence the missing neighbour is replaced by d_t (no-op term).
#pragma once

#include <torch/torch.h>

namespace whvs::model {

struct TemporalFusionOptions {
  TORCH_ARG(double, sigma_d) = 1.0;    // pixels (full resolution)
  TORCH_ARG(double, tau_prev) = 0.25;  // τ_{-1} in [0, 1]
  TORCH_ARG(double, tau_next) = 0.25;  // τ_1 in [0, 1]
  TORCH_ARG(bool, learnable) = false;
};

class TemporalFusionImpl : public torch::nn::Module {
 public:
  explicit TemporalFusionImpl(const TemporalFusionOptions& options = {});
  // d_prev, d_t, d_next: [B, 1, H, W] (same shape); an undefined neighbour counts as d_t.
  torch::Tensor forward(const torch::Tensor& d_prev, const torch::Tensor& d_t, const torch::Tensor& d_next);

  double sigma_d() const;
  double tau_prev() const;
  double tau_next() const;

  TemporalFusionOptions options;

 private:
  torch::Tensor sigma_raw_, tau_prev_raw_, tau_next_raw_;  // learnable only
};
TORCH_MODULE(TemporalFusion);

}  // namespace whvs::model
