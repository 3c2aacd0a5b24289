#include "whvs/model/whvs_net.h"

#include <algorithm>
#include <cstdio>
#include <string>

#include "whvs/core/error.h"
#include "whvs/model/check.h"
#include "whvs/model/weights_file.h"

namespace whvs::model {

namespace F = torch::nn::functional;

void WhvsNetOptions::Check() const {
  WHVS_CHECK(in_channels() == 1 || in_channels() == 3, "WhvsNetOptions.in_channels: expected 1 or 3, got ",
             in_channels());
  WHVS_CHECK(num_scales() >= 1 && num_scales() <= 3, "WhvsNetOptions.num_scales: expected 1..3, got ",
             num_scales());
  WHVS_CHECK(static_cast<int64_t>(reference_channels().size()) >= num_scales(),
             "WhvsNetOptions.reference_channels: expected >= num_scales = ", num_scales(), " entries, got ",
             reference_channels().size());
  WHVS_CHECK(feature_dim() > 0 && attention_key_dim() > 0 && attention_block_size() > 0 && decoder_hidden() > 0,
             "WhvsNetOptions: feature_dim, attention_key_dim, attention_block_size and decoder_hidden must be > 0");
  WHVS_CHECK(refine_iterations() >= 0 && refine_iterations() <= 8,
             "WhvsNetOptions.refine_iterations: expected 0..8, got ", refine_iterations());
  WHVS_CHECK(max_disparity() >= 0, "WhvsNetOptions.max_disparity: expected >= 0, got ", max_disparity());
  WHVS_CHECK(residual_margin() >= 1 && residual_margin() <= 256, "WhvsNetOptions.residual_margin: expected 1-256 px, got ",
             residual_margin());
}

namespace {
// max_disparity in pixels of scale s (1/8 * 2^-s), rounded up; 0 = no limit.
int64_t ScaleMaxDisparity(int64_t px, int64_t s) { return px > 0 ? std::max<int64_t>(1, (px >> (3 + s)) + 1) : 0; }
}  // namespace

void WhvsNetImpl::set_candidate_window(double px) {
  WHVS_CHECK(px >= 0, "WhvsNet candidate window: expected >= 0 px, got ", px);
  candidate_window_ = px;
}

void WhvsNetImpl::set_max_disparity(int64_t px) {
  WHVS_CHECK(px >= 0, "WhvsNet max_disparity: expected >= 0, got ", px);
  options.max_disparity(px);
  for (size_t s = 0; s < correlation.size(); ++s) correlation[s]->options.max_disparity(ScaleMaxDisparity(px, int64_t(s)));
}

WhvsNetImpl::WhvsNetImpl(const WhvsNetOptions& o) : options(o) {
  o.Check();
  encoder = register_module("encoder", SharedEncoder(SharedEncoderOptions()
                                                         .in_channels(o.in_channels())
                                                         .out_channels(o.feature_dim())));
  film = register_module("film", Film(FilmOptions(o.feature_dim())));
  std::vector<int64_t> context;
  if (o.use_attention()) {
    reference = register_module("reference", ReferenceEncoder(ReferenceEncoderOptions()
                                                                  .in_channels(o.in_channels())
                                                                  .scale_channels(o.reference_channels())
                                                                  .num_scales(o.num_scales())));
    for (int64_t s = 0; s < o.num_scales(); ++s) {
      auto a = Attention(AttentionOptions(o.reference_channels()[s])
                             .key_dim(o.attention_key_dim())
                             .block_size(o.attention_block_size())
                             .kind(s == 0 ? o.attention_kind_eighth() : o.attention_kind_coarse()));
      attention.push_back(register_module("attention" + std::to_string(s), a));
      context.push_back(o.reference_channels()[s]);
    }
  } else {
    context.assign(o.num_scales(), o.feature_dim());
  }
  for (int64_t s = 0; s < o.num_scales(); ++s) {
    const int64_t maxd = ScaleMaxDisparity(o.max_disparity(), s);
    correlation.push_back(register_module("correlation" + std::to_string(s),
                                          Correlation(CorrelationOptions().max_disparity(maxd))));
  }
  decoder = register_module("decoder", Decoder(DecoderOptions()
                                                   .context_channels(context)
                                                   .num_scales(o.num_scales())
                                                   .hidden(o.decoder_hidden())
                                                   .upsample_factor(o.refine_iterations() > 0 ? 0 : 8)));
  if (o.refine_iterations() > 0)
    refine = register_module("refine", Refine(RefineOptions()
                                                  .in_channels(o.in_channels())
                                                  .feature_channels(o.refine_channels())
                                                  .radius(o.refine_radius())
                                                  .iterations(o.refine_iterations())));
  temporal = register_module("temporal", TemporalFusion(o.temporal()));
}

WhvsNetOutput WhvsNetImpl::forward(const torch::Tensor& left_in, const torch::Tensor& right_in,
                                   const torch::Tensor& extrinsics, const torch::Tensor& key_weight,
                                   const torch::Tensor& right_weight, const torch::Tensor& norm_weight,
                                   const torch::Tensor& cue_prior, const torch::Tensor& cue_weight,
                                   const torch::Tensor& candidate_centre) {
  CheckDim(left_in, 4, "WhvsNet left", "[B, C, H, W]");
  CheckDim(right_in, 4, "WhvsNet right", "[B, C, H, W]");
  WHVS_CHECK(left_in.sizes() == right_in.sizes(), "WhvsNet right: expected the shape of left ", left_in.sizes(),
             ", got ", right_in.sizes());
  auto left = left_in, right = right_in;
  if (options.in_channels() == 1 && left.size(1) == 3) {
    left = left.mean(1, true);
    right = right.mean(1, true);
  }
  WHVS_CHECK(left.size(1) == options.in_channels(), "WhvsNet left: expected ", options.in_channels(),
             " channels (or 3, averaged to gray), got ", left_in.sizes());
  const int64_t m = size_multiple();
  WHVS_CHECK(left.size(2) % m == 0 && left.size(3) % m == 0, "WhvsNet left: height and width must be multiples of ",
             m, " (num_scales = ", options.num_scales(), "), got ", left_in.sizes(), "; pad or crop the pair");
  const int64_t b = left.size(0);
  auto ext = extrinsics.dim() == 1 ? extrinsics.unsqueeze(0).expand({b, extrinsics.size(0)}) : extrinsics;
  CheckDim(ext, 2, "WhvsNet extrinsics", "[B, 12] = [vec(R) row-major, T]");
  WHVS_CHECK(ext.size(0) == b && ext.size(1) == 12, "WhvsNet extrinsics: expected [", b, ", 12], got ",
             extrinsics.sizes());
  ext = ext.to(left.dtype());
  {  // T / |T| (header)
    auto t = ext.narrow(1, 9, 3);
    ext = torch::cat({ext.narrow(1, 0, 9), t / t.norm(2, 1, true).clamp_min(1e-6)}, 1);
  }
  CheckMap(key_weight, b, left.size(2), left.size(3), "WhvsNet key_weight");
  CheckMap(right_weight, b, left.size(2), left.size(3), "WhvsNet right_weight");
  CheckMap(norm_weight, 2 * b, left.size(2), left.size(3), "WhvsNet norm_weight");
  CheckMap(cue_prior, b, left.size(2), left.size(3), "WhvsNet cue_prior");
  CheckMap(cue_weight, b, left.size(2), left.size(3), "WhvsNet cue_weight");
  CheckMap(candidate_centre, b, left.size(2), left.size(3), "WhvsNet candidate_centre");
  WHVS_CHECK(cue_prior.defined() == cue_weight.defined(), "WhvsNet cue_prior and cue_weight: give both or neither");

  // The GroupNorms' position weights: [left; right] for the shared encoder and the refinement,
  // the left half for the reference encoder.
  torch::Tensor norm_pair, norm_left;
  if (norm_weight.defined()) {
    norm_pair = norm_weight.to(torch::kFloat32);
    norm_left = norm_pair.narrow(0, 0, b);
  }

  // The convolutions' input layout (ChannelsLast also for one channel, encoders.h).
  const auto layout = [&](const torch::Tensor& t) { return options.channels_last() ? ChannelsLast(t) : t.contiguous(); };
  auto pair = layout(torch::cat({left, right}, 0));
  auto feats = encoder(pair, norm_pair);
  feats = film(feats, torch::cat({ext, ext}, 0));
  auto fl = feats.narrow(0, 0, b), fr = feats.narrow(0, b, b);

  std::vector<torch::Tensor> ref;
  if (options.use_attention()) ref = reference(layout(left), norm_left);

  WhvsNetOutput out;
  std::vector<torch::Tensor> context;
  for (int64_t s = 0; s < options.num_scales(); ++s) {
    auto fls = s == 0 ? fl : F::avg_pool2d(fl, F::AvgPool2dFuncOptions(1 << s));
    auto frs = s == 0 ? fr : F::avg_pool2d(fr, F::AvgPool2dFuncOptions(1 << s));
    // A full-resolution map at this scale: its cell means (weights), or also in px of the scale
    // (disparities).
    const int64_t cell = 8 << s;
    auto at_scale = [&](const torch::Tensor& m) { return F::avg_pool2d(m.to(torch::kFloat32), F::AvgPool2dFuncOptions(cell)); };
    torch::Tensor rw, centre;
    if (right_weight.defined()) rw = at_scale(right_weight);
    if (candidate_centre.defined() && candidate_window_ > 0) centre = at_scale(candidate_centre) / double(cell);
    auto dm = correlation[s](fls, frs, rw, centre, candidate_window_ / double(cell)).disparity;
    out.d_match.push_back(dm);
    if (options.use_attention()) {
      torch::Tensor kw, values = dm;
      if (key_weight.defined()) kw = at_scale(key_weight);
      if (cue_prior.defined()) {  // occluded keys with the prior's cue (whvs_net.h)
        const auto p = at_scale(cue_weight);
        values = ((1 - p) * dm.to(torch::kFloat32) + p * at_scale(cue_prior) / double(cell)).to(dm.dtype());
      }
      out.d_scale.push_back(attention[s](ref[s], values, kw));
      context.push_back(ref[s]);
    } else {
      out.d_scale.push_back(dm);
      context.push_back(fls);
    }
  }
  auto dec = decoder(context, out.d_scale, out.d_match);
  out.d_decoded = dec.per_scale;
  if (refine) {
    auto r = refine(left.contiguous(), right.contiguous(), out.d_decoded[0], norm_pair);
    out.d_refined = r.quarter;
    out.disparity = r.full.contiguous();
  } else {
    out.disparity = dec.full.contiguous();
  }
  return out;
}

torch::Tensor WhvsNetImpl::fuse(const torch::Tensor& d_prev, const torch::Tensor& d_t, const torch::Tensor& d_next) {
  if (!options.use_temporal()) return d_t;
  return temporal(d_prev, d_t, d_next);
}

void UseChannelsLast(torch::nn::Module& module) {
  torch::NoGradGuard ng;
  for (auto& p : module.parameters())
    if (p.dim() == 4) p.set_data(ChannelsLast(p));
}

int64_t CountParameters(const torch::nn::Module& module) {
  int64_t n = 0;
  for (const auto& p : module.parameters()) n += p.numel();
  return n;
}

namespace {
void Put(torch::serialize::OutputArchive& a, const std::string& k, c10::IValue v) { a.write("options." + k, v); }
// A field that files written before it existed lack: `fallback` (the behaviour they had).
int64_t GetInt(torch::serialize::InputArchive& a, const std::string& k, int64_t fallback) {
  c10::IValue v;
  return a.try_read("options." + k, v) ? v.toInt() : fallback;
}
c10::IValue Get(torch::serialize::InputArchive& a, const std::string& k) {
  c10::IValue v;
  WHVS_CHECK(a.try_read("options." + k, v), "missing field options.", k, " (not a WhvsNet checkpoint)");
  return v;
}
}  // namespace

void SaveWhvsNet(const WhvsNet& net, const std::string& path) {
  const auto& o = net->options;
  torch::serialize::OutputArchive a;
  Put(a, "format", std::string("whvs_net/1"));
  Put(a, "in_channels", o.in_channels());
  Put(a, "feature_dim", o.feature_dim());
  Put(a, "reference_channels", c10::IValue(o.reference_channels()));
  Put(a, "num_scales", o.num_scales());
  Put(a, "use_attention", o.use_attention());
  Put(a, "use_temporal", o.use_temporal());
  Put(a, "attention_key_dim", o.attention_key_dim());
  Put(a, "attention_block_size", o.attention_block_size());
  Put(a, "attention_kind_eighth", static_cast<int64_t>(o.attention_kind_eighth()));
  Put(a, "attention_kind_coarse", static_cast<int64_t>(o.attention_kind_coarse()));
  Put(a, "decoder_hidden", o.decoder_hidden());
  Put(a, "refine_iterations", o.refine_iterations());
  Put(a, "refine_radius", o.refine_radius());
  Put(a, "refine_channels", o.refine_channels());
  Put(a, "max_disparity", o.max_disparity());
  Put(a, "residual_margin", o.residual_margin());
  Put(a, "channels_last", o.channels_last());
  Put(a, "temporal.sigma_d", o.temporal().sigma_d());
  Put(a, "temporal.tau_prev", o.temporal().tau_prev());
  Put(a, "temporal.tau_next", o.temporal().tau_next());
  Put(a, "temporal.learnable", o.temporal().learnable());
  torch::serialize::OutputArchive weights;
  net->save(weights);
  a.write("weights", weights);
  // Write to a temporary file and rename, so that a crash never leaves half a checkpoint.
  const std::string tmp = path + ".partial";
  a.save_to(tmp);
  WHVS_CHECK(std::rename(tmp.c_str(), path.c_str()) == 0, "SaveWhvsNet: cannot rename ", tmp, " to ", path);
}

WhvsNet LoadWhvsNet(const std::string& path, const torch::Device& device) {
  // The zip's CRC-32s (and the record beside it, when there is one) are checked first:
  // libtorch does not, and a damaged tensor would load as wrong weights (weights_file.h).
  const MappedFile file = OpenVerifiedTorchFile(path);
  torch::serialize::InputArchive a;
  try {
    a.load_from(file.data(), file.size());
  } catch (const c10::Error& e) {
    WHVS_THROW(path, ": cannot read the WhvsNet checkpoint: ", e.what_without_backtrace());
  }
  WhvsNetOptions o;
  try {
    c10::IValue format = Get(a, "format");
    WHVS_CHECK(format.isString() && format.toStringRef() == "whvs_net/1", "options.format is not whvs_net/1");
    o.in_channels(Get(a, "in_channels").toInt())
        .feature_dim(Get(a, "feature_dim").toInt())
        .reference_channels(Get(a, "reference_channels").toIntVector())
        .num_scales(Get(a, "num_scales").toInt())
        .use_attention(Get(a, "use_attention").toBool())
        .use_temporal(Get(a, "use_temporal").toBool())
        .attention_key_dim(Get(a, "attention_key_dim").toInt())
        .attention_block_size(Get(a, "attention_block_size").toInt())
        .attention_kind_eighth(static_cast<AttentionKind>(Get(a, "attention_kind_eighth").toInt()))
        .attention_kind_coarse(static_cast<AttentionKind>(Get(a, "attention_kind_coarse").toInt()))
        .decoder_hidden(Get(a, "decoder_hidden").toInt())
        .refine_iterations(GetInt(a, "refine_iterations", 0))  // files without the field: no refinement
        .refine_radius(GetInt(a, "refine_radius", 4))
        .refine_channels(GetInt(a, "refine_channels", 32))
        .max_disparity(Get(a, "max_disparity").toInt())
        .residual_margin(GetInt(a, "residual_margin", 32))
        .channels_last(Get(a, "channels_last").toBool())
        .temporal(TemporalFusionOptions()
                      .sigma_d(Get(a, "temporal.sigma_d").toDouble())
                      .tau_prev(Get(a, "temporal.tau_prev").toDouble())
                      .tau_next(Get(a, "temporal.tau_next").toDouble())
                      .learnable(Get(a, "temporal.learnable").toBool()));
  } catch (const Error& e) {
    WHVS_THROW(path, ": ", e.what());
  } catch (const c10::Error& e) {
    WHVS_THROW(path, ": an option of the WhvsNet checkpoint has the wrong type: ", e.what_without_backtrace());
  }
  WhvsNet net{nullptr};
  try {
    net = WhvsNet(o);
  } catch (const Error& e) {
    WHVS_THROW(path, ": ", e.what());
  }
  torch::serialize::InputArchive weights;
  WHVS_CHECK(a.try_read("weights", weights), path, ": missing weights (not a WhvsNet checkpoint)");
  try {
    net->load(weights);
  } catch (const c10::Error& e) {
    WHVS_THROW(path, ": weights do not match the stored options: ", e.what_without_backtrace());
  }
  net->to(device);
  return net;
}

}  // namespace whvs::model
