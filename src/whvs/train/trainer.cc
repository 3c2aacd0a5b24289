#include "whvs/train/trainer.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/core/logging.h"
#include "whvs/model/loss.h"
#include "whvs/model/self_supervised_loss.h"
#include "whvs/model/threads.h"
#include "whvs/model/weights_file.h"
#include "whvs/train/train_options.h"

namespace whvs::train {
namespace fs = std::filesystem;
using nlohmann::json;
namespace F = torch::nn::functional;

namespace {

// The signal (SIGINT, SIGTERM) that asked the loop to stop, 0 while none has.
std::atomic<int> g_signal{0};
void OnSignal(int signal) { g_signal = signal; }

// Installs OnSignal for SIGINT and SIGTERM while it lives (also when training throws), then
// puts back the handlers that were there.
class StopOnSignal {
 public:
  StopOnSignal() {
    g_signal = 0;
    old_int_ = std::signal(SIGINT, OnSignal);
    old_term_ = std::signal(SIGTERM, OnSignal);
  }
  ~StopOnSignal() {
    std::signal(SIGINT, old_int_);
    std::signal(SIGTERM, old_term_);
    g_signal = 0;
  }
  StopOnSignal(const StopOnSignal&) = delete;
  StopOnSignal& operator=(const StopOnSignal&) = delete;

