#include "whvs/pipeline/reconstruct_assembly.h"

#include <cmath>
#include <limits>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "whvs/camera/wass_calibration.h"
#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/core/logging.h"
#include "whvs/core/version.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/pipeline/wass_compat.h"
#include "whvs/waves/eta_volume.h"

namespace whvs {
namespace fs = std::filesystem;

namespace {

// Frames found recorded by an earlier run, over all ranks (their progress files).
long ResumedFrames(const fs::path& partial, int ranks) {
  long resumed = 0;
  for (int r = 0; r < ranks; ++r) {
    char name[32];
    std::snprintf(name, sizeof(name), "rank_%04d.json", r);
    std::error_code ec;
    if (fs::is_regular_file(partial / "progress" / name, ec))
      resumed += ReadJson(partial / "progress" / name).value("resumed", 0L);
  }
  return resumed;
}

// eta's 1-sigma uncertainty (CF ancillary variable of eta).
void DefineEtaStd(NetcdfWriter& nc, const std::string& unit, const ReconstructOptions& options) {
  nc.AddVariable("eta_std", NcType::kFloat, {"time", "y", "x"});
  nc.SetFillValue("eta_std", std::numeric_limits<float>::quiet_NaN());
  nc.SetAttribute("eta_std", "units", unit);
  nc.SetAttribute("eta_std", "long_name", "1-sigma uncertainty of eta from the stereo matching");
  nc.SetAttribute("eta_std", "standard_name", "sea_surface_height_above_mean_sea_level standard_error");
  nc.SetAttribute("eta_std", "comment",
                  "each disparity's uncertainty (photometric check of the map) through the rig's geometry, averaged "
                  "over the cell's points with their correlation; the error of the sea plane itself is not included");
  nc.SetAttribute("eta_std", "calibration_scale", ResolvedCheckOptions(options).scale);
  nc.SetAttribute("eta", "ancillary_variables", "eta_std");
}

void DefineFrameVariables(NetcdfWriter& nc, const std::string& length_unit) {
  nc.AddVariable("valid_fraction", NcType::kFloat, {"time"});
  nc.SetAttribute("valid_fraction", "long_name", "fraction of grid cells with a value");
  nc.SetAttribute("valid_fraction", "units", "1");
  nc.AddVariable("plane", NcType::kDouble, {"time", "plane_coefficient"});
  nc.SetAttribute("plane", "long_name", "sea plane nx, ny, nz, d (n . x + d = 0) in cam0 coordinates");
  nc.SetAttribute("plane", "units", "1");
  nc.SetAttribute("plane", "comment", "nx, ny, nz: unit normal (dimensionless); d: in the length unit of x and y (" +
                                          length_unit + ")");
  nc.AddVariable("status", NcType::kUByte, {"time"});
  nc.SetAttribute("status", "long_name", "1 = reconstructed, 0 = failed frame (NaN), see summary.json");
  nc.SetAttribute("status", "units", "1");
  nc.AddVariable("failure", NcType::kUByte, {"time"});
  nc.SetAttribute("failure", "long_name", "why a frame failed (0 = it did not); the reason text is in summary.json");
  std::vector<double> codes;
  for (int k = 0; k <= int(FrameFailure::kLast); ++k) codes.push_back(k);
  nc.SetAttribute("failure", "flag_values", codes);
  nc.SetAttribute("failure", "flag_meanings", FrameFailureMeanings());
  nc.SetAttribute("failure", "units", "1");
}

void DefineGlobalAttributes(NetcdfWriter& nc, const AssemblyInputs& a, const ReconstructSummary& summary) {
  const DisparityOptions& d = a.setup.disparity;
  nc.SetAttribute("", "Conventions", "CF-1.8");
  nc.SetAttribute("", "title", "WHVS stereo reconstruction of the sea surface");
  nc.SetAttribute("", "source", std::string("whvs ") + WHVS_VERSION + " reconstruct");
  nc.SetAttribute("", "method", summary.method);
  nc.SetAttribute("", "plane_mode", a.setup.mode);
  nc.SetAttribute("", "baseline", a.rig.Baseline());
  nc.SetAttribute("", "length_unit", summary.length_unit);
  nc.SetAttribute("", "extrinsics", summary.self_calibrated ? "self-calibrated" : "given");
  nc.SetAttribute("", "input", fs::absolute(a.options.input).string());
  nc.SetAttribute("", "gridding", a.options.gridding.interpolator);
  nc.SetAttribute("", "sea_frame", "Z up along the plane normal, Z = 0 on the mean plane, origin below cam0, "
                                   "X along cam0's view");
  nc.SetAttribute("", "disparity_search", a.setup.plane_prior
                                              ? "residual about the per-frame sea-plane disparity (plane prior)"
                                              : "full range in every pixel");
  nc.SetAttribute("", "disparity_range",
                  std::vector<double>{double(d.min_disparity), double(d.min_disparity + d.num_disparities)});
}

// eta.nc defined and its axes written; the frames follow.
void StartEtaFile(NetcdfWriter& nc, const AssemblyInputs& a, const ReconstructSummary& summary) {
  const GridSpec& grid = a.setup.grid;
  const std::string unit = summary.length_unit == "m" ? "m" : "1";
  DefineEtaDimensions(nc, size_t(grid.ny), size_t(grid.nx));
  nc.AddDimension("plane_coefficient", 4);
  DefineEtaCoordinates(nc, unit);
  DefineEtaVariable(nc, unit, "sea surface elevation above the mean sea plane", /*nan_fill=*/true);
  DefineEtaStd(nc, unit, a.options);
  DefineFrameVariables(nc, summary.length_unit);
  DefineGlobalAttributes(nc, a, summary);
  nc.EndDefine();
  std::vector<double> xs(size_t(grid.nx)), ys(size_t(grid.ny));
  for (int i = 0; i < grid.nx; ++i) xs[size_t(i)] = grid.x(i);
  for (int j = 0; j < grid.ny; ++j) ys[size_t(j)] = grid.y(j);
  WriteEtaAxes(nc, xs, ys);
}

// The records in order into eta.nc and the summary; the stage seconds summed.
struct RecordTotals {
  std::vector<FrameFailure> failures;
  double rectify = 0, disparity = 0, triangulate = 0, plane = 0, grid = 0, left_right = 0;
};

RecordTotals WriteFrames(NetcdfWriter& nc, const AssemblyInputs& a, ReconstructSummary* summary) {
  const GridSpec& grid = a.setup.grid;
  const size_t ncells = size_t(grid.nx) * size_t(grid.ny);
  const int nframes = a.inputs.frames();
  RecordTotals t;
  WHVS_LOG_INFO("assembling ", (a.run.partial / "eta.nc").string(), " from ", nframes, " frame records");
  for (int i = 0; i < nframes; ++i) {
    std::string why;
    const std::optional<FrameRecord> r = ReadFrameRecord(FrameRecordPath(a.run.partial, i), i, ncells, &why);
    WHVS_CHECK(r.has_value(), "frame ", i, ": no valid record after every rank finished (", why,
               "); rerun the same command to compute it");
    const FrameReport& rep = r->report;
    WriteEtaFrame(nc, size_t(i), rep.time, size_t(grid.ny), size_t(grid.nx), r->eta.data());
    const std::vector<float> eta_std = r->eta_std.empty() ? std::vector<float>(ncells, NAN) : r->eta_std;
    nc.WriteSlab("eta_std", {size_t(i), 0, 0}, {1, size_t(grid.ny), size_t(grid.nx)}, eta_std.data());
    const std::vector<float> vf{float(rep.valid_grid_fraction)};
    nc.WriteSlab("valid_fraction", {size_t(i)}, {1}, vf.data());
    const std::vector<double> pc{rep.plane.n.x(), rep.plane.n.y(), rep.plane.n.z(), rep.plane.d};
    nc.WriteSlab("plane", {size_t(i), 0}, {1, 4}, pc.data());
    const std::vector<uint8_t> st{uint8_t(rep.ok ? 1 : 0)};
    nc.WriteSlab("status", {size_t(i)}, {1}, st.data());
    const std::vector<uint8_t> fl{uint8_t(rep.ok ? FrameFailure::kNone : r->failure)};
    nc.WriteSlab("failure", {size_t(i)}, {1}, fl.data());
    t.failures.push_back(rep.ok ? FrameFailure::kNone : r->failure);
    t.rectify += r->t_rectify, t.disparity += r->t_disparity, t.triangulate += r->t_triangulate;
    t.plane += r->t_plane, t.grid += r->t_grid, t.left_right += r->t_left_right;
    summary->frames.push_back(rep);
  }
  return t;
}

// The failed frames and their reasons as text (the first 200), "" when none failed.
std::string FailedFramesText(const ReconstructSummary& summary, const std::vector<FrameFailure>& failures) {
  std::string text;
  int listed = 0, failed = 0;
  for (size_t k = 0; k < summary.frames.size(); ++k) {
    if (summary.frames[k].ok) continue;
    if (++failed > 200) continue;
    ++listed;
    text += "frame " + std::to_string(summary.frames[k].index) + " (" + FrameFailureName(failures[k]) + "): " +
            summary.frames[k].error + "\n";
  }
  if (failed > listed) text += "... and " + std::to_string(failed - listed) + " more (summary.json)\n";
  return text;
}

std::vector<double> SeaFromCam0Values(const Plane& mean_plane) {
  const Rigid3 s = SeaFromCam0(mean_plane);
  std::vector<double> v;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) v.push_back(s.R(r, c));
    v.push_back(s.t(r));
  }
  return v;
}

