#include <cstdio>

#include "commands.h"
#include "whvs/pipeline/evaluate.h"
#include "whvs/pipeline/quality_report.h"

namespace whvs::cli {

void setup_eval(CLI::App& app, EvalCommand& c) {
  QualityReportOptions& q = c.quality;
  app.add_option("run", c.options.run, "reconstruction folder (from whvs reconstruct)")->required();
  app.add_option("--truth", c.options.truth,
                 "synthetic run folder (from whvs synth) with gt/: compare with its ground truth -> RUN/eval.json, "
                 "RUN/eval/ (only those); without it: the quality report -> RUN/quality.json");
  app.add_option("--ring-width", c.options.ring_width, "with --truth: radial MAE ring width, m")->capture_default_str();
  app.add_flag("--require-dispersion", q.require_dispersion,
               "without --truth: a record too short (< 60 s or 64 frames), in baseline units or unevenly spaced for "
               "the dispersion-shell share is an error (exit 1, nothing written)");
  app.add_option("--depth", q.depth, "without --truth: water depth of the dispersion shell, m (<= 0: deep water)")
      ->capture_default_str();
  app.footer(
      "Without --truth, RUN/quality.json holds per frame: footprint coverage, std(eta) and its ratio to the median "
      "(flagged outside [0.75, 1.33]), the temporal noise rms(eta(t) - (eta(t-dt) + eta(t+dt))/2) * sqrt(2/3) and "
      "its wave-corrected form, the photometric agreement of summary.json and the median eta_std of eta.nc when "
      "they have them; over the record their medians and, for records of >= 60 s, the share of the (k, f) energy on "
      "the linear dispersion shell.");
  RecordGivenOptions(app, c.given);
}

int run_eval(const EvalCommand& c) {
  const bool truth = !c.options.truth.empty();
  const GivenOptions& given = c.given;
  RefuseUnused(given, "--ring-width", !truth, "only with --truth (the comparison with ground truth)");
  RefuseUnused(given, "--require-dispersion", truth, "only without --truth (the quality report)");
  RefuseUnused(given, "--depth", truth, "only without --truth (the quality report)");
  if (!truth) {
    QualityReportOptions q = c.quality;
    q.run = c.options.run;
    const nlohmann::json r = RunQualityReport(q);
    std::printf("whvs eval: quality of %s without ground truth (written to %s)\n%s", c.options.run.c_str(),
                (c.options.run / "quality.json").c_str(), FormatQualityReport(r).c_str());
    return 0;
  }
  const nlohmann::json r = RunEvaluate(c.options);
  std::printf("whvs eval: %s against %s (written to %s)\n%s", c.options.run.c_str(), c.options.truth.c_str(),
              (c.options.run / "eval.json").c_str(), FormatEvaluation(r).c_str());
  return 0;
}

}  // namespace whvs::cli