 private:
  void (*old_int_)(int) = SIG_DFL;
  void (*old_term_)(int) = SIG_DFL;
};

// One line: a libtorch message (what_without_backtrace) may hold newlines.
std::string OneLine(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

// The command-line flag of an option of ResumeKey (dotted JSON path), "" when it has none: the
// flag TrainOptionTable declares for it (found by the path's last name, or by `table_key` where
// train.json names it otherwise), or one of the flags the command declares itself.
std::string FlagOf(const std::string& key) {
  static const std::map<std::string, std::string> table_key = {
      {"crop.occlusion", "occlusion"},          {"crop.occlusion.probability", "occlusion"},
      {"crop.occlusion.max_ratio", "occlusion_max_ratio"}, {"crop.occlusion.fill_probability", "occlusion_fill"},
      {"val_crops_per_frame", "val_crops"},     {"net.num_scales", "scales"},
      {"net.reference_channels", "scales"},     {"net.attention_key_dim", "key_dim"}};
  static const std::map<std::string, std::string> command_flag = {
      {"crop.height", "--crop"}, {"crop.width", "--crop"}, {"net.attention_kind_eighth", "--attention-eighth"}};
  if (const auto it = command_flag.find(key); it != command_flag.end()) return it->second;
  const auto alias = table_key.find(key);
  const std::string name = alias != table_key.end() ? alias->second : key.substr(key.rfind('.') + 1);
  const Option<TrainOptions>* o = TrainOptionTable().Find(name);
  return o && !o->info.flag.empty() ? OptionFlagName(o->info) : "";
}

// "option train.KEY differs (checkpoint WAS, now NOW), set by --FLAG".
std::string Difference(const std::string& key, const std::string& was, const std::string& now) {
  const std::string flag = FlagOf(key);
  return "option train." + key + " differs (checkpoint " + was + ", now " + now + ")" +
         (flag.empty() ? "" : ", set by " + flag);
}

// The options (dotted paths) whose values differ between `was` and `now`, depth first in key
// order, as Difference() lines. Objects are compared key by key, other values whole.
void Differences(const json& was, const json& now, const std::string& prefix, std::vector<std::string>* out) {
  if (was.is_object() && now.is_object()) {
    std::set<std::string> keys;
    for (auto it = was.begin(); it != was.end(); ++it) keys.insert(it.key());
    for (auto it = now.begin(); it != now.end(); ++it) keys.insert(it.key());
    for (const auto& k : keys) {
      const std::string path = prefix.empty() ? k : prefix + "." + k;
      const bool in_was = was.contains(k), in_now = now.contains(k);
      if (in_was && in_now) {
        Differences(was[k], now[k], path, out);
      } else if (in_was != in_now) {
        out->push_back(Difference(path, in_was ? was[k].dump() : "not set", in_now ? now[k].dump() : "not set"));
      }
    }
    return;
  }
  if (was == now) return;
  out->push_back(Difference(prefix, was.dump(), now.dump()));
}

// A field of a checkpoint's state.json, as T; a missing or mistyped one is an error naming the file.
template <typename T>
T StateField(const json& j, const char* key, const fs::path& file) {
  try {
    return j.at(key).get<T>();
  } catch (const json::exception& e) {
    WHVS_THROW(file.string(), ": field ", key, ": ", e.what(), " (the checkpoint is damaged)");
  }
}

// Ground truth of scale s: valid-masked average over factor x factor windows, in pixels of that scale.
void PoolTruth(const torch::Tensor& gt, const torch::Tensor& valid, int64_t factor, torch::Tensor* gt_s,
               torch::Tensor* valid_s) {
  auto opt = F::AvgPool2dFuncOptions(factor).stride(factor);
  auto wsum = F::avg_pool2d(valid, opt);
  auto dsum = F::avg_pool2d(gt * valid, opt);
  *valid_s = (wsum > 0.999).to(torch::kFloat32);
  *gt_s = dsum / wsum.clamp_min(1e-6) / static_cast<double>(factor);
}

json ToJson(const TrainOptions& o) {
  auto paths = [](const std::vector<fs::path>& v) {
    json a = json::array();
    for (const auto& p : v) a.push_back(p.string());
    return a;
  };
  const auto& n = o.net;
  json j = {{"data", paths(o.data)}, {"val", paths(o.val)}, {"steps", o.steps}, {"batch", o.batch},
          {"crop", {{"height", o.crop.height}, {"width", o.crop.width}, {"residual_margin", o.crop.residual_margin},
                    {"plane_jitter", o.crop.plane_jitter},
                    {"min_valid", o.crop.min_valid}, {"gain_jitter", o.crop.gain_jitter},
                    {"gamma_jitter", o.crop.gamma_jitter}, {"noise_dn", o.crop.noise_dn}}},
          {"lr", o.lr}, {"lr_final_fraction", o.lr_final_fraction}, {"weight_decay", o.weight_decay},
          {"grad_clip", o.grad_clip}, {"warmup", o.warmup}, {"w_decoded", o.w_decoded}, {"w_match", o.w_match},
          {"loss_alpha", o.loss_alpha}, {"loss_beta", o.loss_beta}, {"seed", o.seed},
          {"val_every", o.val_every}, {"val_crops_per_frame", o.val_crops_per_frame},
          {"net", {{"num_scales", n.num_scales()}, {"use_attention", n.use_attention()},
                   {"use_temporal", n.use_temporal()}, {"feature_dim", n.feature_dim()},
                   {"reference_channels", n.reference_channels()}, {"attention_key_dim", n.attention_key_dim()},
                   {"attention_kind_eighth", static_cast<int>(n.attention_kind_eighth())},
                   {"attention_kind_coarse", static_cast<int>(n.attention_kind_coarse())},
                   {"decoder_hidden", n.decoder_hidden()}}}};
  // Written only when used, so that runs started before these options existed still resume.
  if (n.refine_iterations() > 0) {
    j["net"]["refine_iterations"] = n.refine_iterations();
    j["net"]["refine_radius"] = n.refine_radius();
    j["net"]["refine_channels"] = n.refine_channels();
    j["w_refined"] = o.w_refined;
  }
  if (!o.init.empty()) j["init"] = o.init.string();
  if (!o.unlabeled.empty()) {
    j["unlabeled"] = paths(o.unlabeled);
    j["w_unlabeled"] = o.w_unlabeled;
    j["w_smooth"] = o.w_smooth;
    j["w_left_right"] = o.w_left_right;
    j["w_temporal"] = o.w_temporal;
  }
  if (o.crop.occlusion_probability > 0)
    j["crop"]["occlusion"] = {{"probability", o.crop.occlusion_probability}, {"max_ratio", o.crop.occlusion_max_ratio},
                              {"dn", {o.crop.occlusion_dn_low, o.crop.occlusion_dn_high}},
                              {"frame", {o.crop.occlusion_frame_width, o.crop.occlusion_frame_height}},
                              {"fill_probability", o.crop.occlusion_fill_probability}};
  return j;
}

// What must match between a checkpoint and a resumed run (steps and timing may change).
json ResumeKey(const TrainOptions& o) {
  json j = ToJson(o);
  for (const char* k : {"steps", "val_every", "val", "data", "unlabeled"}) j.erase(k);
  return j;
}

// Copies every parameter and buffer of `from` whose name and shape match one of `to`;
// returns the number of parameters copied.
int64_t CopyMatchingTensors(const torch::nn::Module& from, torch::nn::Module& to) {
  torch::NoGradGuard ng;
  int64_t copied = 0;
  auto params = to.named_parameters();
  for (const auto& p : from.named_parameters()) {
    auto* d = params.find(p.key());
    if (d && d->sizes() == p.value().sizes()) d->copy_(p.value()), ++copied;
  }
  auto buffers = to.named_buffers();
  for (const auto& b : from.named_buffers()) {
    auto* d = buffers.find(b.key());
    if (d && d->sizes() == b.value().sizes()) d->copy_(b.value());
  }
  return copied;
}

void SetLearningRate(torch::optim::AdamW& opt, double lr) {
  for (auto& g : opt.param_groups()) static_cast<torch::optim::AdamWOptions&>(g.options()).lr(lr);
}

struct State {
  int64_t step = 0;
  double best = 1e30, elapsed = 0;
  std::string rng;
};

void SaveCheckpoint(const fs::path& out, const model::WhvsNet& net, torch::optim::AdamW& opt, const State& s,
                    const json& key) {
  const fs::path dir = out / "checkpoint", partial = out / "checkpoint.partial", old = out / "checkpoint.old";
  fs::remove_all(partial);
  fs::create_directories(partial);
  model::SaveWhvsNet(net, (partial / "model.pt").string());
  torch::save(opt, (partial / "optimizer.pt").string());
  json j = {{"step", s.step}, {"best_val_epe", s.best}, {"elapsed_s", s.elapsed}, {"rng", s.rng}, {"options", key}};
  std::ofstream(partial / "state.json") << j.dump(1) << "\n";
  // Swap: checkpoint -> checkpoint.old, partial -> checkpoint, drop old. A crash at any point
  // leaves either checkpoint or checkpoint.old whole (LoadCheckpoint takes whichever exists).
  fs::remove_all(old);
  if (fs::exists(dir)) fs::rename(dir, old);
  fs::rename(partial, dir);
  fs::remove_all(old);
}

fs::path CheckpointDir(const fs::path& out) {
  if (fs::exists(out / "checkpoint" / "state.json")) return out / "checkpoint";
  if (fs::exists(out / "checkpoint.old" / "state.json")) return out / "checkpoint.old";
  return {};
}

}  // namespace

void TrainOptions::Check() const {
  WHVS_CHECK(!data.empty(), "train: --data: at least one training folder is required");
  WHVS_CHECK(!out.empty(), "train: --out is required");
  WHVS_CHECK(steps > 0, "train: --steps must be > 0, got ", steps);
  WHVS_CHECK(batch >= 1, "train: --batch must be >= 1, got ", batch);
  const int64_t m = 8 << (net.num_scales() - 1);
  WHVS_CHECK(crop.height % m == 0 && crop.width % m == 0 && crop.height >= m && crop.width >= m,
             "train: --crop ", crop.height, " ", crop.width, ": height and width must be positive multiples of ", m);
  WHVS_CHECK(lr > 0 && lr < 1, "train: --lr must be in (0, 1), got ", lr);
  WHVS_CHECK(warmup >= 0, "train: --warmup must be >= 0");
  WHVS_CHECK(checkpoint_minutes > 0, "train: --checkpoint-minutes must be > 0");
  WHVS_CHECK(crop.residual_margin >= 1 && crop.residual_margin <= 256, "train: --residual-margin: expected 1-256 px, got ",
             crop.residual_margin);
  WHVS_CHECK(crop.plane_jitter >= 0 && crop.plane_jitter <= crop.residual_margin,
             "train: --plane-jitter: expected 0 to --residual-margin px, got ", crop.plane_jitter);
  WHVS_CHECK(crop.occlusion_probability >= 0 && crop.occlusion_probability <= 1,
             "train: --occlusion: a probability in [0, 1], got ", crop.occlusion_probability);
  WHVS_CHECK(crop.occlusion_fill_probability >= 0 && crop.occlusion_fill_probability <= 1,
             "train: --occlusion-fill: a probability in [0, 1], got ", crop.occlusion_fill_probability);
  WHVS_CHECK(crop.occlusion_max_ratio > 0.02 && crop.occlusion_max_ratio <= 0.9,
             "train: --occlusion-max-ratio: must be in (0.02, 0.9], got ", crop.occlusion_max_ratio);
  WHVS_CHECK(crop.occlusion_dn_low >= 0 && crop.occlusion_dn_low <= crop.occlusion_dn_high &&
                 crop.occlusion_dn_high <= 255,
             "train: occlusion grey values: expected 0 <= low <= high <= 255");
  WHVS_CHECK(w_unlabeled > 0 && w_unlabeled <= 100, "train: --w-unlabeled: expected (0, 100], got ", w_unlabeled);
  WHVS_CHECK(w_smooth >= 0 && w_smooth <= 100, "train: --w-smooth: expected [0, 100], got ", w_smooth);
  WHVS_CHECK(w_left_right >= 0 && w_left_right <= 100, "train: --w-left-right: expected [0, 100], got ", w_left_right);
  WHVS_CHECK(w_temporal >= 0 && w_temporal <= 100, "train: --w-temporal: expected [0, 100], got ", w_temporal);
  net.Check();
}

double LearningRate(const TrainOptions& o, int64_t step) {
  if (step < o.warmup) return o.lr * (0.01 + 0.99 * static_cast<double>(step) / o.warmup);
  const double t = std::min(1.0, static_cast<double>(step - o.warmup) / std::max<int64_t>(1, o.steps - o.warmup));
  return o.lr * (o.lr_final_fraction + (1 - o.lr_final_fraction) * 0.5 * (1 + std::cos(M_PI * t)));
}

torch::Tensor TrainingLoss(const model::WhvsNetOutput& out, const Batch& b, const TrainOptions& o, double* epe) {
  const auto lo = model::DisparityLossOptions().alpha(o.loss_alpha).beta(o.loss_beta);
  torch::Tensor loss = model::DisparityLoss(out.disparity, b.disparity, b.valid, lo);
  for (size_t s = 0; s < out.d_decoded.size(); ++s) {
    torch::Tensor gt_s, valid_s;
    PoolTruth(b.disparity, b.valid, 8LL << s, &gt_s, &valid_s);
    if (o.w_decoded > 0) loss = loss + o.w_decoded * model::DisparityLoss(out.d_decoded[s], gt_s, valid_s, lo);
    if (o.w_match > 0) loss = loss + o.w_match * model::DisparityLoss(out.d_match[s], gt_s, valid_s, lo);
  }
  if (o.w_refined > 0 && !out.d_refined.empty()) {
    torch::Tensor gt_q, valid_q;
    PoolTruth(b.disparity, b.valid, 4, &gt_q, &valid_q);
    for (const auto& d : out.d_refined) loss = loss + o.w_refined * model::DisparityLoss(d, gt_q, valid_q, lo);
  }
  if (epe) {
    torch::NoGradGuard ng;
    const double n = b.valid.sum().item<double>();
    *epe = n > 0 ? ((out.disparity - b.disparity).abs() * b.valid).sum().item<double>() / n : 0;
  }
  return loss;
}

ValidationMetrics Validate(model::WhvsNet& net, const std::vector<Batch>& crops) {
  torch::NoGradGuard ng;
  net->eval();
  double sum = 0, bad = 0, far_sum = 0;
  long n = 0, far_n = 0;
  for (const auto& c : crops) {
    auto d = net->forward(c.left, c.right, c.extrinsics).disparity;
    auto err = (d - c.disparity).abs() * c.valid;
    sum += err.sum().item<double>();
    bad += ((err > 1.0).to(torch::kFloat32) * c.valid).sum().item<double>();
    n += static_cast<long>(c.valid.sum().item<double>());
    const int64_t h3 = c.valid.size(2) / 3;  // far field: the top third of the rows (small disparities)
    far_sum += err.narrow(2, 0, h3).sum().item<double>();
    far_n += static_cast<long>(c.valid.narrow(2, 0, h3).sum().item<double>());
  }
  net->train();
  ValidationMetrics m;
  m.pixels = n;
  m.epe = n ? sum / n : 0;
  m.bad1 = n ? bad / n : 0;
  m.far_epe = far_n ? far_sum / far_n : 0;
  return m;
}

namespace {

// Where a run starts: the checkpoint folder of --out ("" when there is none) and whether the
// run continues it.
struct RunStart {
  fs::path ckpt;
  bool resuming = false;
};

// Checks --out against --resume, --overwrite and the inputs (nothing is written yet).
RunStart CheckRunStart(const TrainOptions& o) {
  RunStart start;
  start.ckpt = CheckpointDir(o.out);
  start.resuming = o.resume && !start.ckpt.empty();
  if (!o.resume && fs::exists(o.out)) {
    WHVS_CHECK(o.overwrite, "train: ", o.out.string(),
               " exists (use --resume to continue its checkpoint, or --overwrite to start again)");
  }
  // --out never holds the data or the initial weights, and --overwrite removes only a folder
  // that `whvs train` wrote.
  std::vector<fs::path> inputs = o.data;
  inputs.insert(inputs.end(), o.val.begin(), o.val.end());
  inputs.push_back(o.init);
  if (o.resume)
    CheckOutputOutsideInputs(o.out, inputs);
  else
    CheckOutputFolder(o.out, inputs, o.overwrite);
  if (o.resume && start.ckpt.empty()) {
    WHVS_CHECK(fs::exists(o.out), "train: --resume: there is no checkpoint in ", o.out.string(),
               " (the folder does not exist); to start a new run, leave out --resume");
    WHVS_THROW("train: --resume: there is no checkpoint in ", o.out.string(),
               " (no checkpoint/state.json); to start a new run there, use --overwrite instead of --resume "
               "(it deletes the folder first)");
  }
  return start;
}

// fn(), an Error from it prefixed by the option the data came from.
template <typename Fn>
decltype(auto) WithOption(const char* option, const Fn& fn) {
  try {
    return fn();
  } catch (const Error& e) {
    WHVS_THROW("train: ", option, ": ", e.what());
  }
}

// The frames training crops are drawn from and the fixed validation crops.
struct TrainingData {
  std::vector<StereoFrame> frames;
  std::vector<StereoFrame> unlabeled;  // pairs without truth (--unlabeled)
  std::vector<int> temporal_centres;   // unlabeled frames with both neighbours (the temporal term)
  std::vector<Batch> val, val_occ;  // val_occ: the same crops with occluders (with occlusion augmentation)
  bool occlusion = false;           // occlusion augmentation (crop.occlusion_probability > 0)
};

TrainingData LoadTrainingData(const TrainOptions& o) {
  WHVS_LOG_INFO("train: loading frames");
  TrainingData d;
  d.frames = WithOption("--data", [&] {
    auto f = LoadStereoFrames(o.data);
    for (const auto& x : f) CheckCropFits(x, o.crop);
    return f;
  });
  d.occlusion = o.crop.occlusion_probability > 0;
  if (!o.unlabeled.empty()) {
    d.unlabeled = WithOption("--unlabeled", [&] {
      auto f = LoadUnlabeledFrames(o.unlabeled);
      for (const auto& x : f) CheckCropFits(x, o.crop);
      return f;
    });
    d.temporal_centres = TemporalCentres(d.unlabeled);
    WHVS_CHECK(o.w_temporal == 0 || !d.temporal_centres.empty(),
               "train: --w-temporal: the --unlabeled runs hold no three frames in a row (consecutive numbers "
               "NNNNNN in one run's rectified/left)");
  }
  if (!o.val.empty()) {
    WithOption("--val", [&] {
      const auto val_frames = LoadStereoFrames(o.val);
      d.val = ValidationCrops(val_frames, o.val_crops_per_frame, o.crop);
      if (d.occlusion) d.val_occ = ValidationCrops(val_frames, o.val_crops_per_frame, o.crop, true);
      return 0;
    });
  }
  WHVS_LOG_INFO("train: ", d.frames.size(), " training frames, ", d.val.size(), " validation crops",
                d.occlusion ? " (and the same with occluders)" : "",
                d.unlabeled.empty() ? "" : ", " + std::to_string(d.unlabeled.size()) + " unlabeled pairs");
  return d;
}

// --init: the parameters of the weights file `init` whose name and shape match are copied into net.
void InitFromWeights(const fs::path& init, model::WhvsNet& net) {
  WHVS_CHECK(fs::exists(init), "train: --init: ", init.string(), " does not exist");
  const int64_t copied = CopyMatchingTensors(*model::LoadWhvsNet(init.string()), *net);
  WHVS_CHECK(copied > 0, "train: --init: no parameter of ", init.string(), " matches the network");
  WHVS_LOG_INFO("train: --init ", init.string(), ": ", copied, " tensors copied, ",
                static_cast<int64_t>(net->named_parameters().size()) - copied, " newly initialised");
}

// Throws naming (up to three of) the options in which a checkpoint's (`was`) differ from this run's.
void CheckResumeOptions(const json& was, const json& key, const fs::path& state_file) {
  if (was == key) return;
  std::vector<std::string> diff;
  Differences(was, key, "", &diff);
  std::string what;
  for (size_t i = 0; i < diff.size() && i < 3; ++i) what += (i ? "; " : "") + diff[i];
  if (diff.size() > 3) what += "; and " + std::to_string(diff.size() - 3) + " more";
  WHVS_THROW("train: --resume: ", what,
             ". Resume with the options of ", state_file.string(),
             " (only --steps, --stop-after, --max-minutes, --val-every and the data folders may change), "
             "or start a new run in another --out");
}

// --resume: the state (step, best score, elapsed time, RNG), the weights and the optimizer
// state of the checkpoint folder ckpt, whose options must equal `key`.
void LoadCheckpoint(const fs::path& ckpt, const json& key, model::WhvsNet& net, torch::optim::AdamW& opt, State* st,
                    std::mt19937_64* rng) {
  // Every file of the checkpoint is read so that a damaged one is an error in one line
  // naming it (weights files: their zip CRC-32s are checked, model/weights_file.h).
  const fs::path state_file = ckpt / "state.json", model_file = ckpt / "model.pt",
                 optimizer_file = ckpt / "optimizer.pt";
  json j;
  try {
    j = json::parse(ReadTextFile(state_file));
  } catch (const json::exception& e) {
    WHVS_THROW(state_file.string(), ": not valid JSON (", e.what(), "): the checkpoint is damaged");
  }
  WHVS_CHECK(j.is_object() && j.contains("options"), state_file.string(),
             ": no field options: not a whvs train checkpoint, or a damaged one");
  CheckResumeOptions(j["options"], key, state_file);
  st->step = StateField<int64_t>(j, "step", state_file);
  st->best = StateField<double>(j, "best_val_epe", state_file);
  st->elapsed = StateField<double>(j, "elapsed_s", state_file);
  {
    std::istringstream in(StateField<std::string>(j, "rng", state_file));
    in >> *rng;
    WHVS_CHECK(!in.fail(), state_file.string(), ": field rng: not a random generator state (the checkpoint is damaged)");
  }
  WHVS_CHECK(st->step >= 0, state_file.string(), ": field step: expected >= 0, got ", st->step);
  WHVS_CHECK(fs::exists(model_file), model_file.string(), ": not found (the checkpoint is incomplete)");
  WHVS_CHECK(fs::exists(optimizer_file), optimizer_file.string(), ": not found (the checkpoint is incomplete)");
  auto loaded = model::LoadWhvsNet(model_file.string());
  WHVS_CHECK(CopyMatchingTensors(*loaded, *net) == static_cast<int64_t>(net->named_parameters().size()),
             model_file.string(), ": the checkpoint's weights do not match the network of these options");
  const model::MappedFile optimizer_bytes = model::OpenVerifiedTorchFile(optimizer_file.string());
  try {
    torch::load(opt, optimizer_bytes.data(), optimizer_bytes.size());
  } catch (const c10::Error& e) {
    WHVS_THROW(optimizer_file.string(), ": cannot read the optimizer state: ", OneLine(e.what_without_backtrace()));
  } catch (const std::exception& e) {
    WHVS_THROW(optimizer_file.string(), ": cannot read the optimizer state: ", OneLine(e.what()));
  }
  WHVS_LOG_INFO("train: resumed from ", ckpt.string(), " at step ", st->step);
}

// The output folder with its marker and train.json. --overwrite: the old folder goes only
// now that the data, the network and --init have been read (a bad input leaves it as it was).
void PrepareOutputFolder(const TrainOptions& o, const TrainingData& data, const model::WhvsNet& net) {
  if (!o.resume && o.overwrite) fs::remove_all(o.out);
  fs::create_directories(o.out);
  if (!IsWhvsOutputFolder(o.out)) WriteOutputMarker(o.out, "train");
  json t = ToJson(o);
  t["training_frames"] = data.frames.size();
  if (!data.unlabeled.empty()) t["unlabeled_frames"] = data.unlabeled.size();
  if (!data.unlabeled.empty()) t["temporal_triplets"] = data.temporal_centres.size();
  t["validation_crops"] = data.val.size();
  t["parameters"] = model::CountParameters(*net);
  t["settings"] = OptionsJson(TrainOptionTable(), o);
  t["threads"] = at::get_num_threads();
  WriteAtomically(o.out / "train.json", [&](const fs::path& tmp) { std::ofstream(tmp) << t.dump(1) << "\n"; });
}

// log.csv, opened for appending; the header line when the file is new.
std::ofstream OpenLog(const TrainOptions& o, bool occlusion) {
  const bool new_log = !fs::exists(o.out / "log.csv");
  std::ofstream logf(o.out / "log.csv", std::ios::app);
  if (new_log)
    logf << "step,lr,loss,train_epe,val_epe,val_bad1,val_far_epe," << (occlusion ? "val_occluded_epe," : "")
         << (o.unlabeled.empty() ? "" : "unlabeled_photometric,unlabeled_smoothness,unlabeled_left_right,unlabeled_temporal,")
         << "seconds\n";
  return logf;
}

// The training loop: optimizer steps until `steps` (or stop_after, max_minutes, a signal), a
// log line every log_every steps and at every validation, a checkpoint every
// checkpoint_minutes and at the end.
class TrainingLoop {
 public:
  TrainingLoop(const TrainOptions& o, const TrainingData& data, const json& key, model::WhvsNet& net,
               torch::optim::AdamW& opt, State* st, std::mt19937_64* rng, std::ofstream* log)
      : o_(o), data_(data), key_(key), net_(net), opt_(opt), st_(*st), rng_(*rng), log_(*log) {}
  TrainSummary Run();