// Mean seconds per frame of each stage, the calibration pass's included (its frames were
// rectified, matched and triangulated once more unless it kept them all).
void SetStageSeconds(const AssemblyInputs& a, const RecordTotals& t, ReconstructSummary* summary) {
  const std::vector<double>& pass = a.setup.pass_seconds;
  const double n = std::max(1, a.inputs.frames());
  const double n_rect = n + a.setup.pass_frames.size() * (a.setup.cache_all ? 0 : 1);
  summary->t_rectify = (pass[0] + t.rectify) / n_rect;
  summary->t_disparity = (pass[1] + t.disparity) / n_rect;
  summary->t_triangulate = (pass[2] + t.triangulate) / n_rect;
  summary->t_plane = (pass[3] + t.plane) / n;
  summary->t_grid = t.grid / n;
  summary->t_left_right = t.left_right / n;
  summary->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - a.started).count();
}

void WritePlanesText(const fs::path& path, const ReconstructSummary& summary) {
  std::ostringstream os;
  os << "# sea planes n . x + d = 0 in cam0 coordinates (" << summary.length_unit << "); mode " << summary.plane_mode
     << "\n";
  os << "# mean nx ny nz d: " << summary.mean_plane.n.transpose() << " " << summary.mean_plane.d << "\n";
  os << "# frame time nx ny nz d status\n";
  for (const auto& f : summary.frames)
    os << f.index << " " << f.time << " " << f.plane.n.x() << " " << f.plane.n.y() << " " << f.plane.n.z() << " "
       << f.plane.d << " " << (f.ok ? "ok" : "failed") << "\n";
  const std::string text = os.str();
  WriteAtomically(path, [&](const fs::path& tmp) { std::ofstream(tmp) << text; });
}

