// Shape checks for the WHVS-Net modules: every public forward() validates its inputs with
// these, so that a wrong tensor is a whvs::Error naming the tensor and the expected shape
// instead of a libtorch stack trace from deep inside a matmul.
#pragma once

#include <string>

#include <torch/torch.h>

#include "whvs/core/error.h"

namespace whvs::model {

// Throws whvs::Error unless `t` is defined and has `dim` dimensions; `name` and `expected`
// (e.g. "[B, C, H, W]") go into the message.
inline void CheckDim(const torch::Tensor& t, int64_t dim, const std::string& name,
                     const std::string& expected) {
  WHVS_CHECK(t.defined(), name, ": tensor is undefined, expected ", expected);
  WHVS_CHECK(t.dim() == dim, name, ": expected shape ", expected, ", got ", t.sizes());
}

// Throws unless dimension `d` of `t` equals `size`.
inline void CheckSize(const torch::Tensor& t, int64_t d, int64_t size, const std::string& name,
                      const std::string& expected) {
  WHVS_CHECK(t.size(d) == size, name, ": expected shape ", expected, " with size ", size,
             " in dimension ", d, ", got ", t.sizes());
}

// Throws unless the optional map `t` (undefined passes) is [n, 1, h, w]: the per-pixel weights
// (attention keys, correlation candidates, GroupNorm positions) that go with an image.
inline void CheckMap(const torch::Tensor& t, int64_t n, int64_t h, int64_t w, const std::string& name) {
  if (!t.defined()) return;
  WHVS_CHECK(t.dim() == 4 && t.size(0) == n && t.size(1) == 1 && t.size(2) == h && t.size(3) == w, name,
             ": expected [", n, ", 1, ", h, ", ", w, "], got ", t.sizes());
}

}  // namespace whvs::model
