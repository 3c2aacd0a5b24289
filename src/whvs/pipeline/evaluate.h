// `whvs eval`: compares a reconstruction (OUT of `whvs reconstruct`) with the exact ground
// truth of a synthetic run (`whvs synth`): disparity metrics per frame (when the run wrote
// --write-disparity) and eta metrics over the ground-truth footprint (the run must be
// gridded like the truth: `whvs reconstruct --grid-like SYNTH/gt/eta.nc`), and the sea masks
// (when the run wrote --write-masks and the truth has gt/sea/: precision, recall, IoU of "sea"
// over the pixels the run judged).
// Writes RUN/eval.json and RUN/eval/ (colour error images of the first frame, MAE map).
// Every input is read and checked before anything is written; RUN/eval/ is written into a
// temporary folder that replaces it when complete, so a failing evaluation leaves RUN as it
// was. A size or shape mismatch is an error naming both files and both sizes.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>

namespace whvs {

struct EvaluateOptions {
  std::filesystem::path run;     // reconstruction folder (eta.nc, disparity/)
  // Synthetic run folder (scene.json, gt/). Optional for `whvs eval`: without it the command
  // writes the quality report of the run instead (pipeline/quality_report.h); RunEvaluate needs it.
  std::filesystem::path truth;
  double ring_width = 2.0;       // m, radial MAE rings about the grid centre
  void Check() const;
};

// Returns the metrics (also written to RUN/eval.json).
nlohmann::json RunEvaluate(const EvaluateOptions& options);

// One-line-per-metric text of the result.
std::string FormatEvaluation(const nlohmann::json& result);

}  // namespace whvs
