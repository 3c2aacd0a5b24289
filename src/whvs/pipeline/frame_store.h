// The on-disk state of a resumable `whvs reconstruct` run (OUT.partial/), the split of a
// record's frames across the processes of an MPI run, and the pieces that `whvs synth`'s
// resumable runs share with it (pipeline/synth_store.h): sealed records, progress files,
// the manifest comparison, the clean-up of a killed run's temporary files.
//
// OUT.partial/
//   manifest.json    what the run is: software version, every option that changes the
//                    result, the input frames (paths and sizes) and the content hashes of the
//                    calibration files, masks and --grid-like file. A restart resumes only
//                    when its manifest is equal; otherwise it refuses (or starts afresh with
//                    --overwrite / --restart).
//   setup.json       everything computed before the frame loop, exact (doubles as their bit
//                    patterns): self-calibrated extrinsics, the disparity search range, the
//                    calibration pass's planes, the mean plane and plane mode, the grid. A
//                    resumed run or another MPI rank uses it instead of recomputing, so it
//                    uses bit-for-bit the same plane and grid.
//   frames/NNNNNN.rec one record per finished frame (FrameRecord): report, stage times and
//                    eta on the grid, with a length and FNV-1a 64 checksum, written to a
//                    temporary name and renamed (a record is whole or absent; a truncated or
//                    damaged one is detected and the frame recomputed).
//   pass/NNNNNN.rec  the calibration pass, one record per pass frame (its plane, every 16th
//                    point), written by the rank whose block holds the frame, read by rank 0.
//   progress/rank_NNNN.json  per rank: its frames, done, rate, ETA (updated every frame).
// When every frame has a record, rank 0 assembles eta.nc, planes.txt and summary.json from
// the records, renames OUT.partial to OUT and removes the records.
#pragma once

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "whvs/core/hash.h"  // Fnv1a64, HashFile
#include "whvs/core/progress.h"
#include "whvs/geometry/plane.h"
#include "whvs/stereo/disparity_check.h"
#include "whvs/stereo/left_right_check.h"

namespace whvs {

// The frames one rank reconstructs: the contiguous block [begin, end) of the record's
// positions 0..n-1 (block sizes differ by at most one, lower ranks get the larger ones), and
// the frames it may read, [read_begin, read_end) = the block widened by `halo` frames on each
// side (clipped to the record): temporal methods (WHVS-Net's fusion of t-1, t, t+1) read
// their neighbours' images from there; SGBM uses halo 0 worth of them. A rank's block may be
// empty when there are more ranks than frames.
struct FrameBlock {
  int begin = 0, end = 0;
  int read_begin = 0, read_end = 0;
  int size() const { return end - begin; }
};
FrameBlock SplitFrames(int nframes, int rank, int ranks, int halo = 1);

// The share of the reconstruction region's pixels that each cue of the sea mask removed (a
// pixel counts for the first cue, in this order, that removes it), and the share kept as sea.
// off_sea counts triangulated points (x stride^2) that stood off the sea plane.
struct SeaMaskShares {
  double user = 0;      // the user's masks (--mask0, --mask1) and pixels outside the raw image
  double range = 0;     // beyond the resolved range (--max-height-error, the horizon)
  double still = 0;     // still pixels (the automatic mask's motion cue)
  double off_sea = 0;   // blocks / points off the sea plane
  double kept = 0;      // the rest: pixels that may give points
};

// What a reconstructed (or failed) frame reports: summary.json's "frames", one line of
// `whvs reconstruct`'s summary.
struct FrameReport {
  int index = 0;
  double time = 0;
  bool ok = false;
  std::string error;                    // why the frame failed
  Plane plane;                          // fitted plane (cam0 frame)
  double plane_rms = 0, inlier_fraction = 0;
  size_t points = 0;                    // after filters and outlier removal
  size_t off_plane_points = 0;          // dropped as not sea: off the sea plane (geometry/sea_mask.h KeepSeaPoints)
  double valid_grid_fraction = 0;       // finite cells / all cells
  double eta_std = 0;                   // over valid cells
  SeaMaskShares sea_mask;
  DisparityCheckSummary check;          // the photometric check of the frame's disparity map
  bool left_right_checked = false;      // the left-right check ran on this frame (--left-right-every)
  LeftRightSummary left_right;          // its summary (stereo/left_right_check.h)
};

// The frames' shares averaged over those reconstructed (ok).
SeaMaskShares MeanSeaMask(const std::vector<FrameReport>& frames);

// Why a frame failed (FrameRecord::failure; eta.nc variable `failure`).
enum class FrameFailure : uint8_t {
  kNone = 0,
  kUnreadableImage = 1,   // missing, empty or corrupt image file
  kMissingPartner = 2,    // the other camera has no image of this frame
  kDisparity = 3,         // disparity / sparse matching failed
  kTriangulation = 4,     // triangulation or outlier removal failed (e.g. no points)
  kPlaneFit = 5,          // the sea plane could not be fitted
  kNoGridPoints = 6,      // no grid cell received a point
  kOther = 7,
  kImageSize = 8,         // an image of another size than the calibration's
  kLast = kImageSize,
};
const char* FrameFailureName(FrameFailure f);  // e.g. "unreadable_image"
// The CF flag_meanings string of codes 0..kLast.
std::string FrameFailureMeanings();

struct FrameRecord {
  int position = 0;          // 0-based position in the selected sequence
  FrameReport report;
  FrameFailure failure = FrameFailure::kNone;
  double t_rectify = 0, t_disparity = 0, t_triangulate = 0, t_plane = 0, t_grid = 0;  // s
  double t_left_right = 0;   // s, the left-right check
  std::vector<float> eta;    // ny * nx, row-major, NaN = no value
  std::vector<float> eta_std;  // ny * nx, 1-sigma uncertainty of eta (m), or empty (a failed frame)
};

// Writes the record atomically (temporary name, fsync, rename).
void WriteFrameRecord(const std::filesystem::path& path, const FrameRecord& record);
// Reads a record; nullopt (and *why) when it is missing, truncated, damaged (checksum), of
// another frame or of another grid size (expected_cells = kAnyCellCount: any size).
constexpr size_t kAnyCellCount = ~size_t(0);
std::optional<FrameRecord> ReadFrameRecord(const std::filesystem::path& path, int expected_position,
                                           size_t expected_cells, std::string* why = nullptr);
std::filesystem::path FrameRecordPath(const std::filesystem::path& partial, int position);

// ---- sealed records -------------------------------------------------------------------------
// A record file: an 8-byte magic, the fields (RecordWriter::Put, native byte order), then the
// total length and the FNV-1a 64 checksum of everything before it (Seal). A record is written
// whole or not at all (WriteFileDurably) and read back only when its length and checksum match
// (OpenSealedRecord), so a truncated or damaged record is detected, never half-used.
class RecordWriter {
 public:
  explicit RecordWriter(const char (&magic)[8]) { buf_.append(magic, sizeof(magic)); }
  template <class T>
  void Put(const T& v) {
    buf_.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void PutString(const std::string& s) {
    Put<uint64_t>(s.size());
    buf_.append(s);
  }
  void PutFloats(const std::vector<float>& v) {  // the count, then the values
    Put<uint64_t>(v.size());
    buf_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float));
  }
  // Appends the trailer (length, checksum) and returns the record's bytes.
  const std::string& Seal();

