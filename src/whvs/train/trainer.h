// `whvs train`: trains WHVS-Net on synthetic stereo crops (train/dataset.h).
//
// Supervised loss: the position-aware weighted L1 of Eqs. 17-18 (model/loss.h) on the full-resolution
// d_pred, plus the same loss on the intermediate estimates (deep supervision):
//   L = L(d_pred) + w_decoded Σ_s L(d_decoded,s) + w_match Σ_s L(d_match,s)
//       + w_refined Σ_i L(d_refined,i)   (1/4 refinement iterations, model/refine.h),
// with the ground truth of scale s (1/8, 1/16, 1/32) its valid-masked average pool, divided by
// the scale factor (disparities in pixels of that scale; 1/4 for d_refined) and valid where the whole pooled
// window was. The intermediate terms let the correlation features learn from the first
// steps (a fresh decoder passes d_match through); set both weights to 0 for the paper's
// final-output-only loss.
// With unlabeled pairs (`unlabeled`), each step also draws a batch of their crops (same size,
// the right view warped by the pair's own plane estimate less the margin; gain and gamma
// jittered and, with occlusion augmentation, occluders painted as for the synthetic crops; no
// added noise) and adds w_unlabeled times its self-supervised loss
// on d_pred (model/self_supervised_loss.h): the real images pull the network towards what
// explains them, the synthetic truth keeps it from drifting. Validation stays on the synthetic
// held-out runs.
// Optimizer: AdamW (weight decay 1e-4), linear warm-up from lr/100 over `warmup` steps, then
// cosine decay to lr_final_fraction * lr at `steps`; gradient norm clipped at grad_clip.
// `init`: a fine-tuning start (e.g. a network trained without the refinement stage): the
// matching parameters are copied, the rest keep their initialisation (the refinement stage
// starts as the identity); the optimizer starts fresh. Logged, and recorded in train.json.
// The schedule is a function of the step alone, so a resumed run follows it exactly.
//
// Output folder OUT (created; must not exist unless resume or overwrite):
//   checkpoint/   model.pt (SaveWhvsNet), optimizer.pt, state.json (step, RNG state, best
//                 validation EPE, elapsed seconds): written as checkpoint.partial and
//                 swapped in, every checkpoint_minutes and at the end; `--resume` continues
//                 from it (same options required; --steps may grow)
//   best.pt       the weights with the lowest validation EPE so far (SaveWhvsNet); with
//                 occlusion augmentation (crop.occlusion_probability > 0) the lowest mean of
//                 the clean and the occluded validation EPE (the same crops with seeded
//                 occluders, dataset.h)
//   log.csv       step, lr, loss, train EPE, validation EPE / Bad1 / far-field EPE,
//                 [occluded validation EPE,] [with unlabeled pairs: their photometric and
//                 smoothness terms,] seconds
//   train.json    every option, the data folders and frame counts, parameters, the seed, and the
//                 settings (the options, train/train_options.h)
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "whvs/model/whvs_net.h"
#include "whvs/train/dataset.h"

namespace whvs::train {

// Declared as options in train/train_options.h (the step counts are long long, a type an option
// table holds, rather than int64_t).
struct TrainOptions {
  std::vector<std::filesystem::path> data;  // training runs (folders of whvs synth runs)
  std::vector<std::filesystem::path> val;   // held-out runs for validation
  // Self-supervised adaptation: pairs without ground truth (LoadUnlabeledFrames). Each step then
  // adds, to the supervised loss of a synthetic batch, w_unlabeled times the self-supervised
  // loss (model/self_supervised_loss.h, smoothness weight w_smooth) of a batch of these.
  std::vector<std::filesystem::path> unlabeled;
  double w_unlabeled = 0.5, w_smooth = 0.1;
  // Within the self-supervised loss: the left-right term (the crops mirrored: one more forward
  // pass) and, for a rig that stands still over the sea, the temporal term (three frames in a
  // row of one run: three more); 0 = not computed.
  double w_left_right = 0.1, w_temporal = 0.0;
  std::filesystem::path out;
  bool resume = false, overwrite = false;
  long long steps = 20000;
  int batch = 2;
  CropOptions crop;
  double lr = 2e-4, lr_final_fraction = 0.05, weight_decay = 1e-4, grad_clip = 1.0;
  long long warmup = 300;
  double w_decoded = 0.5, w_match = 0.25;  // deep supervision weights
  double w_refined = 0.5;                  // each 1/4 refinement iteration (when the net has them)
  std::filesystem::path init;              // start from these weights (a WhvsNet file): every
                                           // parameter whose name and shape match is copied
  double loss_alpha = 0.3, loss_beta = 2.0;
  uint64_t seed = 1;
  double checkpoint_minutes = 5;
  long long val_every = 250;    // steps
  int val_crops_per_frame = 4;
  long long log_every = 10;
  int threads = 0;              // 0: all cores
  double max_minutes = 0;       // stop (with a checkpoint) after this long; 0 = no limit
  long long stop_after = 0;     // stop (with a checkpoint) at this step, schedule unchanged; 0 = at `steps`
  model::WhvsNetOptions net;
  void Check() const;
};

struct ValidationMetrics {
  double epe = 0, bad1 = 0, far_epe = 0;  // px, fraction, px (far = top third of each crop's rows)
  long pixels = 0;
};

// Mean over the crops of the full-resolution disparity error (valid pixels).
ValidationMetrics Validate(model::WhvsNet& net, const std::vector<Batch>& crops);

struct TrainSummary {
  int64_t first_step = 0, last_step = 0;
  double seconds = 0, best_val_epe = 0, last_val_epe = 0;
  int signal = 0;  // SIGINT or SIGTERM when one stopped the run (checkpoint saved), else 0
};

// Trains (or, with resume, continues the checkpoint in out). While the loop runs, SIGINT and
// SIGTERM stop it after the step under way, with a checkpoint as at the end, and the summary
// names the signal. Throws whvs::Error naming the option or file on bad input: data folders,
// --resume without a checkpoint or with options that differ from it (naming the first keys
// that do), a damaged checkpoint file.
TrainSummary RunTraining(const TrainOptions& options);

// The learning rate at `step` (warm-up, cosine).
double LearningRate(const TrainOptions& o, int64_t step);

// The total loss of one batch and the EPE of d_pred (for tests and the loop).
torch::Tensor TrainingLoss(const model::WhvsNetOutput& out, const Batch& batch, const TrainOptions& o,
                           double* epe = nullptr);

}  // namespace whvs::train
