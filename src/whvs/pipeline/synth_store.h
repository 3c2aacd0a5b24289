// The on-disk state of a resumable `whvs synth` run (pipeline/synth_sequence.h), laid out like
// `whvs reconstruct`'s (pipeline/frame_store.h):
//
// OUT.partial/
//   manifest.json        what the run is: software version, every option that changes the
//                        output (frames, fps, t0, images, rectified, ground_truth, velocity,
//                        preview, truth_band) and the resolved scene. A rerun resumes only when
//                        its manifest is equal; otherwise it refuses (--overwrite discards the
//                        folder and starts afresh).
//   setup.json           the exposure of every frame (auto exposure: fixed by frame 0's cam0
//                        image), exact, so that every rank and every resumed run renders with
//                        bit-for-bit the same exposure.
//   frames/NNNNNN.rec    one sealed record per finished frame (SynthFrameRecord: eta on the grid,
//                        the velocity truth, the region statistics), written under a temporary
//                        name and renamed once the frame's images, disparity and masks are on
//                        disk: a frame with a whole record is done, any other is rendered again.
//   progress/rank_NNNN.json  per rank: its frames, done, resumed, rate, ETA.
// When every frame has a record, rank 0 writes gt/eta.nc, gt/velocity.nc, gt/spectrum.json and
// run.json from the records, renames OUT.partial to OUT and removes the records, the manifest,
// setup.json and progress/.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "whvs/pipeline/synth_sequence.h"

namespace whvs {

// What the records of a run hold (they are read back only when they match it).
struct SynthRecordShape {
  size_t cells = 0;       // grid points, ny * nx
  size_t levels = 0;      // depth levels of the velocity truth (scene.velocity_depths)
  bool eta = false;       // ground truth: eta on the grid
  bool velocity = false;  // the velocity truth (ground truth and velocity)
};

// Everything the assembly of OUT needs from one frame.
struct SynthFrameRecord {
  int position = 0;                      // frame index, 0-based
  double time = 0;                       // s from t0 (the NetCDF time)
  double sea_fraction = 0;               // region pixels of cam0 whose first hit is the sea (images)
  double valid_fraction = 0;             // region pixels with a valid GT disparity (images, ground truth)
  double disparity_min = 1e300;          // over the valid region pixels, px (none: 1e300 and -1e300)
  double disparity_max = -1e300;
  std::vector<float> eta;                // cells: eta on the grid, m (shape.eta)
  std::vector<float> u, v, w;            // levels * cells, level-major: the velocity truth, m s-1
  std::vector<float> eta_truth;          // cells: the truth band's eta at the surface, m
  std::vector<float> u_s, v_s, w_s;      // cells: the truth's velocity at z = eta, m s-1
};

// Writes the record atomically (temporary name, fsync, rename). Throws whvs::Error naming the
// file when it cannot be written, or when its arrays do not have the sizes of `shape`.
void WriteSynthFrameRecord(const std::filesystem::path& path, const SynthFrameRecord& record,
                           const SynthRecordShape& shape);
// Reads a record; nullopt (and *why, naming the file) when it is missing, truncated, damaged
// (checksum), of another frame or of another shape.
std::optional<SynthFrameRecord> ReadSynthFrameRecord(const std::filesystem::path& path, int expected_position,
                                                     const SynthRecordShape& shape, std::string* why = nullptr);

// manifest.json of a run with these options (the scene resolved, o.scene).
nlohmann::json SynthManifest(const SynthOptions& o);

// setup.json: the exposure every frame is rendered with (exact and, for the reader, in decimal).
void WriteSynthSetup(const std::filesystem::path& partial, double exposure);
// The exposure of setup.json; nullopt when the file is missing, damaged or edited (its exact
// and decimal values disagree): the run then fixes it again from frame 0.
std::optional<double> ReadSynthExposure(const std::filesystem::path& partial);

}  // namespace whvs