 private:
  std::string buf_;
};

// Reads the fields of a record's bytes in [0, end) in the order RecordWriter put them; every
// Get returns false (and reads nothing) past the end.
class RecordReader {
 public:
  RecordReader(const std::string& bytes, size_t end) : buf_(bytes), end_(end) {}
  template <class T>
  bool Get(T* v) {
    if (pos_ + sizeof(T) > end_) return false;
    std::memcpy(v, buf_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool GetString(std::string* s);
  // The count and the values; false when the count is not `expected` or runs past the end.
  bool GetFloats(std::vector<float>* v, size_t expected);
  bool Skip(size_t n);
  size_t pos() const { return pos_; }

 private:
  const std::string& buf_;
  size_t end_, pos_ = 0;
};

// Writes `bytes` to `path` atomically: a temporary name, fsync, rename.
void WriteFileDurably(const std::filesystem::path& path, const std::string& bytes);
// The bytes of a sealed record of `magic`; nullopt (and *why, naming the file) when it is
// missing, of another kind, truncated or damaged. The trailer's 16 bytes stay at the end.
std::optional<std::string> OpenSealedRecord(const std::filesystem::path& path, const char (&magic)[8],
                                            std::string* why = nullptr);
constexpr size_t kSealSize = 2 * sizeof(uint64_t);  // the trailer: length, checksum

// ---- the run folder ------------------------------------------------------------------------
// Records OUT.partial/frames/*.rec present (whole or not).
size_t CountRecords(const std::filesystem::path& partial);
// Removes the temporary files a killed run left anywhere under `folder`: "NAME.tmp.PID"
// (core/fs.h) and the image writer's "NAME.tmpPID.png" (io/image.h).
void RemoveTemporaryFiles(const std::filesystem::path& folder);
// How the manifest.json in `partial` differs from `manifest` ("" = the same; "no
// manifest.json", "a damaged manifest.json", or the first differing key, FirstDifference).
std::string ManifestDifference(const std::filesystem::path& partial, const nlohmann::json& manifest);

// One rank's progress/rank_NNNN.json in OUT.partial: its block, done, resumed, computed, rate,
// ETA (Write after every frame).
class ProgressFile {
 public:
  ProgressFile(const std::filesystem::path& partial, int rank, int ranks, const FrameBlock& block,
               const Progress& progress);
  void Write(long computed, long resumed, bool finished) const;
  static std::filesystem::path PathFor(const std::filesystem::path& partial, int rank);

 private:
  int rank_, ranks_;
  FrameBlock block_;
  const Progress& progress_;
  std::filesystem::path path_;
};

// The hidden test hook --stop-after-frames N of the resumable commands: once `computed` >= N > 0
// frames are finished, the process dies as a killed job does (SIGKILL, nothing cleaned up).
void StopAfterFramesHook(long stop_after_frames, long computed);

// Exact doubles in JSON: the bit pattern as 16 hex digits.
nlohmann::json ExactDouble(double v);
double FromExactDouble(const nlohmann::json& j);

// The first key path where two JSON documents differ ("" when equal), e.g.
// "options.disparity.block_size: 13 vs 11".
std::string FirstDifference(const nlohmann::json& a, const nlohmann::json& b, const std::string& prefix = "");

}  // namespace whvs
