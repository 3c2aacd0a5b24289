// The whvs CLI: one subcommand per file, each with setup_x (declares its options on a
// CLI11 subcommand) and run_x (does the work; what tests call). run_x returns the exit code.
#pragma once

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "whvs/core/error.h"
#include "whvs/core/logging.h"
#include "whvs/core/parallel.h"

#include "whvs/pipeline/synth_sequence.h"
#include "whvs/pipeline/evaluate.h"
#include "whvs/pipeline/quality_report.h"
#include "whvs/pipeline/reconstruct.h"
#include "whvs/pipeline/velocity.h"
#include "whvs/pipeline/spectrum.h"
#include "whvs/pipeline/occlusion_study.h"

namespace whvs::train {
struct TrainOptions;
}  // namespace whvs::train

namespace whvs::cli {

// The options a command line gave, by every long name of each ("--hs", "--no-temporal"):
// what tells an option the user gave from its default (no value can stand for "not given":
// every value can be typed). Filled by RecordGivenOptions once the subcommand is parsed;
// empty when a run_x is called without a command line.
struct GivenOptions {
  std::set<std::string> names;
  bool operator()(const std::string& flag) const { return names.count(flag) > 0; }
};
inline void RecordGivenOptions(CLI::App& app, GivenOptions& given) {
  app.parse_complete_callback([&app, &given]() {
    for (const CLI::Option* o : app.get_options())
      if (o->count() > 0)
        for (const std::string& name : o->get_lnames()) given.names.insert("--" + name);
  });
}

// A numeric value of `flag`: finite and `in_range`, else whvs::Error
// "FLAG: must be EXPECTED, got VALUE" (`in_range` is false for NaN by itself; the finite test
// also refuses +-inf where the range has an open end).
inline void CheckValue(const std::string& flag, double value, bool in_range, const std::string& expected) {
  WHVS_CHECK(std::isfinite(value) && in_range, flag, ": must be ", expected, ", got ", value);
}

// An option given together with options that make it do nothing. RefuseUnused: an error
// (the result would differ from what the user asked for); WarnUnused: a warning on stderr
// (the result is what was asked anyway, e.g. a --no-X of a method that never does X).
inline void RefuseUnused(const GivenOptions& given, const std::string& flag, bool unused, const std::string& why) {
  WHVS_CHECK(!unused || !given(flag), flag, ": ", why);
}
inline void WarnUnused(const GivenOptions& given, const std::string& flag, bool unused, const std::string& why) {
  if (unused && given(flag)) WHVS_LOG_WARN(flag, ": ", why, "; ignored");
}

// whvs synth
struct SynthCommand {
  std::string scene_file;     // --scene FILE (JSON), applied on top of the preset
  std::string preset = "default";
  SynthOptions options;       // its flags from SynthOptionTable (pipeline/synth_options.h)
  bool quiet = false;
  // Scene overrides from the command line (empty: the preset's or the scene file's value).
  std::optional<double> hs, tp, fp, baseline, image_scale;
  std::optional<long long> seed;
  std::optional<std::string> occlusion;
  std::optional<double> occlusion_ratio;
};
void setup_synth(CLI::App& app, SynthCommand& cmd);
int run_synth(SynthCommand& cmd);

// whvs calib
struct CalibCommand {
  std::string config_dir;
  int width = 0, height = 0;
  std::string image;          // read the size from an image instead
};
void setup_calib(CLI::App& app, CalibCommand& cmd);
int run_calib(const CalibCommand& cmd);

// whvs reconstruct
struct ReconstructCommand {
  ReconstructOptions options;
  bool quiet = false;
  GivenOptions given;         // method-specific options given with another method are refused or warned of
};
void setup_reconstruct(CLI::App& app, ReconstructCommand& cmd);
int run_reconstruct(ReconstructCommand& cmd);

// whvs eval
struct EvalCommand {
  EvaluateOptions options;
  QualityReportOptions quality;  // without --truth (its run: options.run)
  GivenOptions given;            // options of the other mode are refused
};
void setup_eval(CLI::App& app, EvalCommand& cmd);
int run_eval(const EvalCommand& cmd);

// whvs velocity
struct VelocityCommand {
  VelocityOptions options;    // its flags from VelocityOptionTable (pipeline/velocity_options.h)
  bool quiet = false;
  GivenOptions given;         // solver-, edge-, truth- and vtk-specific options without their mode are refused
};
void setup_velocity(CLI::App& app, VelocityCommand& cmd);
int run_velocity(VelocityCommand& cmd);
// whvs spectrum
struct SpectrumCommand {
  SpectrumOptions options;    // its flags from SpectrumOptionTable (pipeline/spectrum_options.h)
  bool quiet = false;
  GivenOptions given;         // --depth with --no-3d is refused
};
void setup_spectrum(CLI::App& app, SpectrumCommand& cmd);
int run_spectrum(SpectrumCommand& cmd);

// whvs report: the figure report of a run, made by the Python package (python -m whvs.report);
// every argument after "report" is passed on unchanged.
struct ReportCommand {
  std::vector<std::string> args;
};
void setup_report(CLI::App& app, ReportCommand& cmd);
int run_report(const ReportCommand& cmd);
// whvs train (WHVS-Net; needs the build with libtorch, WHVS_BUILD_MODEL). The options are a
// train::TrainOptions (train/trainer.h, which needs libtorch's headers), made by setup_train and
// held by a pointer that this header can declare without them (none in builds without libtorch).
struct TrainCommand {
  std::shared_ptr<train::TrainOptions> options;  // its flags from TrainOptionTable (train/train_options.h)
  std::string attention_eighth;  // --attention-eighth linear | exact (empty: TrainOptions' own)
  bool quiet = false;
};
void setup_train(CLI::App& app, TrainCommand& cmd);
int run_train(const TrainCommand& cmd);

// whvs study occlusion (paper Fig. 5): `study` holds the studies as subcommands.
struct StudyOcclusionCommand {
  OcclusionStudyOptions options;  // its flags from OcclusionStudyOptionTable (pipeline/occlusion_study_options.h)
  GivenOptions given;         // NN options with --no-nn, known-mask options with --nn-mask unknown, ...
};
// Adds `occlusion` (and later studies) to the `study` subcommand; returns the occlusion one.
CLI::App* setup_study(CLI::App& study, StudyOcclusionCommand& occlusion);
int run_study_occlusion(StudyOcclusionCommand& cmd);


// The work of one process of a command that may run under MPI: returns 0 when `body` returns;
// an error on one rank of an MPI run ends every rank (the others may be waiting in a
// collective), an error of a single process propagates as usual.
inline int RunOnEveryRank(ProcessGroup& group, const std::function<void()>& body) {
  try {
    body();
  } catch (const std::exception& e) {
    if (group.size() > 1) {
      std::fprintf(stderr, "whvs: error (rank %d of %d): %s\n", group.rank(), group.size(), e.what());
      std::fflush(stderr);
      group.Abort(1);
    }
    throw;
  }
  group.Finalize();
  return 0;
}

// " (N MPI ranks)" for a summary line of an MPI run, "" otherwise.
inline std::string MpiRanksNote(const ProcessGroup& group) {
  return group.size() > 1 ? " (" + std::to_string(group.size()) + " MPI ranks)" : "";
}

}  // namespace whvs::cli
