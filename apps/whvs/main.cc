// whvs: Wave Hydrodynamics Visual Sensing, the command line.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>

#include "commands.h"
#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/core/interrupt.h"
#include "whvs/core/memory.h"
#include "whvs/core/version.h"

namespace {

// What Ctrl-C (or SIGTERM) says for a command writing the output folder `out`; a resumable
// command keeps its finished frames (`afresh`: how to discard them instead).
void SayWhatAnInterruptLeaves(const std::filesystem::path& out, bool resumable,
                              const char* afresh = "--restart discards them") {
  if (out.empty()) return;
  const std::string partial = whvs::PartialFolderFor(out).string();
  if (resumable) {
    whvs::ExitOnInterrupt(partial + " keeps the frames finished so far: run the same command again to continue "
                          "(" + afresh + ")");
  } else {
    whvs::ExitOnInterrupt("nothing was written to " + whvs::NormalizePath(out).string() + " (an earlier output there is "
                          "unchanged; the incomplete " + partial + " is removed by the next run)");
  }
}

// Prints the error and exits with code 1 at once. The exit handlers are skipped on purpose:
// after a failed write (a full disk) HDF5 keeps the file it could not flush open, and its
// exit handler then crashes trying again; every output of WHVS is already whole or discarded.
[[noreturn]] void ExitAfterError(const char* what) {
  std::fprintf(stderr, "whvs: error: %s\n", what);
  std::fflush(nullptr);
  std::_Exit(1);
}

}  // namespace

int main(int argc, char** argv) {
  whvs::TuneAllocatorForLargeBuffers();
  CLI::App app{"whvs: ocean waves from stereo cameras (surface, spectra, velocities)", "whvs"};
  app.set_version_flag("--version", std::string("whvs ") + WHVS_VERSION);
  app.require_subcommand(1);
  whvs::cli::SynthCommand synth;
  whvs::cli::CalibCommand calib;
  CLI::App* synth_app = app.add_subcommand("synth", "render a synthetic stereo sea with exact ground truth");
  whvs::cli::setup_synth(*synth_app, synth);
  CLI::App* calib_app = app.add_subcommand("calib", "read a WASS calibration folder and print the rig");
  whvs::cli::setup_calib(*calib_app, calib);
  whvs::cli::ReconstructCommand reconstruct;
  CLI::App* reconstruct_app =
      app.add_subcommand("reconstruct", "stereo images -> eta(X, Y, t) NetCDF (classical pipeline: SGBM, BM)");
  whvs::cli::setup_reconstruct(*reconstruct_app, reconstruct);
  whvs::cli::EvalCommand eval;
  CLI::App* eval_app = app.add_subcommand("eval", "judge a reconstruction: against synthetic ground truth (--truth), or without it (quality.json)");
  whvs::cli::setup_eval(*eval_app, eval);
  whvs::cli::VelocityCommand velocity;
  CLI::App* velocity_app =
      app.add_subcommand("velocity", "eta(X, Y, t) -> surface and subsurface velocities (WHVS-Net Eqs. 1-5)");
  whvs::cli::setup_velocity(*velocity_app, velocity);
  whvs::cli::SpectrumCommand spectrum;
  CLI::App* spectrum_app =
      app.add_subcommand("spectrum", "wave spectra of eta(X, Y, t): PSD, Hs, fp, tail, S(theta, f); --reference compares");
  whvs::cli::setup_spectrum(*spectrum_app, spectrum);
  whvs::cli::ReportCommand report;
  CLI::App* report_app =
      app.add_subcommand("report", "the paper's figures (PNG) and index.html of a run (python -m whvs.report; report --help)");
  whvs::cli::setup_report(*report_app, report);
  whvs::cli::TrainCommand train;
  CLI::App* train_app = app.add_subcommand("train", "train WHVS-Net on synthetic stereo crops (checkpoints, --resume)");
  whvs::cli::setup_train(*train_app, train);
  whvs::cli::StudyOcclusionCommand study_occlusion;
  CLI::App* study_app = app.add_subcommand("study", "robustness studies on synthetic seas (occlusion: paper Fig. 5)");
  CLI::App* study_occlusion_app = whvs::cli::setup_study(*study_app, study_occlusion);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    std::fprintf(stderr, "whvs: error: %s\nRun with --help for more information.\n", e.what());
    return 1;
  } catch (const std::exception& e) {  // a value an option's setter refused (whvs::Error)
    std::fprintf(stderr, "whvs: error: %s\n", e.what());
    return 1;
  }
  try {
    if (*synth_app) SayWhatAnInterruptLeaves(synth.options.out, true, "remove it to start afresh");
    if (*reconstruct_app) SayWhatAnInterruptLeaves(reconstruct.options.out, true);
    if (*velocity_app) SayWhatAnInterruptLeaves(velocity.options.out, false);
    if (*spectrum_app) SayWhatAnInterruptLeaves(spectrum.options.out, false);
    if (*study_occlusion_app) SayWhatAnInterruptLeaves(study_occlusion.options.out, false);
    if (*synth_app) return whvs::cli::run_synth(synth);
    if (*calib_app) return whvs::cli::run_calib(calib);
    if (*reconstruct_app) return whvs::cli::run_reconstruct(reconstruct);
    if (*eval_app) return whvs::cli::run_eval(eval);
    if (*velocity_app) return whvs::cli::run_velocity(velocity);
    if (*spectrum_app) return whvs::cli::run_spectrum(spectrum);
    if (*report_app) return whvs::cli::run_report(report);
    if (*train_app) return whvs::cli::run_train(train);
    if (*study_occlusion_app) return whvs::cli::run_study_occlusion(study_occlusion);
  } catch (const std::exception& e) {
    ExitAfterError(e.what());
  }
  return 1;
}
