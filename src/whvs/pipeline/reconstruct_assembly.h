// The assembly stage of `whvs reconstruct` (pipeline/reconstruct.h), rank 0 once every rank
// is done: the frame records -> eta.nc (through the eta writer of waves/eta_volume.h),
// planes.txt and summary.json in OUT.partial, then OUT.partial -> OUT.
#pragma once

#include <chrono>

#include "whvs/pipeline/reconstruct.h"
#include "whvs/pipeline/reconstruct_setup.h"

namespace whvs {

// What assembly reads besides the records.
struct AssemblyInputs {
  const ReconstructOptions& options;
  const ReconstructInputs& inputs;
  const StereoRig& rig;               // with the extrinsics used
  const RunFolder& run;
  const ReconstructSetup& setup;
  const cv::Rect& region;             // the reconstruction region (rectified left image)
  int ranks = 1;
  std::chrono::steady_clock::time_point started;  // the run's start (summary seconds)
};

// Fills summary.frames and the mean stage seconds; throws when no frame was reconstructed
// (and removes the partial folder, since continuing it would give the same).
void AssembleOutputs(const AssemblyInputs& a, ReconstructSummary* summary);
// OUT.partial -> OUT (an existing OUT only with --overwrite, checked by Check()); the run's
// bookkeeping (records, manifest, setup) goes.
void PublishOutputs(const std::filesystem::path& partial, const std::filesystem::path& out);

}  // namespace whvs