nlohmann::json SeaMaskJson(const SeaMaskShares& m) {
  return {{"user", m.user}, {"range", m.range}, {"still", m.still}, {"off_sea", m.off_sea}, {"kept", m.kept}};
}

// The frame's photometric check (stereo/disparity_check.h); NaN (no pixel) as null.
nlohmann::json PhotometricJson(const DisparityCheckSummary& c) {
  auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  return {{"pixels", c.pixels}, {"zncc_median", num(c.zncc_median)}, {"zncc_low_fraction", num(c.zncc_low_fraction)},
          {"sigma_d_median_px", num(c.sigma_d_median)}};
}

// The frame's left-right check (stereo/left_right_check.h); null when it did not run.
nlohmann::json LeftRightJson(const FrameReport& f) {
  if (!f.left_right_checked) return nullptr;
  auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  const LeftRightSummary& s = f.left_right;
  return {{"pixels", s.pixels}, {"compared", s.compared}, {"median_abs_px", num(s.median_abs_px)},
          {"consistent_fraction", num(s.consistent_fraction)}, {"unmatched_fraction", num(s.unmatched_fraction)}};
}

nlohmann::json FramesJson(const ReconstructSummary& summary, const std::vector<FrameFailure>& failures) {
  nlohmann::json frames = nlohmann::json::array();
  for (size_t k = 0; k < summary.frames.size(); ++k) {
    const FrameReport& f = summary.frames[k];
    nlohmann::json fj = {{"index", f.index}, {"time", f.time}, {"ok", f.ok}, {"points", f.points},
                         {"valid_grid_fraction", f.valid_grid_fraction}, {"eta_std", f.eta_std},
                         {"off_plane_points", f.off_plane_points},
                         {"plane", {f.plane.n.x(), f.plane.n.y(), f.plane.n.z(), f.plane.d}},
                         {"plane_rms", f.plane_rms}, {"sea_mask", SeaMaskJson(f.sea_mask)},
                         {"photometric", PhotometricJson(f.check)}, {"left_right", LeftRightJson(f)}};
    if (!f.ok) fj["error"] = f.error, fj["failure"] = FrameFailureName(failures[k]);
    frames.push_back(fj);
  }
  return frames;
}

