#include "whvs/model/film.h"

#include "whvs/core/error.h"
#include "whvs/model/check.h"

namespace whvs::model {

namespace nn = torch::nn;

FilmImpl::FilmImpl(const FilmOptions& o) : options(o) {
  WHVS_CHECK(o.channels() > 0, "FilmOptions.channels: expected > 0, got ", o.channels());
  nn::Linear last(o.hidden(), 2 * o.channels());
  mlp = register_module("mlp", nn::Sequential(nn::Linear(o.extrinsics_dim(), o.hidden()), nn::ReLU(),
                                              nn::Linear(o.hidden(), o.hidden()), nn::ReLU(), last));
  torch::NoGradGuard no_grad;
  last->weight.zero_();
  last->bias.zero_();
}

std::pair<torch::Tensor, torch::Tensor> FilmImpl::gamma_beta(const torch::Tensor& extrinsics) {
  auto e = extrinsics.dim() == 1 ? extrinsics.unsqueeze(0) : extrinsics;
  CheckDim(e, 2, "Film extrinsics", "[B, 12] = [vec(R) row-major, T]");
  CheckSize(e, 1, options.extrinsics_dim(), "Film extrinsics", "[B, 12] = [vec(R) row-major, T]");
  auto gb = mlp->forward(e);
  auto parts = gb.chunk(2, 1);
  return {parts[0], parts[1]};
}

torch::Tensor FilmImpl::forward(const torch::Tensor& features, const torch::Tensor& extrinsics) {
  CheckDim(features, 4, "Film features", "[B, C, H, W]");
  CheckSize(features, 1, options.channels(), "Film features", "[B, C, H, W]");
  auto [gamma, beta] = gamma_beta(extrinsics.to(features.dtype()));
  WHVS_CHECK(gamma.size(0) == features.size(0) || gamma.size(0) == 1,
             "Film extrinsics: batch ", gamma.size(0), " does not match the features' batch ",
             features.size(0));
  gamma = gamma.unsqueeze(-1).unsqueeze(-1);
  beta = beta.unsqueeze(-1).unsqueeze(-1);
  return features * (1 + gamma) + beta;
}

}  // namespace whvs::model
