#include <csignal>
#include <cstdio>

#include "commands.h"
#include "whvs/core/error.h"
#include "whvs/core/logging.h"
#ifdef WHVS_HAVE_MODEL
#include "whvs/train/trainer.h"
#endif

namespace whvs::cli {

void setup_train(CLI::App& app, TrainCommand& c) {
  app.add_option("--data", c.data, "training data: whvs synth runs or folders of them "
                                   "(scripts/make-training-data.py)")->required();
  app.add_option("--val", c.val, "held-out validation runs (validation EPE in log.csv, best.pt)");
  app.add_option("--out,-o", c.out, "output folder (checkpoint/, best.pt, log.csv, train.json)")->required();
  app.add_flag("--resume", c.resume, "continue the checkpoint in --out (same options; --steps may grow); "
                                     "Ctrl-C or SIGTERM stops a run with a checkpoint (exit 130 or 143)");
  app.add_flag("--overwrite", c.overwrite, "start again in an existing --out");
  app.add_option("--steps", c.steps, "total optimizer steps (the schedule's length)")->capture_default_str();
  app.add_option("--stop-after", c.stop_after, "stop with a checkpoint at this step (schedule unchanged; 0 = --steps)");
  app.add_option("--max-minutes", c.max_minutes, "stop with a checkpoint after this many minutes (0 = no limit)");
  app.add_option("--batch", c.batch, "crops per step")->capture_default_str();
  app.add_option("--crop", c.crop, "crop height and width, px (multiples of 8 * 2^(scales-1))")
      ->expected(2)->capture_default_str();
  app.add_option("--max-residual-min", c.max_residual_min,
                 "right-crop shift: the crop's smallest disparity lands in [0, this] px")->capture_default_str();
  app.add_option("--occlusion", c.occlusion,
                 "occlusion augmentation: probability that a crop gets painted occluders in each view "
                 "(0 = off; train/dataset.h)")->capture_default_str();
  app.add_option("--occlusion-fill", c.occlusion_fill,
                 "of the occluded crops, the fraction whose occluders are filled smoothly from the pixels around "
                 "them (as --mask-fill does at inference) instead of painted")->capture_default_str();
  app.add_option("--occlusion-max-ratio", c.occlusion_max_ratio,
                 "largest occluded fraction drawn (uniform from 0.02)")->capture_default_str();
  app.add_option("--lr", c.lr, "peak learning rate (AdamW)")->capture_default_str();
  app.add_option("--weight-decay", c.weight_decay, "AdamW weight decay")->capture_default_str();
  app.add_option("--warmup", c.warmup, "linear warm-up steps")->capture_default_str();
  app.add_option("--w-decoded", c.w_decoded, "deep supervision weight of the per-scale decoder estimates")
      ->capture_default_str();
  app.add_option("--w-match", c.w_match, "deep supervision weight of the per-scale correlation estimates")
      ->capture_default_str();
  app.add_option("--seed", c.seed, "random seed (weights, crops, augmentation)")->capture_default_str();
  app.add_option("--checkpoint-minutes", c.checkpoint_minutes, "checkpoint interval")->capture_default_str();
  app.add_option("--val-every", c.val_every, "validate every N steps")->capture_default_str();
  app.add_option("--val-crops", c.val_crops, "validation crops per held-out frame")->capture_default_str();
  app.add_option("--threads", c.threads, "intra-op threads (0 = all cores)")->capture_default_str();
  app.add_option("--scales", c.scales, "multi-scale depth: 3 (1/8, 1/16, 1/32), 2 or 1 (Table 3)")->capture_default_str();
  app.add_flag("--no-attention", c.no_attention, "ablation: no attention and no reference encoder (Table 3)");
  app.add_flag("--no-temporal", c.no_temporal, "ablation: the model is used without temporal fusion (Table 3)");
  app.add_option("--attention-eighth", c.attention_eighth, "attention at 1/8: linear (default) or exact")
      ->capture_default_str();
  app.add_option("--key-dim", c.key_dim, "attention query/key width D_a")->capture_default_str();
  app.add_option("--refine-iterations", c.refine_iterations,
                 "iterations of the 1/4 local-correlation refinement (0 = none, the paper's network; "
                 "runs started before it existed resume with 0)")->capture_default_str();
  app.add_option("--refine-radius", c.refine_radius, "refinement search radius, px at 1/4")->capture_default_str();
  app.add_option("--w-refined", c.w_refined, "deep supervision weight of each refinement iteration")
      ->capture_default_str();
  app.add_option("--init", c.init, "start from the weights of this model file (those whose name and shape match; "
                                   "e.g. a network trained without refinement)");
  app.add_flag("--quiet,-q", c.quiet, "no progress output");
}

int run_train(const TrainCommand& c) {
#ifndef WHVS_HAVE_MODEL
  (void)c;
  WHVS_THROW("train: this whvs was built without libtorch (WHVS_BUILD_MODEL=OFF); install libtorch-dev and rebuild");
#else
  if (c.quiet) SetLogLevel(LogLevel::kWarning);
  train::TrainOptions o;
  for (const auto& d : c.data) o.data.emplace_back(d);
  for (const auto& d : c.val) o.val.emplace_back(d);
  o.out = c.out;
  o.resume = c.resume;
  o.overwrite = c.overwrite;
  o.steps = c.steps;
  o.stop_after = c.stop_after;
  o.max_minutes = c.max_minutes;
  o.batch = c.batch;
  o.crop.height = c.crop.at(0);
  o.crop.width = c.crop.at(1);
  o.crop.max_residual_min = c.max_residual_min;
  o.crop.occlusion_probability = c.occlusion;
  o.crop.occlusion_max_ratio = c.occlusion_max_ratio;
  o.crop.occlusion_fill_probability = c.occlusion_fill;
  o.lr = c.lr;
  o.weight_decay = c.weight_decay;
  o.warmup = c.warmup;
  o.w_decoded = c.w_decoded;
  o.w_match = c.w_match;
  o.w_refined = c.w_refined;
  o.init = c.init;
  o.seed = c.seed;
  o.checkpoint_minutes = c.checkpoint_minutes;
  o.val_every = c.val_every;
  o.val_crops_per_frame = c.val_crops;
  o.threads = c.threads;
  WHVS_CHECK(c.attention_eighth == "linear" || c.attention_eighth == "exact",
             "train: --attention-eighth: expected linear or exact, got '", c.attention_eighth, "'");
  o.net.num_scales(c.scales).use_attention(!c.no_attention).use_temporal(!c.no_temporal).attention_key_dim(c.key_dim)
      .refine_iterations(c.refine_iterations).refine_radius(c.refine_radius)
      .attention_kind_eighth(c.attention_eighth == "exact" ? model::AttentionKind::kExact : model::AttentionKind::kLinear);
  if (c.scales >= 1 && c.scales < 3) {
    auto ch = o.net.reference_channels();
    ch.resize(c.scales);
    o.net.reference_channels(ch);
  }
  const auto s = train::RunTraining(o);
  std::printf("whvs train: steps %lld -> %lld in %.0f s -> %s\n", static_cast<long long>(s.first_step),
              static_cast<long long>(s.last_step), s.seconds, c.out.c_str());
  if (!c.val.empty()) std::printf("validation EPE: best %.4f px, last %.4f px\n", s.best_val_epe, s.last_val_epe);
  if (s.signal != 0) {
    // Interrupted (Ctrl-C, SIGTERM): the checkpoint is saved; the shell's code for the signal.
    std::fflush(stdout);
    std::fprintf(stderr,
                 "whvs train: interrupted by %s at step %lld of %lld; the checkpoint is saved in %s/checkpoint: "
                 "continue the run with the same command and --resume\n",
                 s.signal == SIGINT ? "SIGINT" : s.signal == SIGTERM ? "SIGTERM" : "a signal",
                 static_cast<long long>(s.last_step), static_cast<long long>(o.steps), c.out.c_str());
    return 128 + s.signal;
  }
  return 0;
#endif
}

}  // namespace whvs::cli