void WriteSummaryJson(const AssemblyInputs& a, const ReconstructSummary& summary,
                      const std::vector<FrameFailure>& failures) {
  const DisparityOptions& d = a.setup.disparity;
  const GridSpec& grid = a.setup.grid;
  const cv::Rect& r = a.region;
  nlohmann::json j;
  j["software"] = std::string("whvs ") + WHVS_VERSION;
  j["settings"] = a.run.manifest.at("options");  // every recorded option (reconstruct_options.h)
  j["method"] = summary.method;
  j["plane_mode"] = summary.plane_mode;
  j["plane_spread_deg"] = a.setup.spread_deg;
  j["self_calibrated"] = summary.self_calibrated;
  j["baseline"] = summary.baseline;
  j["length_unit"] = summary.length_unit;
  j["disparity_search"] = a.setup.plane_prior ? "plane_prior" : "full";
  j["disparity_range"] = {d.min_disparity, d.min_disparity + d.num_disparities};
  j["region"] = {r.x, r.y, r.width, r.height};
  j["grid"] = {{"x0", grid.x0}, {"y0", grid.y0}, {"dx", grid.dx}, {"nx", grid.nx}, {"ny", grid.ny}};
  if (a.setup.record.contains("info") && a.setup.record["info"].at("grid").contains("chosen"))
    j["grid"]["chosen"] = a.setup.record["info"]["grid"]["chosen"];
  // The sea plane's own uncertainty (not in eta_std): one plane for the record only.
  if (a.setup.record.contains("info") && a.setup.record["info"].contains("plane_uncertainty"))
    j["plane_uncertainty"] = a.setup.record["info"]["plane_uncertainty"];
  // The shares of the region's pixels removed as not sea, by cue, and kept (frame means).
  j["sea_mask"] = SeaMaskJson(MeanSeaMask(summary.frames));
  j["seconds_per_frame"] = {{"rectify", summary.t_rectify}, {"disparity", summary.t_disparity},
                            {"triangulate", summary.t_triangulate}, {"plane", summary.t_plane},
                            {"grid", summary.t_grid}, {"left_right", summary.t_left_right}};
  j["seconds"] = summary.seconds;
  j["ranks"] = a.ranks;
  j["frames_resumed"] = ResumedFrames(a.run.partial, a.ranks);
  j["failed_frames"] = nlohmann::json::array();
  for (size_t k = 0; k < summary.frames.size(); ++k)
    if (!summary.frames[k].ok)
      j["failed_frames"].push_back({{"index", summary.frames[k].index}, {"time", summary.frames[k].time},
                                    {"failure", FrameFailureName(failures[k])}, {"error", summary.frames[k].error}});
  j["frames"] = FramesJson(summary, failures);
  WriteJson(a.run.partial / "summary.json", j);
}

// A run in which every frame failed is an error (its reasons, the first few, in the message);
// its partial folder goes, since continuing it would give the same.
void ThrowIfNoFrameReconstructed(const std::vector<FrameReport>& frames, const std::vector<FrameFailure>& failures,
                                 const fs::path& partial) {
  for (const auto& f : frames)
    if (f.ok) return;
  std::string reasons;
  for (size_t k = 0; k < frames.size() && k < 3; ++k)
    reasons += "; frame " + std::to_string(frames[k].index) + " (" + FrameFailureName(failures[k]) + "): " +
               frames[k].error;
  std::error_code ec;
  fs::remove_all(partial, ec);
  WHVS_THROW("reconstruct: no frame was reconstructed (", frames.size(), " of ", frames.size(), " failed", reasons,
             frames.size() > 3 ? "; ... see the warnings above" : "", ")");
}

}  // namespace

void AssembleOutputs(const AssemblyInputs& a, ReconstructSummary* summary) {
  const fs::path& partial = a.run.partial;
  WriteWassCalibration(a.rig, partial / "config");
  NetcdfWriter nc(partial / "eta.nc");
  StartEtaFile(nc, a, *summary);
  const RecordTotals totals = WriteFrames(nc, a, summary);
  const std::string failed = FailedFramesText(*summary, totals.failures);
  if (!failed.empty()) nc.SetAttribute("", "failed_frames", failed);
  SetStageSeconds(a, totals, summary);
  nc.SetAttribute("", "sea_from_cam0_of_mean_plane", SeaFromCam0Values(a.setup.mean_plane));
  nc.Close();
  ThrowIfNoFrameReconstructed(summary->frames, totals.failures, partial);
  if (a.options.wass_compat)
    AddWassLayout(partial / "eta.nc", WassLayoutMetaFor(a.rig, a.inputs.sequence, a.inputs.sequence_options.fps));
  WritePlanesText(partial / "planes.txt", *summary);
  WriteSummaryJson(a, *summary, totals.failures);
}

void PublishOutputs(const fs::path& partial, const fs::path& out) {
  std::error_code ec;
  RemoveTemporaryFiles(partial);
  ReplaceFolder(partial, out);
  for (const char* name : {"frames", "pass", "progress", "manifest.json", "setup.json"}) fs::remove_all(out / name, ec);
}

}  // namespace whvs
