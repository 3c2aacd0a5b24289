// The options of `whvs reconstruct`, one declaration each (core/options.h): the command-line
// flags (apps/whvs/reconstruct_command.cc), the keywords of the Python whvs.reconstruct
// (python/src/bindings.cc) and the run records (the resume manifest, summary.json) all come
// from ReconstructOptionTable.
//
// Keys are the Python keywords ("plane" for plane_mode, "mask0" for mask, "grid" for the grid
// extents, "region" for the triangulation region, the disparity options without a prefix as
// in stereo/disparity_method.h) and otherwise the field's name, prefixed by its struct where
// the name alone is not clear ("plane_fit_seed", "self_calibration_ratio", "gridding_radius").
// Lists: region U0 V0 U1 V1 (px of the rectified reference image), grid X_MIN X_MAX Y_MIN Y_MAX,
// fixed_plane nx ny nz d (empty = fitted).
// Not in the table: the fields the pipeline sets itself (sequence.keep_unpaired from
// fail_on_bad_frame, self_calibration.baseline from baseline, disparity.threads from threads,
// disparity.roi and disparity.extrinsics from the geometry).
// Not recorded (they cannot change what a run writes): out, overwrite, restart,
// stop_after_frames, threads.
#pragma once

#include <nlohmann/json.hpp>

#include "whvs/core/options.h"
#include "whvs/pipeline/reconstruct.h"

namespace whvs {

const OptionTable<ReconstructOptions>& ReconstructOptionTable();

// What a run's outputs depend on besides its inputs' content: OptionsJson of the table, and
// under "disparity_identity" the chosen method's DisparityMethod::run_identity (WHVS-Net: the
// weights' hash and the resolved precision; throws when the weights file is missing).
nlohmann::json ReconstructSettingsJson(const ReconstructOptions& o);

}  // namespace whvs
