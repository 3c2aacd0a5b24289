#include <csignal>
#include <cstdio>
#include <string>
#include <vector>

#include "commands.h"
#include "whvs/core/error.h"
#include "whvs/core/logging.h"
#ifdef WHVS_HAVE_MODEL
#include "option_cli.h"
#include "whvs/train/train_options.h"
#include "whvs/train/trainer.h"
#endif

namespace whvs::cli {

#ifdef WHVS_HAVE_MODEL
// The flags that TrainOptionTable does not declare (train/train_options.h): the crop size as
// one pair, the attention kind (an enum). The defaults are TrainOptions' own.
void AddUntabledTrainOptions(CLI::App& app, TrainCommand& c) {
  train::TrainOptions& o = *c.options;
  app.add_option_function<std::vector<int>>(
         "--crop", [&o](const std::vector<int>& hw) { o.crop.height = hw.at(0), o.crop.width = hw.at(1); },
         "crop height and width, px (multiples of 8 * 2^(scales-1))")
      ->expected(2)
      ->default_str("[" + std::to_string(o.crop.height) + "," + std::to_string(o.crop.width) + "]");
  app.add_option("--attention-eighth", c.attention_eighth, "attention at 1/8: linear (default) or exact")
      ->default_str(train::AttentionKindName(o.net.attention_kind_eighth()));
}
#endif

void setup_train(CLI::App& app, TrainCommand& c) {
#ifdef WHVS_HAVE_MODEL
  c.options = std::make_shared<train::TrainOptions>();
  app.add_option("--data", c.options->data, "training data: whvs synth runs or folders of them "
                                            "(scripts/make-training-data.py)")->required();
  app.add_option("--val", c.options->val, "held-out validation runs (validation EPE in log.csv, best.pt)");
  app.add_option("--unlabeled", c.options->unlabeled,
                 "pairs without ground truth to adapt to (self-supervised): whvs reconstruct --write-rectified runs "
                 "or folders of them");
  AddOptions(app, train::TrainOptionTable(), *c.options);
  app.get_option("--out")->required();
  AddUntabledTrainOptions(app, c);
  app.add_flag("--quiet,-q", c.quiet, "no progress output");
#else
  app.allow_extras();  // run_train says that this build has no training
#endif
}

int run_train(const TrainCommand& c) {
#ifndef WHVS_HAVE_MODEL
  (void)c;
  WHVS_THROW("train: this whvs was built without libtorch (WHVS_BUILD_MODEL=OFF); install libtorch-dev and rebuild");
#else
  if (c.quiet) SetLogLevel(LogLevel::kWarning);
  train::TrainOptions o = *c.options;
  if (!c.attention_eighth.empty()) {
    WHVS_CHECK(c.attention_eighth == "linear" || c.attention_eighth == "exact",
               "train: --attention-eighth: expected linear or exact, got '", c.attention_eighth, "'");
    o.net.attention_kind_eighth(c.attention_eighth == "exact" ? model::AttentionKind::kExact
                                                               : model::AttentionKind::kLinear);
  }
  const int64_t scales = o.net.num_scales();
  if (scales >= 1 && scales < 3) {
    auto ch = o.net.reference_channels();
    ch.resize(scales);
    o.net.reference_channels(ch);
  }
  const auto s = train::RunTraining(o);
  std::printf("whvs train: steps %lld -> %lld in %.0f s -> %s\n", static_cast<long long>(s.first_step),
              static_cast<long long>(s.last_step), s.seconds, o.out.c_str());
  if (!o.val.empty()) std::printf("validation EPE: best %.4f px, last %.4f px\n", s.best_val_epe, s.last_val_epe);
  if (s.signal != 0) {
    // Interrupted (Ctrl-C, SIGTERM): the checkpoint is saved; the shell's code for the signal.
    std::fflush(stdout);
    std::fprintf(stderr,
                 "whvs train: interrupted by %s at step %lld of %lld; the checkpoint is saved in %s/checkpoint: "
                 "continue the run with the same command and --resume\n",
                 s.signal == SIGINT ? "SIGINT" : s.signal == SIGTERM ? "SIGTERM" : "a signal",
                 static_cast<long long>(s.last_step), o.steps, o.out.c_str());
    return 128 + s.signal;
  }
  return 0;
#endif
}

}  // namespace whvs::cli
