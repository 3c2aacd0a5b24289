#include <cstdio>

#include "commands.h"
#include "option_cli.h"
#include "whvs/core/logging.h"
#include "whvs/pipeline/occlusion_study.h"
#include "whvs/pipeline/occlusion_study_options.h"

namespace whvs::cli {

CLI::App* setup_study(CLI::App& study, StudyOcclusionCommand& c) {
  study.require_subcommand(1);
  CLI::App& app = *study.add_subcommand(
      "occlusion", "SV (SGBM) and NN (WHVS-Net) under localized / distributed occlusion and in the "
                   "non-overlapping field of view (paper Fig. 5), on a held-out synthetic sequence");
  auto& o = c.options;
  AddOptions(app, OcclusionStudyOptionTable(), o);
  app.get_option("--out")->required();
  app.get_option("--nn-mask-paint-radius")->check(CLI::NonNegativeNumber);
  app.get_option("--nn-mask-drop-margin")->check(CLI::NonNegativeNumber);
  app.get_option("--ratios")->delimiter(',')->default_str(CLI::detail::to_string(o.ratios));
  app.get_option("--nn-ratios")->delimiter(',');
  // A list of names, which the table cannot hold.
  app.add_option("--patterns", o.patterns, "occlusion patterns (localized, distributed)")->delimiter(',')
      ->capture_default_str();
  RecordGivenOptions(app, c.given);
  return &app;
}

int run_study_occlusion(StudyOcclusionCommand& c) {
  auto& o = c.options;
  if (o.quiet) SetLogLevel(LogLevel::kWarning);
  WHVS_CHECK(o.sea_seed >= 0, "--seed: must be >= 0, got ", o.sea_seed);
  WHVS_CHECK(o.mask_seed >= 0, "--mask-seed: must be >= 0, got ", o.mask_seed);
  o.Check();  // the values first (each names its flag), then what the options given leave unused
  // Options that the others given make do nothing: values refused, --no-X flags warned of.
  const GivenOptions& given = c.given;
  for (const char* flag : {"--model", "--nn-mask", "--nn-ratios", "--nn-mask-paint-radius", "--nn-mask-drop-margin"})
    RefuseUnused(given, flag, !o.nn, "an option of the NN (WHVS-Net) runs, which --no-nn leaves out");
  for (const char* flag : {"--no-temporal", "--nn-mask-cross-fill", "--no-nn-mask-key-prior"})
    WarnUnused(given, flag, !o.nn, "--no-nn leaves out the NN (WHVS-Net) runs");
  const bool unknown = o.nn && o.nn_mask == "unknown";
  for (const char* flag : {"--nn-mask-paint-radius", "--nn-mask-drop-margin"})
    RefuseUnused(given, flag, unknown, "an option of --nn-mask known; with --nn-mask unknown NN gets no masks");
  for (const char* flag : {"--nn-mask-cross-fill", "--no-nn-mask-key-prior"})
    WarnUnused(given, flag, unknown, "with --nn-mask unknown NN gets no masks");
  RefuseUnused(given, "--centre-fraction", !o.non_overlap,
               "the centre of the non-overlapping field-of-view case, which --no-non-overlap skips");
  const nlohmann::json r = RunOcclusionStudy(o);
  std::printf("whvs study occlusion: %s (study.json, table.csv, fig5c_error_vs_ratio.png, fig5d_error_maps.png)\n%s",
              o.out.c_str(), FormatOcclusionStudy(r).c_str());
  return 0;
}

}  // namespace whvs::cli
