#include "whvs/train/trainer.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/core/logging.h"
#include "whvs/model/loss.h"
#include "whvs/model/threads.h"

namespace whvs::train {
namespace fs = std::filesystem;
using nlohmann::json;
namespace F = torch::nn::functional;

namespace {

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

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
          {"crop", {{"height", o.crop.height}, {"width", o.crop.width}, {"max_residual_min", o.crop.max_residual_min},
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
  for (const char* k : {"steps", "val_every", "val", "data"}) j.erase(k);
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
  WHVS_CHECK(crop.max_residual_min >= 0, "train: crop.max_residual_min must be >= 0");
  WHVS_CHECK(crop.occlusion_probability >= 0 && crop.occlusion_probability <= 1,
             "train: --occlusion: a probability in [0, 1], got ", crop.occlusion_probability);
  WHVS_CHECK(crop.occlusion_fill_probability >= 0 && crop.occlusion_fill_probability <= 1,
             "train: --occlusion-fill: a probability in [0, 1], got ", crop.occlusion_fill_probability);
  WHVS_CHECK(crop.occlusion_max_ratio > 0.02 && crop.occlusion_max_ratio <= 0.9,
             "train: --occlusion-max-ratio: must be in (0.02, 0.9], got ", crop.occlusion_max_ratio);
  WHVS_CHECK(crop.occlusion_dn_low >= 0 && crop.occlusion_dn_low <= crop.occlusion_dn_high &&
                 crop.occlusion_dn_high <= 255,
             "train: occlusion grey values: expected 0 <= low <= high <= 255");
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

TrainSummary RunTraining(const TrainOptions& o) {
  o.Check();
  const fs::path ckpt = CheckpointDir(o.out);
  const bool resuming = o.resume && !ckpt.empty();
  if (!o.resume && fs::exists(o.out)) {
    WHVS_CHECK(o.overwrite, "train: ", o.out.string(),
               " exists (use --resume to continue its checkpoint, or --overwrite to start again)");
    fs::remove_all(o.out);
  }
  if (o.resume && ckpt.empty() && fs::exists(o.out))
    WHVS_THROW("train: --resume: ", o.out.string(), " has no checkpoint/state.json to resume from");
  model::SetIntraOpThreads(o.threads);  // 0: the process's cores (model/threads.h)
  torch::manual_seed(o.seed);

  WHVS_LOG_INFO("train: loading frames");
  const auto frames = LoadStereoFrames(o.data);
  std::vector<Batch> val, val_occ;  // val_occ: the same crops with occluders (with occlusion augmentation)
  const bool occlusion = o.crop.occlusion_probability > 0;
  if (!o.val.empty()) {
    const auto val_frames = LoadStereoFrames(o.val);
    val = ValidationCrops(val_frames, o.val_crops_per_frame, o.crop);
    if (occlusion) val_occ = ValidationCrops(val_frames, o.val_crops_per_frame, o.crop, true);
  }
  WHVS_LOG_INFO("train: ", frames.size(), " training frames, ", val.size(), " validation crops",
                occlusion ? " (and the same with occluders)" : "");

  model::WhvsNet net(o.net);
  torch::optim::AdamW opt(net->parameters(), torch::optim::AdamWOptions(o.lr).weight_decay(o.weight_decay));
  if (!o.init.empty() && !resuming) {
    WHVS_CHECK(fs::exists(o.init), "train: --init: ", o.init.string(), " does not exist");
    const int64_t copied = CopyMatchingTensors(*model::LoadWhvsNet(o.init.string()), *net);
    WHVS_CHECK(copied > 0, "train: --init: no parameter of ", o.init.string(), " matches the network");
    WHVS_LOG_INFO("train: --init ", o.init.string(), ": ", copied, " tensors copied, ",
                  static_cast<int64_t>(net->named_parameters().size()) - copied, " newly initialised");
  }
  State st;
  std::mt19937_64 rng(o.seed);
  const json key = ResumeKey(o);
  if (resuming) {
    const json j = json::parse(ReadTextFile(ckpt / "state.json"));
    if (j.at("options") != key)
      WHVS_THROW("train: --resume: the options differ from those of ", (ckpt / "state.json").string(),
                 " (only --steps, --val-every and the data folders may change); checkpoint: ", j.at("options").dump(),
                 " now: ", key.dump());
    auto loaded = model::LoadWhvsNet((ckpt / "model.pt").string());
    WHVS_CHECK(CopyMatchingTensors(*loaded, *net) == static_cast<int64_t>(net->named_parameters().size()),
               "train: --resume: the checkpoint's weights do not match the network");
    torch::load(opt, (ckpt / "optimizer.pt").string());
    st.step = j.at("step").get<int64_t>();
    st.best = j.at("best_val_epe").get<double>();
    st.elapsed = j.at("elapsed_s").get<double>();
    std::istringstream(j.at("rng").get<std::string>()) >> rng;
    WHVS_LOG_INFO("train: resumed from ", ckpt.string(), " at step ", st.step);
  }
  fs::create_directories(o.out);
  {
    json t = ToJson(o);
    t["training_frames"] = frames.size();
    t["validation_crops"] = val.size();
    t["parameters"] = model::CountParameters(*net);
    t["threads"] = at::get_num_threads();
    WriteAtomically(o.out / "train.json", [&](const fs::path& tmp) { std::ofstream(tmp) << t.dump(1) << "\n"; });
  }
  const bool new_log = !fs::exists(o.out / "log.csv");
  std::ofstream logf(o.out / "log.csv", std::ios::app);
  if (new_log)
    logf << "step,lr,loss,train_epe,val_epe,val_bad1,val_far_epe," << (occlusion ? "val_occluded_epe," : "")
         << "seconds\n";

  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  TrainSummary summary;
  summary.first_step = st.step;
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  auto last_ckpt = t0;
  const double elapsed0 = st.elapsed;
  double loss_acc = 0, epe_acc = 0;
  int acc_n = 0;
  auto checkpoint = [&] {
    std::ostringstream r;
    r << rng;
    st.rng = r.str();
    st.elapsed = elapsed0 + std::chrono::duration<double>(clock::now() - t0).count();
    SaveCheckpoint(o.out, net, opt, st, key);
    last_ckpt = clock::now();
  };
  net->train();
  while (st.step < o.steps && !g_stop) {
    const double lr = LearningRate(o, st.step);
    SetLearningRate(opt, lr);
    const Batch b = SampleBatch(frames, o.batch, o.crop, rng);
    auto out = net->forward(b.left, b.right, b.extrinsics);
    double epe = 0;
    auto loss = TrainingLoss(out, b, o, &epe);
    opt.zero_grad();
    loss.backward();
    if (o.grad_clip > 0) torch::nn::utils::clip_grad_norm_(net->parameters(), o.grad_clip);
    opt.step();
    ++st.step;
    loss_acc += loss.item<double>();
    epe_acc += epe;
    ++acc_n;
    const double secs = elapsed0 + std::chrono::duration<double>(clock::now() - t0).count();
    const bool do_val = !val.empty() && (st.step % o.val_every == 0 || st.step == o.steps);
    if (st.step % o.log_every == 0 || do_val) {
      std::string vals = occlusion ? ",,,," : ",,,";
      if (do_val) {
        const auto m = Validate(net, val);
        char buf[128];
        std::snprintf(buf, sizeof buf, ",%.4f,%.4f,%.4f", m.epe, m.bad1, m.far_epe);
        vals = buf;
        summary.last_val_epe = m.epe;
        // The score best.pt is selected by: the clean EPE, or with occlusion augmentation the
        // mean of the clean and the occluded EPE.
        double score = m.epe;
        if (occlusion) {
          const auto mo = Validate(net, val_occ);
          std::snprintf(buf, sizeof buf, ",%.4f", mo.epe);
          vals += buf;
          score = 0.5 * (m.epe + mo.epe);
          WHVS_LOG_INFO("train: step ", st.step, " occluded validation EPE ", mo.epe, " px");
        }
        if (score < st.best) {
          st.best = score;
          model::SaveWhvsNet(net, (o.out / "best.pt").string());
        }
        WHVS_LOG_INFO("train: step ", st.step, " validation EPE ", m.epe, " px, Bad1 ", 100 * m.bad1, "%, far EPE ",
                  m.far_epe, " px");
      }
      char buf[160];
      std::snprintf(buf, sizeof buf, "%lld,%.3g,%.5f,%.4f", static_cast<long long>(st.step), lr, loss_acc / acc_n,
                    epe_acc / acc_n);
      logf << buf << vals << "," << secs << "\n" << std::flush;
      WHVS_LOG_INFO("train: step ", st.step, "/", o.steps, " loss ", loss_acc / acc_n, " train EPE ", epe_acc / acc_n,
                " px, lr ", lr, ", ", secs, " s");
      loss_acc = epe_acc = 0;
      acc_n = 0;
    }
    if (std::chrono::duration<double>(clock::now() - last_ckpt).count() > 60 * o.checkpoint_minutes) checkpoint();
    if (o.stop_after > 0 && st.step >= o.stop_after) break;
    if (o.max_minutes > 0 && std::chrono::duration<double>(clock::now() - t0).count() > 60 * o.max_minutes) break;
  }
  checkpoint();
  if (val.empty()) model::SaveWhvsNet(net, (o.out / "best.pt").string());  // nothing to select by: the last
  summary.last_step = st.step;
  summary.seconds = std::chrono::duration<double>(clock::now() - t0).count();
  summary.best_val_epe = st.best;
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  g_stop = false;
  return summary;
}

}  // namespace whvs::train
