#include "whvs/model/encoders.h"

#include <string>

#include "whvs/core/error.h"
#include "whvs/model/check.h"

namespace whvs::model {
namespace {

namespace nn = torch::nn;

nn::Conv2d Conv(int64_t in, int64_t out, int64_t k, int64_t stride) {
  return nn::Conv2d(nn::Conv2dOptions(in, out, k).stride(stride).padding(k / 2).bias(false));
}

FloatGroupNorm Norm(int64_t channels) {
  int64_t groups = 8;
  while (channels % groups != 0) groups /= 2;
  return FloatGroupNorm(nn::GroupNormOptions(groups, channels));
}

void AddStage(nn::Sequential& seq, int64_t in, int64_t out, int64_t blocks) {
  seq->push_back(ResidualBlock(ResidualBlockOptions(in, out, 2)));
  for (int64_t b = 1; b < blocks; ++b) seq->push_back(ResidualBlock(ResidualBlockOptions(out, out, 1)));
}

// 7x7 stride-2 stem (1/2), `half` blocks at 1/2, a stage of `quarter` blocks to 1/4 and one
// of `eighth` blocks to 1/8 (each stage's first block strides; a stage has at least one).
nn::Sequential Stem(int64_t in_channels, int64_t stem, int64_t half, int64_t mid, int64_t quarter, int64_t out,
                    int64_t eighth) {
  nn::Sequential seq;
  seq->push_back(nn::Conv2d(nn::Conv2dOptions(in_channels, stem, 7).stride(2).padding(3).bias(false)));
  seq->push_back(Norm(stem));
  seq->push_back(nn::ReLU(nn::ReLUOptions(true)));
  for (int64_t b = 0; b < half; ++b) seq->push_back(ResidualBlock(ResidualBlockOptions(stem, stem, 1)));
  AddStage(seq, stem, mid, quarter);  // 1/4
  AddStage(seq, mid, out, eighth);    // 1/8
  return seq;
}

void CheckImage(const torch::Tensor& image, int64_t channels, int64_t multiple, const char* name) {
  CheckDim(image, 4, name, "[B, C, H, W]");
  CheckSize(image, 1, channels, name, "[B, C, H, W]");
  WHVS_CHECK(image.size(2) % multiple == 0 && image.size(3) % multiple == 0, name,
             ": height and width must be multiples of ", multiple, ", got ", image.sizes());
}

}  // namespace

torch::Tensor ForwardWeighted(nn::Sequential& seq, torch::Tensor x, const torch::Tensor& position_weight) {
  for (auto& m : *seq) {
    if (auto* norm = m.ptr()->as<FloatGroupNormImpl>())
      x = norm->forward(x, position_weight);
    else if (auto* block = m.ptr()->as<ResidualBlockImpl>())
      x = block->forward(x, position_weight);
    else
      x = m.forward(x);
  }
  return x;
}

torch::Tensor ChannelsLast(const torch::Tensor& x) {
  if (x.dim() != 4 || x.suggest_memory_format() == torch::MemoryFormat::ChannelsLast) return x;
  return torch::empty(x.sizes(), x.options().memory_format(torch::MemoryFormat::ChannelsLast)).copy_(x);
}

ResidualBlockImpl::ResidualBlockImpl(const ResidualBlockOptions& o) : options(o) {
  WHVS_CHECK(o.stride() == 1 || o.stride() == 2, "ResidualBlockOptions.stride: expected 1 or 2, got ",
             o.stride());
  conv1_ = register_module("conv1", Conv(o.in_channels(), o.out_channels(), 3, o.stride()));
  norm1_ = register_module("norm1", Norm(o.out_channels()));
  conv2_ = register_module("conv2", Conv(o.out_channels(), o.out_channels(), 3, 1));
  norm2_ = register_module("norm2", Norm(o.out_channels()));
  if (o.stride() != 1 || o.in_channels() != o.out_channels()) {
    shortcut_ = register_module("shortcut", Conv(o.in_channels(), o.out_channels(), 1, o.stride()));
    norm_shortcut_ = register_module("norm_shortcut", Norm(o.out_channels()));
  }
}

torch::Tensor ResidualBlockImpl::forward(const torch::Tensor& x, const torch::Tensor& position_weight) {
  auto y = torch::relu(norm1_(conv1_(x), position_weight));
  y = norm2_(conv2_(y), position_weight);
  auto s = shortcut_ ? norm_shortcut_(shortcut_(x), position_weight) : x;
  return torch::relu(y + s);
}

SharedEncoderImpl::SharedEncoderImpl(const SharedEncoderOptions& o) : options(o) {
  WHVS_CHECK(o.in_channels() == 1 || o.in_channels() == 3,
             "SharedEncoderOptions.in_channels: expected 1 or 3, got ", o.in_channels());
  WHVS_CHECK(o.half_blocks() >= 0 && o.quarter_blocks() >= 1 && o.eighth_blocks() >= 1,
             "SharedEncoderOptions: expected half_blocks >= 0, quarter_blocks >= 1, eighth_blocks >= 1");
  auto seq = Stem(o.in_channels(), o.stem_channels(), o.half_blocks(), o.mid_channels(), o.quarter_blocks(),
                  o.eighth_channels(), o.eighth_blocks());
  seq->push_back(nn::Conv2d(nn::Conv2dOptions(o.eighth_channels(), o.out_channels(), 1)));
  net_ = register_module("net", seq);
}

torch::Tensor SharedEncoderImpl::forward(const torch::Tensor& image, const torch::Tensor& position_weight) {
  CheckImage(image, options.in_channels(), 8, "SharedEncoder image");
  CheckMap(position_weight, image.size(0), image.size(2), image.size(3), "SharedEncoder position_weight");
  return ForwardWeighted(net_, image, position_weight);
}

ReferenceEncoderImpl::ReferenceEncoderImpl(const ReferenceEncoderOptions& o) : options(o) {
  WHVS_CHECK(o.num_scales() >= 1 && o.num_scales() <= 3,
             "ReferenceEncoderOptions.num_scales: expected 1..3, got ", o.num_scales());
  WHVS_CHECK(static_cast<int64_t>(o.scale_channels().size()) >= o.num_scales(),
             "ReferenceEncoderOptions.scale_channels: expected at least num_scales = ",
             o.num_scales(), " entries, got ", o.scale_channels().size());
  const auto& c = o.scale_channels();
  WHVS_CHECK(o.blocks_per_stage() >= 1, "ReferenceEncoderOptions.blocks_per_stage: expected >= 1, got ",
             o.blocks_per_stage());
  stem_ = register_module("stem", Stem(o.in_channels(), o.stem_channels(), 0, o.mid_channels(), 1, c[0],
                                       o.blocks_per_stage()));
  for (int64_t s = 1; s < o.num_scales(); ++s) {
    nn::Sequential seq;
    AddStage(seq, c[s - 1], c[s], o.blocks_per_stage());
    down_.push_back(register_module("down" + std::to_string(s), seq));
  }
}

std::vector<torch::Tensor> ReferenceEncoderImpl::forward(const torch::Tensor& left,
                                                         const torch::Tensor& position_weight) {
  CheckImage(left, options.in_channels(), 8 << (options.num_scales() - 1), "ReferenceEncoder left");
  CheckMap(position_weight, left.size(0), left.size(2), left.size(3), "ReferenceEncoder position_weight");
  std::vector<torch::Tensor> out;
  out.push_back(ForwardWeighted(stem_, left, position_weight));
  for (auto& d : down_) out.push_back(ForwardWeighted(d, out.back(), position_weight));
  return out;
}

}  // namespace whvs::model
