// `whvs eval RUN` without --truth: the quality of a reconstruction judged from the run itself
// (RUN/eta.nc and RUN/summary.json), for records that have no ground truth. Writes
// RUN/quality.json (atomically) and returns the same JSON.
//
// Per frame (a frame counts when its `status` is 1; frames without data are skipped):
//  - footprint coverage: the footprint is the set of cells with data in at least
//    footprint_fraction of the frames; coverage = the frame's cells with data inside it / its
//    size;
//  - std(eta) over the frame's cells with data, and its ratio to the median over the frames
//    (a frame outside stability_range is flagged: a plane jump, a burst of mismatches);
//  - temporal consistency: r = eta(t) - (eta(t - dt) + eta(t + dt)) / 2 over the cells with data
//    in the three frames (equally spaced in time, else skipped). For noise uncorrelated between
//    frames with standard deviation sigma, rms(r) = sigma sqrt(3/2), so rms(r) sqrt(2/3) is the
//    "temporal noise". A linear wave of angular frequency w adds to r the fraction
//    (1 - cos w dt) of its amplitude. The wave-corrected estimate combines r with the same
//    residual at lag 2 (r2 = eta(t) - (eta(t - 2 dt) + eta(t + 2 dt)) / 2, cells with data in all
//    five frames): sigma^2 = (16 <r^2> - <r2^2>) / 22.5, which cancels the wave's (w dt)^4 term;
//    what is left of a wave is the fraction (1 - cos^4(w dt / 2)) ~ (w dt)^2 / 2 of its
//    uncorrected contribution;
//  - photometric agreement: summary.json frames[i]["photometric"] copied (null when absent);
//  - left-right consistency: summary.json frames[i]["left_right"] copied (null on the frames the
//    check did not run on: `whvs reconstruct --left-right-every N` runs it on every Nth);
//  - uncertainty: the median of eta.nc's eta_std(time, y, x) (per-cell 1 sigma) over the
//    frame's cells with data (null when the file has no eta_std).
// Over the record: the medians of the above, and, for a record of at least
// min_dispersion_seconds and min_dispersion_frames in metres (not baseline units) with evenly
// spaced frames, the share of the (k, f) spectrum's energy on the linear dispersion shell
// (waves/spectrum3d.h; the shell_energy_fraction of `whvs spectrum`) and w_p dt from the
// shell's peak frequency. Otherwise quality.json says why it was not computed, and
// require_dispersion makes that an error.
//
// Bad input (no eta.nc, a damaged one, no summary.json, shapes that disagree) is a whvs::Error
// naming the file; nothing is written then.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace whvs {

struct QualityReportOptions {
  std::filesystem::path run;               // reconstruction folder (eta.nc, summary.json)
  double footprint_fraction = 0.5;         // a cell is in the footprint with data in >= this share of frames
  double stability_low = 0.75;             // std(eta) / median below this flags a frame
  double stability_high = 1.33;            // std(eta) / median above this flags a frame
  double min_dispersion_seconds = 60;      // record length the dispersion share needs, s
  int min_dispersion_frames = 64;          // and frames
  double depth = 0;                        // water depth of the dispersion shell, m; <= 0 = deep water
  bool require_dispersion = false;         // a record without the dispersion share is an error
  void Check() const;                      // throws whvs::Error naming the field
};

// The record the report reads, in memory (ReadQualityInput fills it from RUN).
struct QualityInput {
  std::string source;                      // eta.nc, for messages
  int nt = 0, ny = 0, nx = 0;
  std::vector<double> t, x, y;             // s, m (or baseline units), ascending
  std::vector<float> eta;                  // (t, y, x) row-major; NaN = no data
  std::vector<float> eta_std;              // (t, y, x) per-cell 1 sigma; empty = not in the file
  std::vector<int> status;                 // per frame: 1 = reconstructed
  std::string length_unit = "m";           // eta's units ("m", or "1" for baseline units)
  std::vector<nlohmann::json> photometric; // per frame: summary.json's object, or null
  std::vector<nlohmann::json> left_right;  // per frame: summary.json's "left_right", or null
};

// Reads RUN/eta.nc and RUN/summary.json; throws whvs::Error naming the file.
QualityInput ReadQualityInput(const std::filesystem::path& run);

// The report of a record (no files read or written).
nlohmann::json AssessQuality(const QualityInput& input, const QualityReportOptions& options);

// Check, ReadQualityInput, AssessQuality, then writes RUN/quality.json (temporary name, then
// rename) and returns its content.
nlohmann::json RunQualityReport(const QualityReportOptions& options);

// A few lines of the record's numbers.
std::string FormatQualityReport(const nlohmann::json& report);

}  // namespace whvs