 private:
  using Clock = std::chrono::steady_clock;
  static double SecondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
  void Step(double lr);
  void UnlabeledStep();
  std::string Validation();
  void WriteLog(double lr, double secs, const std::string& vals);
  void Checkpoint();

  const TrainOptions& o_;
  const TrainingData& data_;
  const json& key_;
  model::WhvsNet& net_;
  torch::optim::AdamW& opt_;
  State& st_;
  std::mt19937_64& rng_;
  std::ofstream& log_;
  TrainSummary summary_;
  Clock::time_point t0_, last_ckpt_;
  double elapsed0_ = 0;                // elapsed seconds of the checkpoint resumed from
  double loss_acc_ = 0, epe_acc_ = 0;  // sums since the last log line
  double photo_acc_ = 0, smooth_acc_ = 0, lr_acc_ = 0, temporal_acc_ = 0;  // the unlabeled terms, sums since the last log line
  int acc_n_ = 0;
};

TrainSummary TrainingLoop::Run() {
  // Ctrl-C or SIGTERM ends the step under way, then the run stops with a checkpoint as at
  // its end (summary.signal says which signal).
  const StopOnSignal stop_on_signal;
  summary_.first_step = st_.step;
  t0_ = Clock::now();
  last_ckpt_ = t0_;
  elapsed0_ = st_.elapsed;
  net_->train();
  while (st_.step < o_.steps && g_signal == 0) {
    const double lr = LearningRate(o_, st_.step);
    Step(lr);
    const double secs = elapsed0_ + SecondsSince(t0_);
    const bool do_val = !data_.val.empty() && (st_.step % o_.val_every == 0 || st_.step == o_.steps);
    if (st_.step % o_.log_every == 0 || do_val)
      WriteLog(lr, secs, do_val ? Validation() : (data_.occlusion ? ",,,," : ",,,"));
    if (SecondsSince(last_ckpt_) > 60 * o_.checkpoint_minutes) Checkpoint();
    if (o_.stop_after > 0 && st_.step >= o_.stop_after) break;
    if (o_.max_minutes > 0 && SecondsSince(t0_) > 60 * o_.max_minutes) break;
  }
  Checkpoint();
  if (data_.val.empty()) model::SaveWhvsNet(net_, (o_.out / "best.pt").string());  // nothing to select by: the last
  summary_.last_step = st_.step;
  summary_.seconds = SecondsSince(t0_);
  summary_.best_val_epe = st_.best;
  summary_.signal = g_signal;
  return summary_;
}

// One optimizer step on a sampled batch at learning rate lr; its loss and EPE are added to the sums.
void TrainingLoop::Step(double lr) {
  SetLearningRate(opt_, lr);
  const Batch b = SampleBatch(data_.frames, o_.batch, o_.crop, rng_);
  auto out = net_->forward(b.left, b.right, b.extrinsics);
  double epe = 0;
  auto loss = TrainingLoss(out, b, o_, &epe);
  opt_.zero_grad();
  loss.backward();
  if (!data_.unlabeled.empty()) UnlabeledStep();  // adds its gradients to the supervised ones
  if (o_.grad_clip > 0) torch::nn::utils::clip_grad_norm_(net_->parameters(), o_.grad_clip);
  opt_.step();
  ++st_.step;
  loss_acc_ += loss.item<double>();
  epe_acc_ += epe;
  ++acc_n_;
}

// The self-supervised loss of a batch of unlabeled crops, its gradients added to the parameters'
// (backward on its own graph, so that the supervised graph is freed first); its terms to the sums.
// With w_left_right the same crops mirrored give the right view's map for the left-right term;
// with w_temporal, crops of three frames in a row give the temporal term
// (model/self_supervised_loss.h).
void TrainingLoop::UnlabeledStep() {
  CropOptions crop = o_.crop;
  crop.noise_dn = 0;  // added noise would bury the texture the photometric term compares (occluders stay)
  const Batch u = SampleBatch(data_.unlabeled, o_.batch, crop, rng_);
  auto out = net_->forward(u.left, u.right, u.extrinsics);
  const auto s = model::ComputeSelfSupervisedLoss(u.left, u.right, out.disparity, u.valid,
                                                  model::SelfSupervisedLossOptions().smoothness_weight(o_.w_smooth));
  torch::Tensor total = s.total;
  if (o_.w_left_right > 0) {
    const auto [ml, mr] = model::MirroredInputs(u.left, u.right);
    const auto right_map = torch::flip(net_->forward(ml, mr, u.extrinsics).disparity, {3});
    const auto lr = model::LeftRightConsistency(out.disparity, right_map, u.valid);
    total = total + o_.w_left_right * lr;
    lr_acc_ += lr.item<double>();
  }
  (o_.w_unlabeled * total).backward();
  photo_acc_ += s.photometric.item<double>();
  smooth_acc_ += s.smoothness.item<double>();
  if (o_.w_temporal > 0) {  // its own graph: three more forward passes
    const auto tri = SampleTemporalTriplets(data_.unlabeled, data_.temporal_centres, o_.batch, o_.crop, rng_);
    torch::Tensor maps[3];
    for (int k = 0; k < 3; ++k) maps[k] = net_->forward(tri[k].left, tri[k].right, tri[k].extrinsics).disparity;
    const auto usable = tri[0].valid * tri[1].valid * tri[2].valid;
    const auto t = model::TemporalConsistency(maps[0], maps[1], maps[2], usable);
    (o_.w_unlabeled * o_.w_temporal * t).backward();
    temporal_acc_ += t.item<double>();
  }
}

// Validation at the current step: the log line's validation columns; best.pt when the score improved.
std::string TrainingLoop::Validation() {
  const auto m = Validate(net_, data_.val);
  char buf[128];
  std::snprintf(buf, sizeof buf, ",%.4f,%.4f,%.4f", m.epe, m.bad1, m.far_epe);
  std::string vals = buf;
  summary_.last_val_epe = m.epe;
  // The score best.pt is selected by: the clean EPE, or with occlusion augmentation the
  // mean of the clean and the occluded EPE.
  double score = m.epe;
  if (data_.occlusion) {
    const auto mo = Validate(net_, data_.val_occ);
    std::snprintf(buf, sizeof buf, ",%.4f", mo.epe);
    vals += buf;
    score = 0.5 * (m.epe + mo.epe);
    WHVS_LOG_INFO("train: step ", st_.step, " occluded validation EPE ", mo.epe, " px");
  }
  if (score < st_.best) {
    st_.best = score;
    model::SaveWhvsNet(net_, (o_.out / "best.pt").string());
  }
  WHVS_LOG_INFO("train: step ", st_.step, " validation EPE ", m.epe, " px, Bad1 ", 100 * m.bad1, "%, far EPE ",
                m.far_epe, " px");
  return vals;
}

// A log.csv line (and the log) of the means since the last line; vals: the validation columns.
void TrainingLoop::WriteLog(double lr, double secs, const std::string& vals) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "%lld,%.3g,%.5f,%.4f", static_cast<long long>(st_.step), lr, loss_acc_ / acc_n_,
                epe_acc_ / acc_n_);
  log_ << buf << vals;
  if (!data_.unlabeled.empty()) {  // a term whose weight is 0 is not computed: its column stays empty
    std::snprintf(buf, sizeof buf, ",%.5f,%.5f,", photo_acc_ / acc_n_, smooth_acc_ / acc_n_);
    log_ << buf;
    if (o_.w_left_right > 0) log_ << lr_acc_ / acc_n_;
    log_ << ",";
    if (o_.w_temporal > 0) log_ << temporal_acc_ / acc_n_;
    WHVS_LOG_INFO("train: unlabeled photometric ", photo_acc_ / acc_n_, ", smoothness ", smooth_acc_ / acc_n_,
                  o_.w_left_right > 0 ? ", left-right " + std::to_string(lr_acc_ / acc_n_) : "",
                  o_.w_temporal > 0 ? ", temporal " + std::to_string(temporal_acc_ / acc_n_) : "");
  }
  log_ << "," << secs << "\n" << std::flush;
  photo_acc_ = smooth_acc_ = lr_acc_ = temporal_acc_ = 0;
  WHVS_LOG_INFO("train: step ", st_.step, "/", o_.steps, " loss ", loss_acc_ / acc_n_, " train EPE ",
                epe_acc_ / acc_n_, " px, lr ", lr, ", ", secs, " s");
  loss_acc_ = epe_acc_ = 0;
  acc_n_ = 0;
}

void TrainingLoop::Checkpoint() {
  std::ostringstream r;
  r << rng_;
  st_.rng = r.str();
  st_.elapsed = elapsed0_ + SecondsSince(t0_);
  SaveCheckpoint(o_.out, net_, opt_, st_, key_);
  last_ckpt_ = Clock::now();
}

}  // namespace

