// The disparity methods of this build: each one's name, how the pipeline drives its search,
// its estimator, what a run's result depends on beyond its options, and the table of the
// options it uses (core/options.h). sgbm and bm are always registered, whvs (WHVS-Net) in a
// build with libtorch. The command line (`whvs reconstruct --method`, its --help groups and
// the refusal of another method's options), the Python keywords and the run records all come
// from here.
#pragma once

#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "whvs/core/options.h"
#include "whvs/stereo/disparity_estimator.h"

namespace whvs {

// How the pipeline searches with a method.
enum class DisparitySearch {
  // sgbm, bm: the pipeline searches a residual range about the frame's sea-plane disparity
  // (plane prior, stereo/plane_prior.h) or, without the prior, a full range in every pixel.
  kDense,
  // whvs: the method searches whole rows itself; the pipeline gives it the frame's sea-plane
  // disparity through SetDisparityGuess and only a sparse-match range.
  kGuided,
};

struct DisparityMethod {
  std::string name;            // DisparityOptions.method, --method
  std::string title;           // display name ("SGBM", "WHVS-Net"): --help groups, messages
  std::string help;            // one line: what the method is
  DisparitySearch search = DisparitySearch::kDense;
  // The factor that calibrates the photometric uncertainty model (stereo/disparity_check.h)
  // for this method's errors: the rms of (error / eta_std) is 1 over the calibration records
  // (docs/methods.md, "Uncertainty of eta").
  double uncertainty_scale = 4.2;
  // The estimator (DisparityEstimator::Create checks the options first).
  std::function<std::unique_ptr<DisparityEstimator>(const DisparityOptions&)> create;
  // Checks the method's own options (DisparityOptions::Check calls it for the chosen method).
  std::function<void(const DisparityOptions&)> check;
  // What a run's result depends on beyond the options: whvs {"model_fnv1a64": the FNV-1a 64
  // hash of the resolved weights file (hex), "precision": fp32 or bf16 as resolved on this
  // machine}; sgbm, bm: {}. Throws when whvs has no weights file.
  std::function<nlohmann::json(const DisparityOptions&)> run_identity;
  // The options with the files the method reads made explicit (WHVS-Net: the weights path as
  // resolved from --model, $WHVS_MODEL or the shipped file); throws naming a missing file.
  // sgbm, bm: the options as they are.
  std::function<DisparityOptions(const DisparityOptions&)> resolve = [](const DisparityOptions& o) { return o; };
  // The options the method uses (keys as the Python keywords: "block_size", "bm_prefilter",
  // "model"); the common ones (DisparityCommonOptionTable) are not repeated here.
  OptionTable<DisparityOptions> options;
};

// The method called `name`; unknown: whvs::Error listing this build's methods.
const DisparityMethod& FindDisparityMethod(const std::string& name);
// This build's methods in the order of --help: sgbm, bm (, whvs).
std::vector<std::string> DisparityMethodNames();
bool HasDisparityMethod(const std::string& name);
// The methods whose table holds the option `key` (empty for the common options).
std::vector<std::string> DisparityMethodsUsing(const std::string& key);

// The options every method has: method, min_disparity, num_disparities (roi, extrinsics and
// threads are set by the pipeline, not options).
const OptionTable<DisparityOptions>& DisparityCommonOptionTable();
// The common options, then every method's options, each key once, in the --help group of the
// methods that use it ("WHVS-Net (--method whvs)", "SGBM/BM (--method sgbm or bm)").
const OptionTable<DisparityOptions>& DisparityOptionTable();

}  // namespace whvs
