// Stereo image sequences on disk, in the layouts our users have:
//  - WASS: DIR/input/cam0/<seq>_<timestamp>_<cam>.tif (and cam1), DIR/config/; timestamps
//    give the time axis (unit: see "Timestamps" below; WASS's own documentation shows both
//    millisecond and microsecond counters in its 13-digit field);
//  - plain: DIR/cam0/*.{png,tif,tiff,jpg}, DIR/cam1/..., DIR/config/ (frame index order by
//    name; time = index / fps).
//
// Layout detection: DIR/input/cam0 and DIR/input/cam1 -> "wass"; otherwise DIR/cam0 and
// DIR/cam1 -> "plain". Images are the regular files with extension .png, .tif, .tiff, .jpg or
// .jpeg (any case); hidden files ("._x.tif", ".DS_Store") and other files are ignored. All
// images of one camera folder must have the same extension. Empty (0-byte) images are errors.
//
// WASS naming: <frame number>_<timestamp>_<camera number>.<ext>, all three fields decimal
// digits (WASS documents 6, 13 and 2 digits: "000001_0000000083342_01.tif"; camera 01 in cam0,
// 02 in cam1). Frames are paired by frame number; times are cam0's timestamps relative to the
// first returned frame; the two cameras' timestamps of a pair must agree within
// SequenceOptions::max_skew. A WASS-layout folder whose names do not carry this pattern (e.g.
// "input/cam0/000001.tif", as written by WASS's own video-sync helpers) is paired like the plain
// layout and timed by fps.
//
// Timestamps (SequenceOptions::timestamp_unit = "auto"): WASS writes the field without a unit.
// Its "Getting started" sample (W07) steps by ~83342 per frame (a 12 Hz rig in microseconds),
// its WASSfast tutorial steps by ~200 per frame (5 Hz in milliseconds), and camera drivers
// commonly write Unix epoch milliseconds (13 digits) or microseconds (16 digits). "auto"
// therefore decides, in order:
//   1. 16 or more digits -> microseconds;
//   2. 13 digits with a non-zero leading digit (an epoch value >= 1e12) -> milliseconds;
//   3. otherwise (zero-padded relative counters): with fps > 0 the unit whose median frame
//      interval is closest to 1/fps; without fps the unit whose median frame interval lies in
//      [5 ms, 10 s] (ms is tried first); if neither or both do, milliseconds with a warning.
// Give "ms" or "us" to skip the guess. The unit found is recorded in StereoSequence.
//
// Plain pairing: if cam0 and cam1 hold exactly the same base names (stem, extension ignored)
// the frames pair by name; if they share no base name the frames pair by position in natural
// order (numeric-aware: "img2" < "img10", "000009" < "000010") and the counts must match; a
// partial overlap of names is an error listing the first unmatched names.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace whvs {

struct StereoFrame {
  int index = 0;                      // 0-based position in the sequence
  std::filesystem::path cam0, cam1;   // image files (one empty: missing partner, keep_unpaired)
  double time = 0;                    // s since the first frame
  bool has_timestamp = false;         // time came from the file names
  int source_index = 0;               // 0-based position among all paired frames on disk
                                      // (before first/step/count)
  long long frame_number = -1;        // WASS frame (sequence) number; -1 without WASS names
};

struct StereoSequence {
  std::filesystem::path root;         // the folder given by the user
  std::filesystem::path config_dir;   // calibration folder
  std::string layout;                 // "wass" or "plain"
  std::vector<StereoFrame> frames;
  std::string timestamp_unit;         // "ms" or "us" when times came from names, else ""
  double max_camera_skew = 0;         // s, largest |t_cam0 - t_cam1| over all paired frames
                                      // (0 without timestamps)
};

struct SequenceOptions {
  double fps = 0;                     // used when the names carry no timestamps (0: 1 Hz, warned)
  int first = 0;                      // first frame index to use
  int count = -1;                     // number of frames (-1: all)
  int step = 1;                       // take every step-th frame
  std::filesystem::path config_dir;   // override (default: ROOT/config)
  std::string timestamp_unit = "auto";  // WASS names: "auto", "ms" or "us" (see above)
  double max_skew = 0.005;            // s, largest allowed cam0/cam1 timestamp difference of a
                                      // pair (negative: not checked)
  // A frame whose partner image is missing (a camera dropped it: paired by WASS frame number
  // or by identical names, some names in one camera only): false = an error listing them;
  // true = kept as a frame with that camera's path empty (time from the camera that has it;
  // `whvs reconstruct` writes it as a NaN frame, failure "missing_partner"). Pairing by
  // position cannot tell which frame is missing: different counts stay an error.
  bool keep_unpaired = false;
  void Check() const;
};

// Finds the layout and pairs the frames. Errors (whvs::Error, naming the folder or file):
// no cam0/cam1 folder, no images, different frame counts or unmatched timestamps between
// cameras (the message lists the first unmatched names), mixed image extensions.
// Also: a missing root, a config_dir override that does not exist, duplicate or decreasing
// WASS frame numbers/timestamps, a first frame beyond the end, bad options.
// ROOT/config need not exist (config_dir is set to it anyway; calibration readers report it).
// first/step/count select source frames first, first+step, ...; frame.index is renumbered
// from 0 and frame.time is relative to the first selected frame.
StereoSequence OpenStereoSequence(const std::filesystem::path& root, const SequenceOptions& options);

// Natural (numeric-aware) ordering of file names: runs of digits compare by value ("img2" <
// "img10"; equal values: fewer leading zeros first), other characters compare
// case-insensitively, ties broken by plain string comparison.
bool NaturalLess(const std::string& a, const std::string& b);

}  // namespace whvs