TrainSummary RunTraining(const TrainOptions& o) {
  o.Check();
  const RunStart start = CheckRunStart(o);
  model::SetIntraOpThreads(o.threads);  // 0: the process's cores (model/threads.h)
  torch::manual_seed(o.seed);
  const TrainingData data = LoadTrainingData(o);
  // The input convention (train/dataset.h) travels with the model: its residual margin, and the
  // correlation's candidates limited to the 2 x margin px of the residual, as at inference.
  model::WhvsNet net(model::WhvsNetOptions(o.net).residual_margin(o.crop.residual_margin));
  net->set_max_disparity(2 * o.crop.residual_margin);
  torch::optim::AdamW opt(net->parameters(), torch::optim::AdamWOptions(o.lr).weight_decay(o.weight_decay));
  if (!o.init.empty() && !start.resuming) InitFromWeights(o.init, net);
  State st;
  std::mt19937_64 rng(o.seed);
  const json key = ResumeKey(o);
  if (start.resuming) LoadCheckpoint(start.ckpt, key, net, opt, &st, &rng);
  PrepareOutputFolder(o, data, net);
  std::ofstream logf = OpenLog(o, data.occlusion);
  return TrainingLoop(o, data, key, net, opt, &st, &rng, &logf).Run();
}

}  // namespace whvs::train
