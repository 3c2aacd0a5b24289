// Extrinsic FiLM (paper Eq. 8): F <- F ⊙ (1 + γ) + β, with the channel-wise (γ, β) produced
// by an MLP from the flattened extrinsics e = [vec(R), T] in R^12 (R row-major, then T; the
// OpenCV/WASS convention x_cam1 = R x_cam0 + T, T in baseline units as written by WASS).
//
// The last linear layer is zero-initialised, so a freshly built FiLM is the identity (γ = β = 0)
// and the network starts as if unconditioned; training moves it away only as far as the pose
// helps. With zero MLP output the module is exactly the identity (tested).
#pragma once

#include <torch/torch.h>

namespace whvs::model {

struct FilmOptions {
  explicit FilmOptions(int64_t channels = 128) : channels_(channels) {}
  TORCH_ARG(int64_t, channels);              // C of the modulated feature map
  TORCH_ARG(int64_t, extrinsics_dim) = 12;   // [vec(R), T]
  TORCH_ARG(int64_t, hidden) = 64;           // MLP width (2 hidden layers)
};

class FilmImpl : public torch::nn::Module {
 public:
  explicit FilmImpl(const FilmOptions& options = FilmOptions());

  // features [B, C, H, W], extrinsics [B, 12] (or [12], broadcast over B) -> [B, C, H, W].
  torch::Tensor forward(const torch::Tensor& features, const torch::Tensor& extrinsics);

  // (γ, β), each [B, C]: exposed for tests and diagnostics.
  std::pair<torch::Tensor, torch::Tensor> gamma_beta(const torch::Tensor& extrinsics);

  FilmOptions options;
  torch::nn::Sequential mlp{nullptr};  // 12 -> hidden -> hidden -> 2C; last layer zero-init
};
TORCH_MODULE(Film);

}  // namespace whvs::model
