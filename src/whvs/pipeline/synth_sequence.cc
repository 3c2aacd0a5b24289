#include "whvs/pipeline/synth_sequence.h"

#include <omp.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <future>
#include <memory>
#include <optional>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "whvs/camera/rectification.h"
#include "whvs/camera/wass_calibration.h"
#include "whvs/core/fs.h"
#include "whvs/core/error.h"
#include "whvs/core/logging.h"
#include "whvs/core/parallel.h"
#include "whvs/core/progress.h"
#include "whvs/core/version.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/io/pfm.h"
#include "whvs/pipeline/frame_store.h"
#include "whvs/pipeline/synth_options.h"
#include "whvs/pipeline/synth_store.h"
#include "whvs/synth/objects.h"
#include "whvs/synth/occlusion.h"
#include "whvs/synth/renderer.h"
#include "whvs/waves/eta_volume.h"
#include "whvs/waves/resolved_band.h"

namespace whvs {
namespace fs = std::filesystem;

namespace {

std::string FrameName(int i, const char* ext) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06d.%s", i, ext);
  return buf;
}

// Colour preview of a float field (NaN shown black) with its range in the file name's log.
cv::Mat ColourMap(const cv::Mat& f, double lo, double hi) {
  cv::Mat u8(f.size(), CV_8UC1), mask(f.size(), CV_8UC1);
  for (int v = 0; v < f.rows; ++v)
    for (int u = 0; u < f.cols; ++u) {
      const float x = f.at<float>(v, u);
      mask.at<uint8_t>(v, u) = std::isfinite(x) ? 255 : 0;
      u8.at<uint8_t>(v, u) =
          std::isfinite(x) ? cv::saturate_cast<uint8_t>(255.0 * (x - lo) / std::max(1e-12, hi - lo)) : 0;
    }
  cv::Mat colour;
  cv::applyColorMap(u8, colour, cv::COLORMAP_VIRIDIS);
  colour.setTo(cv::Scalar(0, 0, 0), ~mask);
  return colour;
}

}  // namespace

void SynthOptions::Check() const {
  WHVS_CHECK(frames >= 1 && frames <= 10000000, "--frames: must be >= 1, got ", frames);
  WHVS_CHECK(std::isfinite(fps) && fps > 0 && fps <= 1000, "--fps: must be in (0, 1000], got ", fps);
  WHVS_CHECK(std::isfinite(t0), "--t0: must be finite");
  WHVS_CHECK(!out.empty(), "--out: an output folder is required");
  WHVS_CHECK(threads >= 0, "--threads: must be >= 0, got ", threads);
  WHVS_CHECK(stop_after_frames >= 0, "--stop-after-frames: must be >= 0, got ", stop_after_frames);
  WHVS_CHECK(truth_band == "resolved" || truth_band == "full", "--truth-band: must be resolved or full, got '",
             truth_band, "'");
  WHVS_CHECK(images || ground_truth, "--no-images together with --no-ground-truth leaves nothing to write");
  CheckOutputFolder(out, {}, overwrite);
  scene.Check();
}

SeaGrid MakeSeaGrid(const Scene& scene, const SceneGeometry& geometry) {
  const auto& g = scene.grid;
  const Camera& c = geometry.rig.cam0;
  const Rigid3 sea_from_cam0 = geometry.cam0_from_sea.Inverse();
  const auto& r = scene.region;
  double x0 = g.x_min, x1 = g.x_max, y0 = g.y_min, y1 = g.y_max;
  if (!(x1 > x0 && y1 > y0)) {
    // Footprint of the region's border on Z = 0.
    x0 = y0 = 1e300;
    x1 = y1 = -1e300;
    auto add = [&](double u, double v) {
      const Eigen::Vector3d d = sea_from_cam0.R * c.PixelToRay(Eigen::Vector2d(u, v));
      WHVS_CHECK(d.z() < -1e-3, "scene.region: pixel (", u, ", ", v,
                 ") of cam0 looks at or above the horizon; the region must see only the sea (or give the grid's "
                 "extents: scene.grid.x_min, x_max, y_min, y_max)");
      const Eigen::Vector3d p = sea_from_cam0.t + (-sea_from_cam0.t.z() / d.z()) * d;
      x0 = std::min(x0, p.x()), x1 = std::max(x1, p.x());
      y0 = std::min(y0, p.y()), y1 = std::max(y1, p.y());
    };
    for (int k = 0; k <= 64; ++k) {
      const double a = k / 64.0;
      add(r.u0 + a * (r.u1 - 1 - r.u0), r.v0);
      add(r.u0 + a * (r.u1 - 1 - r.u0), r.v1 - 1);
      add(r.u0, r.v0 + a * (r.v1 - 1 - r.v0));
      add(r.u1 - 1, r.v0 + a * (r.v1 - 1 - r.v0));
    }
    x0 = std::floor(x0 / g.dx) * g.dx, x1 = std::ceil(x1 / g.dx) * g.dx;
    y0 = std::floor(y0 / g.dx) * g.dx, y1 = std::ceil(y1 / g.dx) * g.dx;
  }
  SeaGrid grid;
  const int nx = int(std::floor((x1 - x0) / g.dx + 1e-9)) + 1, ny = int(std::floor((y1 - y0) / g.dx + 1e-9)) + 1;
  WHVS_CHECK(double(nx) * ny <= 4e7, "scene.grid: ", nx, " x ", ny, " points is too many (increase grid.dx)");
  for (int i = 0; i < nx; ++i) grid.x.push_back(x0 + i * g.dx);
  for (int j = 0; j < ny; ++j) grid.y.push_back(y0 + j * g.dx);
  grid.valid.assign(size_t(nx) * ny, 0);
  const SceneObjects objects(scene.objects, -1e9);
#pragma omp parallel for schedule(dynamic, 4)
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const Eigen::Vector3d p(grid.x[i], grid.y[j], 0);
      const Eigen::Vector3d pc = geometry.cam0_from_sea * p;
      if (pc.z() <= 0) continue;
      const Eigen::Vector2d px = c.Project(pc);
      bool valid = px.x() >= r.u0 && px.x() < r.u1 && px.y() >= r.v0 && px.y() < r.v1;
      if (valid && !objects.empty()) {
        const Eigen::Vector3d to = p - geometry.cam0_centre;
        const double dist = to.norm();
        ObjectHit hit;
        valid = !objects.Intersect(geometry.cam0_centre, to / dist, dist * (1 - 1e-9), &hit);
      }
      grid.valid[size_t(j) * nx + i] = valid;
    }
  return grid;
}

std::string SynthSummary::Format() const {
  std::ostringstream os;
  char buf[512];
  std::snprintf(buf, sizeof(buf), "frames %-13s %d %s in %.1f s (%.2f s per frame, %.2f frames/s)%s\n",
                images ? "rendered" : "(surface)", frames - frames_resumed, images ? "stereo pairs" : "surface frames",
                seconds, seconds_per_pair, seconds_per_pair > 0 ? 1.0 / seconds_per_pair : 0.0,
                ranks > 1 ? (" by " + std::to_string(ranks) + " MPI ranks").c_str() : "");
  os << buf;
  if (frames_resumed > 0) {
    std::snprintf(buf, sizeof(buf), "frames resumed       %d of %d (done by an earlier run)\n", frames_resumed, frames);
    os << buf;
  }
  if (ground_truth) {
    std::snprintf(buf, sizeof(buf), "realized Hm0         %.3f m\n", realized_hm0);
    os << buf;
  }
  if (images && ground_truth && disparity_max >= disparity_min) {
    std::snprintf(buf, sizeof(buf), "GT disparity         %.1f .. %.1f px over the region, %.1f%% of region pixels valid\n",
                  disparity_min, disparity_max, 100 * valid_fraction);
    os << buf;
  }
  if (images) {
    std::snprintf(buf, sizeof(buf), "sea in region        %.1f%% of region pixels see the sea first (cam0)\n",
                  100 * sea_fraction);
    os << buf;
  }
  std::snprintf(buf, sizeof(buf), "%s %d x %d points, X %.1f .. %.1f m, Y %.1f .. %.1f m\n",
                ground_truth ? "GT grid             " : "grid (not written)  ", grid_nx, grid_ny, grid_x_min,
                grid_x_max, grid_y_min, grid_y_max);
  os << buf;
  return os.str();
}

namespace {

using WriteJobs = std::vector<std::function<void()>>;

// The coordinates and global attributes that gt/eta.nc and gt/velocity.nc share.
void AddGridCoordinates(NetcdfWriter& w, const SeaGrid& grid, double fps, double baseline_m,
                        const nlohmann::json& scene_json) {
  DefineEtaDimensions(w, grid.y.size(), grid.x.size());
  DefineEtaCoordinates(w, "m");
  w.SetAttribute("", "Conventions", "CF-1.8");
  w.SetAttribute("", "source", std::string("whvs ") + WHVS_VERSION + " synth (ground truth)");
  w.SetAttribute("", "fps", fps);
  w.SetAttribute("", "baseline_m", baseline_m);
  w.SetAttribute("", "sea_frame", "Z up, mean sea level Z = 0, origin below cam0's centre, X along cam0's view");
  w.SetAttribute("", "scene", scene_json.dump());
}

// gt/eta.nc and (with velocity) gt/velocity.nc, defined and with their coordinates written;
// the frames follow one by one.
struct GroundTruthFiles {
  std::unique_ptr<NetcdfWriter> eta, velocity;
};

// What the velocity truth holds: its band and the share of the full sea outside it.
struct TruthBandInfo {
  std::string band = "full";        // "resolved" or "full"
  ResolvedBand limits;              // zeros for "full"
  double unresolved_eta = 0;        // fraction of the free waves' eta variance outside the band
  double unresolved_velocity = 0;   // same for the surface velocity variance
  bool second_order = false;
  double bound_retained = 0;        // second order: the interacting waves' share of the truth's coarse variance
};

// The sea of the velocity truth: the scene's sea limited to the resolved band of the grid and
// frame rate (same phases, sea_surface.h), or the scene's sea itself for "full".
SeaOptions TruthSeaOptions(const SeaOptions& sea, const SeaGrid& grid, double fps, const std::string& band) {
  SeaOptions o = sea;
  if (band != "resolved") return o;
  const double dx = grid.x.size() > 1 ? grid.x[1] - grid.x[0] : 1.0, dy = grid.y.size() > 1 ? grid.y[1] - grid.y[0] : dx;
  const ResolvedBand b = ResolvedBandOf(dx, dy, 1.0 / fps, sea.depth);
  o.band_k_max = o.band_k_max > 0 ? std::min(o.band_k_max, b.k_max) : b.k_max;
  o.band_omega_max = o.band_omega_max > 0 ? std::min(o.band_omega_max, b.omega_max) : b.omega_max;
  return o;
}

TruthBandInfo MakeTruthBandInfo(const std::string& band, const SeaSurface* sea, const SeaSurface* truth) {
  TruthBandInfo info;
  info.band = band;
  if (!sea || !truth) return info;
  info.second_order = sea->options().second_order;
  info.bound_retained = truth->BoundWaveRetainedFraction();
  if (band == "resolved") {
    info.limits.k_max = truth->options().band_k_max;
    info.limits.omega_max = truth->options().band_omega_max;
    info.limits.fraction = kResolvedBandFraction;
  }
  if (sea->DiscreteVariance() > 0) info.unresolved_eta = 1 - truth->DiscreteVariance() / sea->DiscreteVariance();
  if (sea->SurfaceVelocityVariance() > 0)
    info.unresolved_velocity = 1 - truth->SurfaceVelocityVariance() / sea->SurfaceVelocityVariance();
  return info;
}

// The band attributes and the surface variables of gt/velocity.nc (define mode).
void DefineVelocityTruthBand(NetcdfWriter& v, const TruthBandInfo& info) {
  v.SetAttribute("", "truth_band", info.band);
  v.SetAttribute("", "band_k_max_rad_m", info.limits.k_max);
  v.SetAttribute("", "band_f_max_hz", info.limits.f_max_hz());
  v.SetAttribute("", "band_fraction", info.limits.fraction);
  v.SetAttribute("", "unresolved_eta_variance_fraction", info.unresolved_eta);
  v.SetAttribute("", "unresolved_velocity_variance_fraction", info.unresolved_velocity);
  v.SetAttribute("", "theory", info.second_order ? "second order" : "linear");
  if (info.second_order) v.SetAttribute("", "second_order_retained_variance_fraction", info.bound_retained);
  v.SetAttribute("", "band",
                 info.band == "resolved"
                     ? "free waves with |k| <= band_k_max_rad_m and f <= band_f_max_hz (what the grid and frame rate "
                       "resolve) and the bound waves within the same limits"
                     : "every synthesized wave");
  v.AddVariable("eta", NcType::kFloat, {"time", "y", "x"});
  v.SetAttribute("eta", "units", "m");
  v.SetAttribute("eta", "long_name", "sea surface elevation of the waves in the truth band");
  const char* names[] = {"u_s", "v_s", "w_s"};
  const char* longs[] = {"velocity along X", "velocity along Y", "vertical velocity (up)"};
  for (int k = 0; k < 3; ++k) {
    v.AddVariable(names[k], NcType::kFloat, {"time", "y", "x"});
    v.SetAttribute(names[k], "units", "m s-1");
    v.SetAttribute(names[k], "long_name", std::string(longs[k]) + " at the free surface z = eta (second order in steepness)");
  }
}

GroundTruthFiles OpenGroundTruthFiles(const fs::path& gt_dir, const TruthBandInfo* velocity, const SeaGrid& grid,
                                      const std::vector<double>& depths, double fps, double baseline_m,
                                      const nlohmann::json& scene_json, bool objects) {
  GroundTruthFiles f;
  f.eta = std::make_unique<NetcdfWriter>(gt_dir / "eta.nc");
  NetcdfWriter& e = *f.eta;
  AddGridCoordinates(e, grid, fps, baseline_m, scene_json);
  DefineEtaVariable(e, "m", "sea surface elevation above mean sea level", /*nan_fill=*/false);
  e.AddVariable("valid", NcType::kUByte, {"y", "x"});
  e.SetAttribute("valid", "long_name",
                 objects ? "1 where the point lies in the footprint of the reconstruction region and no object hides "
                           "it (on Z = 0) from cam0"
                         : "1 where the point lies in the footprint of the reconstruction region");
  e.SetAttribute("valid", "units", "1");
  e.SetAttribute("", "title", "WHVS synthetic sea: exact surface elevation");
  e.EndDefine();
  WriteEtaAxes(e, grid.x, grid.y);
  e.Write("valid", grid.valid);
  if (!velocity) return f;
  f.velocity = std::make_unique<NetcdfWriter>(gt_dir / "velocity.nc");
  NetcdfWriter& v = *f.velocity;
  AddGridCoordinates(v, grid, fps, baseline_m, scene_json);
  v.AddDimension("z", int(depths.size()));
  v.AddVariable("z", NcType::kDouble, {"z"});
  v.SetAttribute("z", "units", "m");
  v.SetAttribute("z", "positive", "up");
  v.SetAttribute("z", "long_name", "depth level (0 = mean sea level)");
  v.SetAttribute("z", "axis", "Z");
  const char* names[] = {"u", "v", "w"};
  const char* longs[] = {"velocity along X", "velocity along Y", "vertical velocity (up)"};
  for (int k = 0; k < 3; ++k) {
    v.AddVariable(names[k], NcType::kFloat, {"time", "z", "y", "x"});
    v.SetAttribute(names[k], "units", "m s-1");
    v.SetAttribute(names[k], "long_name", longs[k]);
  }
  DefineVelocityTruthBand(v, *velocity);
  v.SetAttribute("", "title",
                 std::string("WHVS synthetic sea: exact ") + (velocity->second_order ? "second-order" : "linear-theory") +
                     " velocity field");
  v.EndDefine();
  v.Write("x", grid.x);
  v.Write("y", grid.y);
  v.Write("z", depths);
  return f;
}

// The share of the region's pixels whose first hit is the sea (a sea mask, 255 = sea).
double RegionSeaFraction(const cv::Mat& sea_mask, const cv::Rect& region) {
  return double(cv::countNonZero(sea_mask(region))) / region.area();
}

// The range and the valid share of the ground-truth disparity over the region, into *record.
void MeasureDisparity(const cv::Mat& disparity, const cv::Rect& region, SynthFrameRecord* record) {
  long nvalid = 0;
  for (int v = region.y; v < region.y + region.height; ++v)
    for (int u = region.x; u < region.x + region.width; ++u) {
      const float d = disparity.at<float>(v, u);
      if (std::isfinite(d)) {
        ++nvalid;
        record->disparity_min = std::min(record->disparity_min, double(d));
        record->disparity_max = std::max(record->disparity_max, double(d));
      }
    }
  record->valid_fraction = double(nvalid) / region.area();
}

// The region statistics summed over the frames' records, in frame order (so the same sums for
// any split of the frames among ranks and any resumed run).
struct RecordTotals {
  double dmin = 1e300, dmax = -1e300;
  double valid_sum = 0;            // sum over the frames of the valid fraction of region pixels
  double sea_sum = 0;              // sum over the frames of the fraction of region pixels that see the sea

  void Add(const SynthFrameRecord& r) {
    dmin = std::min(dmin, r.disparity_min);
    dmax = std::max(dmax, r.disparity_max);
    valid_sum += r.valid_fraction;
    sea_sum += r.sea_fraction;
  }
};

// One frame's record into gt/eta.nc and (with velocity) gt/velocity.nc.
void WriteGroundTruthRecord(const SynthFrameRecord& r, const SeaGrid& grid, size_t levels, const GroundTruthFiles& gt) {
  const size_t ny = grid.y.size(), nx = grid.x.size(), i = size_t(r.position);
  WriteEtaFrame(*gt.eta, i, r.time, ny, nx, r.eta.data());
  if (!gt.velocity) return;
  NetcdfWriter& nc = *gt.velocity;
  nc.WriteSlab("time", {i}, {1}, &r.time);
  const std::vector<size_t> start{i, 0, 0}, count{1, ny, nx};
  nc.WriteSlab("eta", start, count, r.eta_truth.data());
  nc.WriteSlab("u_s", start, count, r.u_s.data());
  nc.WriteSlab("v_s", start, count, r.v_s.data());
  nc.WriteSlab("w_s", start, count, r.w_s.data());
  if (levels == 0) return;
  const std::vector<size_t> start4{i, 0, 0, 0}, count4{1, levels, ny, nx};
  nc.WriteSlab("u", start4, count4, r.u.data());
  nc.WriteSlab("v", start4, count4, r.v.data());
  nc.WriteSlab("w", start4, count4, r.w.data());
}

// The stereo pair of one frame: raw (occluded when the scene says so) and rectified.
struct FramePair {
  cv::Mat raw[2], rectified[2];
  cv::Mat sea[2];  // the sea masks of the raw images (255 = the first hit is the sea)
};

// run.json: what, besides scene.json, reproduces this run.
void WriteRunJson(const fs::path& file, const SynthOptions& o, double exposure, const SynthSummary& summary) {
  nlohmann::json run;
  run["software"] = std::string("whvs ") + WHVS_VERSION;
  run["frames"] = o.frames;
  run["frames_resumed"] = summary.frames_resumed;  // rendered by an earlier, interrupted run
  run["ranks"] = summary.ranks;                    // processes (MPI ranks) of this run
  run["fps"] = o.fps;
  run["t0_s"] = o.t0;
  run["exposure"] = exposure;
  if (o.images) run["region_sea_fraction"] = summary.sea_fraction;  // of cam0's region pixels, mean over the frames
  run["reproduce"] = "whvs synth --scene scene.json --frames " + std::to_string(o.frames) + " --fps " +
                     std::to_string(o.fps) + " --t0 " + std::to_string(o.t0) + " --out OUT";
  run["settings"] = OptionsJson(SynthOptionTable(), o);
  WriteJson(file, run);
}

// gt/spectrum.json; returns the realized Hm0 (m).
double WriteSpectrumJson(const fs::path& file, const Scene& scene, const SeaSurface* sea) {
  const auto& sp = scene.sea.spectrum;
  nlohmann::json spec;
  spec["hs_m"] = sp.hs;
  spec["tp_s"] = sp.tp;
  spec["fp_hz"] = 1.0 / sp.tp;
  spec["gamma"] = sp.gamma;
  spec["mean_direction_deg"] = sp.mean_direction * 180 / M_PI;
  spec["direction_convention"] = "cartesian, going to, counter-clockwise from +X";
  spec["spreading_s"] = sp.spreading_s;
  spec["depth_m"] = scene.sea.depth;
  spec["flat_sea"] = scene.flat_sea;
  spec["realized_hm0_m"] = sea ? 4 * std::sqrt(sea->DiscreteVariance()) : 0.0;
  spec["peak_wavenumber_rad_per_m"] = sea ? sea->PeakWavenumber() : 0.0;
  if (sea && scene.sea.second_order)
    spec["second_order"] = {{"waves", scene.sea.second_order_waves},
                            {"pairs", sea->BoundPairCount()},
                            {"retained_variance_fraction", sea->BoundWaveRetainedFraction()}};
  Jonswap js(sp);
  std::vector<double> f, s;
  for (double x = 0.01; x <= 3.0 + 1e-9; x += 0.005) f.push_back(x), s.push_back(js.S(x));
  spec["frequency_hz"] = f;
  spec["S_m2_per_hz"] = s;
  spec["note"] = "S(f) is the JONSWAP input spectrum; the synthesized sea adds a short-wave tail at high k";
  WriteJson(file, spec);
  return spec["realized_hm0_m"].get<double>();
}

// Removes the folders of <out>.partial that the options leave empty.
void RemoveUnusedFolders(const fs::path& partial, const SynthOptions& o, bool occlude) {
  if (!occlude || !o.images) {
    fs::remove_all(partial / "masks");
  }
  if (!o.images) {
    for (const char* d : {"cam0", "cam1", "gt/disparity", "gt/valid", "gt/sea"}) fs::remove_all(partial / d);
  }
  if (!o.rectified || !o.images) fs::remove_all(partial / "rectified");
  if (!o.preview) fs::remove_all(partial / "preview");
  if (!o.ground_truth) fs::remove_all(partial / "gt");
}

// Runs a frame's queued file writes in order (the frame's record last).
void RunWriteJobs(WriteJobs jobs) {
  for (const auto& job : jobs) job();
}

// One run of `whvs synth` (one rank of it under MPI): the scene's geometry, grid, sea and
// renderer, and the stages that fill <out>.partial (pipeline/synth_store.h): the folder fresh
// or resumed, the exposure, this rank's frames as records, and on rank 0 the assembly of the
// NetCDF and JSON files from every frame's record.
class SynthRun {
 public:
  SynthRun(const SynthOptions& o, ProcessGroup& group)
      : o_(o),
        scene_(o.scene),
        group_(group),
        rank_(group.rank()),
        ranks_(group.size()),
        out_(NormalizePath(o.out)),
        partial_(PartialFolderFor(out_)),
        geometry_(BuildSceneGeometry(scene_)),
        rect_(ComputeRectification(geometry_.rig, 0.0)),
        grid_(MakeSeaGrid(scene_, geometry_)),  // also validates the region
        sea_(scene_.flat_sea ? nullptr : std::make_unique<SeaSurface>(scene_.sea)),
        truth_sea_(scene_.flat_sea || !o.velocity || !o.ground_truth || o.truth_band != "resolved"
                       ? nullptr
                       : std::make_unique<SeaSurface>(TruthSeaOptions(scene_.sea, grid_, o.fps, o.truth_band))),
        region_(scene_.region.u0, scene_.region.v0, scene_.region.u1 - scene_.region.u0,
                scene_.region.v1 - scene_.region.v0),
        occlude_(scene_.occlusion.pattern != "none" && scene_.occlusion.ratio > 0) {
    shape_.cells = grid_.x.size() * grid_.y.size();
    shape_.levels = scene_.velocity_depths.size();
    shape_.eta = o.ground_truth;
    shape_.velocity = o.ground_truth && o.velocity;
  }

  SynthSummary Run();

 private:
  // The stages of Run, in order.
  void PrepareFolder();      // <out>.partial fresh or resumed (rank 0 decides, every rank learns)
  void FixExposure();        // the renderer, with the exposure every frame is rendered with
  void RenderBlock();        // this rank's frames, each finished frame a record
  void AssembleOutputs();    // rank 0: gt/eta.nc, gt/velocity.nc, spectrum.json, run.json
  void Publish();            // rank 0: <out>.partial -> <out>, the records removed
  void FillSummary();
  void KeepOrRemovePartial() const;  // after an error

  // Rank 0's parts of PrepareFolder and FixExposure (their results go to every rank).
  std::string OpenOrResumePartial();
  std::string ExposureOnRoot();
  void CreateFolders() const;
  int ResumedFramesOfAllRanks() const;

  // One frame: its images, disparity and masks queued as jobs, then its record.
  bool HasWholeRecord(int i) const;
  WriteJobs RenderFrame(int i);
  void CompletePendingFrame(Progress& progress, const ProgressFile& progress_file);
  // Renders (and occludes) the pair of frame i at time t and rectifies it.
  FramePair RenderPair(int i, double t, WriteJobs* jobs);
  // Disparity, eta and velocities of frame i into *record; the frame-0 ground-truth previews.
  void GroundTruthFrame(int i, SynthFrameRecord* record, WriteJobs* jobs);
  // The velocity truth of the current time at the depth levels and at z = eta.
  void VelocityFrame(SynthFrameRecord* record);
  // preview/eta_000000.png from eta on the grid.
  void WriteEtaPreview(const fs::path& file, const std::vector<float>& field) const;
  // preview/pair_000000.png and preview/rectified_000000.png.
  static void WritePairPreviews(const fs::path& preview_dir, const FramePair& pair);

  const SynthOptions& o_;
  const Scene& scene_;
  ProcessGroup& group_;
  const int rank_, ranks_;
  const fs::path out_, partial_;
  const SceneGeometry geometry_;
  const Rectification rect_;
  const SeaGrid grid_;
  const std::unique_ptr<SeaSurface> sea_;  // null for the flat sea
  const std::unique_ptr<SeaSurface> truth_sea_;  // the resolved band's sea, or null (then the truth is sea_)
  SeaSurface* TruthSea() const { return truth_sea_ ? truth_sea_.get() : sea_.get(); }
  std::unique_ptr<StereoRenderer> renderer_;  // FixExposure
  const cv::Rect region_;
  const bool occlude_;
  SynthRecordShape shape_;
  bool fresh_ = false;                 // rank 0: this run created <out>.partial
  bool exposure_from_frame0_ = false;  // rank 0: frame 0's cam0 image fixes the exposure (setup.json)
  std::future<void> pending_;          // the background writes of the last rendered frame
  long computed_ = 0, resumed_ = 0;    // this rank's frames rendered / found done
  std::chrono::steady_clock::time_point t_start_ = std::chrono::steady_clock::now();
  SynthSummary summary_;
};

SynthSummary SynthRun::Run() {
  PrepareFolder();
  try {
    FixExposure();
    RenderBlock();
    if (rank_ == 0) {
      summary_.frames_resumed = ResumedFramesOfAllRanks();
      AssembleOutputs();
      Publish();
    }
  } catch (...) {
    if (pending_.valid()) pending_.wait();  // let the background writes finish first
    KeepOrRemovePartial();
    throw;
  }
  FillSummary();
  return summary_;
}

void SynthRun::PrepareFolder() {
  OnRootThenBroadcast(group_, [this] { return OpenOrResumePartial(); });
}

// Rank 0: resumes <out>.partial when its manifest equals this run's, else discards it (a stale
// folder without manifest or frames, or --overwrite) or refuses; then the run's inputs.
std::string SynthRun::OpenOrResumePartial() {
  const nlohmann::json manifest = SynthManifest(o_);
  std::error_code ec;
  bool resume = false;
  if (fs::exists(partial_, ec)) {
    const size_t records = CountRecords(partial_);
    const bool has_manifest = fs::is_regular_file(partial_ / "manifest.json", ec);
    WHVS_CHECK(has_manifest || IsWhvsOutputFolder(partial_), partial_.string(), ": exists and was not written by "
               "WHVS (no ", kOutputMarker, " marker, no manifest.json); remove it yourself or choose another --out");
    const std::string diff = ManifestDifference(partial_, manifest);
    resume = diff.empty();
    if (resume) {
      WHVS_LOG_INFO("resuming: ", records, " of ", o_.frames, " frames done (", partial_.string(),
                    ", written by an earlier run)");
      RemoveTemporaryFiles(partial_);
      fs::remove_all(partial_ / "progress", ec);  // the earlier run's ranks
      if (!IsWhvsOutputFolder(partial_)) WriteOutputMarker(partial_, "synth");
    } else if (!has_manifest && records == 0) {
      WHVS_LOG_INFO(partial_.string(), ": removing a stale partial folder (no manifest, no frames)");
    } else if (o_.overwrite) {
      WHVS_LOG_WARN(partial_.string(), ": discarding an interrupted run (", records, " frames done; --overwrite; it "
                    "differs in ", diff, ")");
    } else {
      WHVS_THROW(partial_.string(), ": holds an interrupted run (", records, " frames done) of other options or "
                 "another scene (", diff, "); rerun with the same options to continue it, or pass --overwrite to "
                 "discard it and start afresh");
    }
    if (!resume) fs::remove_all(partial_);
  }
  if (!resume) {
    fs::create_directories(partial_);
    WriteOutputMarker(partial_, "synth");
    WriteJson(partial_ / "manifest.json", manifest);
    fresh_ = true;
  }
  CreateFolders();
  WriteWassCalibration(geometry_.rig, partial_ / "config");
  WriteJson(partial_ / "scene.json", SceneToJson(scene_));
  return "";
}

void SynthRun::CreateFolders() const {
  const char* dirs[] = {"config",         "cam0",           "cam1",         "rectified/cam0", "rectified/cam1",
                        "gt/disparity",   "gt/valid",       "gt/sea/cam0",  "gt/sea/cam1",    "masks/cam0",
                        "masks/cam1",     "preview",        "frames",       "progress"};
  for (const char* d : dirs) fs::create_directories(partial_ / d);
}

// Auto exposure is fixed by the first image a renderer draws; every frame of a run is rendered
// with the exposure of frame 0's cam0 image (setup.json), whichever frames a rank or a resumed
// run starts with.
void SynthRun::FixExposure() {
  if (!o_.images || !scene_.sensor.auto_exposure) {
    renderer_ = std::make_unique<StereoRenderer>(scene_, geometry_, rect_);
    return;
  }
  const std::string exposure = OnRootThenBroadcast(group_, [this] { return ExposureOnRoot(); });
  if (renderer_) return;  // rank 0 with auto exposure, fixed already or by frame 0
  Scene fixed = scene_;
  fixed.sensor.auto_exposure = false;
  fixed.sensor.exposure = FromExactDouble(nlohmann::json(exposure));
  renderer_ = std::make_unique<StereoRenderer>(fixed, geometry_, rect_);
}

// Rank 0: the exposure of setup.json (ExactDouble text) when an earlier run fixed it. Else a
// serial run without records renders frame 0 first, which fixes it (RenderFrame writes
// setup.json); an MPI run renders frame 0's cam0 image once here.
std::string SynthRun::ExposureOnRoot() {
  if (const std::optional<double> e = ReadSynthExposure(partial_)) return ExactDouble(*e).get<std::string>();
  renderer_ = std::make_unique<StereoRenderer>(scene_, geometry_, rect_);
  if (ranks_ == 1 && CountRecords(partial_) == 0) {
    exposure_from_frame0_ = true;
    return "";
  }
  if (sea_) sea_->SetTime(o_.t0);
  renderer_->Render(sea_.get(), 0, 0, o_.t0);
  WriteSynthSetup(partial_, renderer_->exposure());
  return ExactDouble(renderer_->exposure()).get<std::string>();
}

// This rank's block of frames (contiguous, SplitFrames): frames with a whole record are done;
// the others are rendered, their files written in the background while the next frame renders,
// and their record written last.
void SynthRun::RenderBlock() {
  const FrameBlock block = SplitFrames(o_.frames, rank_, ranks_, /*halo=*/0);
  char label[64];
  if (ranks_ > 1)
    std::snprintf(label, sizeof(label), "synth rank %d/%d [%d, %d)", rank_, ranks_, block.begin, block.end);
  else
    std::snprintf(label, sizeof(label), "synth");
  Progress progress(label, block.size(), "pairs");
  const ProgressFile progress_file(partial_, rank_, ranks_, block, progress);
  for (int i = block.begin; i < block.end; ++i) {
    if (HasWholeRecord(i)) {
      progress.Skip(1);
      ++resumed_;
      continue;
    }
    WriteJobs jobs = RenderFrame(i);
    CompletePendingFrame(progress, progress_file);  // the previous frame's files and record
    pending_ = std::async(std::launch::async, RunWriteJobs, std::move(jobs));
  }
  CompletePendingFrame(progress, progress_file);
  progress.Finish();
  progress_file.Write(computed_, resumed_, true);
  if (ranks_ > 1)
    WHVS_LOG_INFO("rank ", rank_, ": ", computed_, " frames rendered, ", resumed_, " resumed; waiting for the other ranks");
  group_.Barrier();
}

bool SynthRun::HasWholeRecord(int i) const {
  const fs::path path = FrameRecordPath(partial_, i);
  std::error_code ec;
  if (!fs::exists(path, ec)) return false;
  std::string why;
  if (ReadSynthFrameRecord(path, i, shape_, &why)) return true;
  WHVS_LOG_WARN("frame ", i, ": ", why, "; rendering it again");
  return false;
}

// Waits for the frame in flight: its files and then its record are on disk.
void SynthRun::CompletePendingFrame(Progress& progress, const ProgressFile& progress_file) {
  if (!pending_.valid()) return;
  pending_.get();  // rethrows a failed write
  ++computed_;
  progress.Advance();
  progress_file.Write(computed_, resumed_, false);
  StopAfterFramesHook(o_.stop_after_frames, computed_);
}

// Frame i: rendered, its ground truth computed, its files and record queued (in that order).
WriteJobs SynthRun::RenderFrame(int i) {
  WriteJobs jobs;
  const double t = o_.t0 + i / o_.fps;
  if (sea_) sea_->SetTime(t);
  if (truth_sea_ && shape_.velocity) truth_sea_->SetTime(t);
  auto record = std::make_shared<SynthFrameRecord>();
  record->position = i;
  record->time = t - o_.t0;
  const FramePair pair = RenderPair(i, t, &jobs);
  if (exposure_from_frame0_ && i == 0) {
    WriteSynthSetup(partial_, renderer_->exposure());  // before any record exists
    exposure_from_frame0_ = false;
  }
  if (o_.images) record->sea_fraction = RegionSeaFraction(pair.sea[0], region_);
  if (o_.ground_truth) GroundTruthFrame(i, record.get(), &jobs);
  if (i == 0 && o_.preview && o_.images) WritePairPreviews(partial_ / "preview", pair);
  jobs.push_back([path = FrameRecordPath(partial_, i), record, shape = shape_] {
    WriteSynthFrameRecord(path, *record, shape);
  });
  return jobs;
}

FramePair SynthRun::RenderPair(int i, double t, WriteJobs* jobs) {
  FramePair p;
  for (int cam = 0; cam < 2 && o_.images; ++cam) {
    p.raw[cam] = renderer_->Render(sea_.get(), cam, i, t);
    p.sea[cam] = renderer_->last_sea_mask(cam);
    const fs::path& partial = partial_;
    if (o_.ground_truth) {
      const cv::Mat sea = p.sea[cam];
      jobs->push_back([=] { WriteImage(partial / "gt/sea" / (cam ? "cam1" : "cam0") / FrameName(i, "png"), sea); });
    }
    if (occlude_) {
      const cv::Mat mask = MakeOcclusionMask(p.raw[cam].size(), region_, scene_.occlusion.pattern,
                                             scene_.occlusion.ratio,
                                             scene_.occlusion.seed * 1000003ull + uint64_t(i) * 2 + cam);
      ApplyOcclusion(&p.raw[cam], mask, scene_.occlusion.fill_dn);
      jobs->push_back([=] { WriteImage(partial / "masks" / (cam ? "cam1" : "cam0") / FrameName(i, "png"), mask); });
    }
    const cv::Mat raw = p.raw[cam];
    jobs->push_back([=] { WriteImage(partial / (cam ? "cam1" : "cam0") / FrameName(i, "png"), raw); });
  }
  if (o_.images && (o_.rectified || o_.preview)) {
    cv::remap(p.raw[0], p.rectified[0], rect_.map0x, rect_.map0y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
    cv::remap(p.raw[1], p.rectified[1], rect_.map1x, rect_.map1y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  }
  if (o_.images && o_.rectified) {
    const cv::Mat r0 = p.rectified[0], r1 = p.rectified[1];
    const fs::path& partial = partial_;
    jobs->push_back([=] { WriteImage(partial / "rectified/cam0" / FrameName(i, "png"), r0); });
    jobs->push_back([=] { WriteImage(partial / "rectified/cam1" / FrameName(i, "png"), r1); });
  }
  return p;
}

void SynthRun::GroundTruthFrame(int i, SynthFrameRecord* record, WriteJobs* jobs) {
  const int nx = int(grid_.x.size()), ny = int(grid_.y.size());
  cv::Mat disparity, valid;
  if (o_.images) {
    renderer_->GroundTruthDisparity(sea_.get(), &disparity, &valid);
    const fs::path& partial = partial_;
    jobs->push_back([=] { WritePfm(partial / "gt/disparity" / FrameName(i, "pfm"), disparity); });
    jobs->push_back([=] { WriteImage(partial / "gt/valid" / FrameName(i, "png"), valid); });
    MeasureDisparity(disparity, region_, record);
  }
  // eta on the grid
  record->eta.resize(shape_.cells);
  float* eta = record->eta.data();
#pragma omp parallel for schedule(static)
  for (int j = 0; j < ny; ++j)
    for (int k = 0; k < nx; ++k) eta[size_t(j) * nx + k] = sea_ ? float(sea_->Height(grid_.x[k], grid_.y[j])) : 0.f;
  if (shape_.velocity) VelocityFrame(record);
  if (i == 0 && o_.preview) {
    if (o_.images) {
      double lo = 0, hi = 0;
      cv::minMaxLoc(disparity, &lo, &hi, nullptr, nullptr, valid);
      cv::Mat small;
      cv::resize(ColourMap(disparity, lo, hi), small, cv::Size(), 0.25, 0.25, cv::INTER_AREA);
      WriteImage(partial_ / "preview/disparity_000000.png", small);
    }
    WriteEtaPreview(partial_ / "preview/eta_000000.png", record->eta);
  }
}

void SynthRun::VelocityFrame(SynthFrameRecord* r) {
  const int nx = int(grid_.x.size()), ny = int(grid_.y.size());
  const size_t cells = shape_.cells;
  const std::vector<double>& depths = scene_.velocity_depths;
  SeaSurface* sea = TruthSea();
  if (sea) {
    sea->PrepareVelocities(depths);
    sea->PrepareSurfaceVelocities();
  }
  for (std::vector<float>* level : {&r->u, &r->v, &r->w}) level->assign(depths.size() * cells, 0.f);
  for (std::vector<float>* surface : {&r->eta_truth, &r->u_s, &r->v_s, &r->w_s}) surface->assign(cells, 0.f);
  for (int z = -1; z < int(depths.size()); ++z) {  // -1: the free surface z = eta
    const size_t at = z < 0 ? 0 : size_t(z) * cells;
    float* uu = (z < 0 ? r->u_s : r->u).data() + at;
    float* vv = (z < 0 ? r->v_s : r->v).data() + at;
    float* ww = (z < 0 ? r->w_s : r->w).data() + at;
    float* ee = r->eta_truth.data();
#pragma omp parallel for schedule(static)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < nx; ++k) {
        const double x = grid_.x[k], y = grid_.y[j];
        const Velocity vel = !sea ? Velocity{} : z < 0 ? sea->EvaluateSurfaceVelocity(x, y) : sea->EvaluateVelocity(x, y, depths[z]);
        const size_t q = size_t(j) * nx + k;
        uu[q] = float(vel.u), vv[q] = float(vel.v), ww[q] = float(vel.w);
        if (z < 0) ee[q] = sea ? float(sea->Height(x, y)) : 0.f;
      }
  }
}

// The frames each rank found done (their progress files; rank 0's own count for one process).
int SynthRun::ResumedFramesOfAllRanks() const {
  if (ranks_ == 1) return int(resumed_);
  int total = 0;
  for (int r = 0; r < ranks_; ++r) total += ReadJson(ProgressFile::PathFor(partial_, r)).at("resumed").get<int>();
  return total;
}

// Rank 0, every frame recorded: the NetCDF files (OpenGroundTruthFiles; the frames from the
// records in order), spectrum.json and run.json.
void SynthRun::AssembleOutputs() {
  GroundTruthFiles gt;
  const TruthBandInfo band = MakeTruthBandInfo(o_.truth_band, sea_.get(), TruthSea());
  if (o_.ground_truth)
    gt = OpenGroundTruthFiles(partial_ / "gt", o_.velocity ? &band : nullptr, grid_, scene_.velocity_depths, o_.fps,
                              geometry_.rig.Baseline(), SceneToJson(scene_), !scene_.objects.empty());
  RecordTotals totals;
  for (int i = 0; i < o_.frames; ++i) {
    std::string why;
    const std::optional<SynthFrameRecord> record = ReadSynthFrameRecord(FrameRecordPath(partial_, i), i, shape_, &why);
    WHVS_CHECK(record, why, " (every frame's record is needed to assemble ", out_.string(),
               "; rerun the same command to render the frame again)");
    totals.Add(*record);
    if (gt.eta) WriteGroundTruthRecord(*record, grid_, shape_.levels, gt);
  }
  if (gt.eta) gt.eta->Close();
  if (gt.velocity) gt.velocity->Close();
  summary_.sea_fraction = o_.images ? totals.sea_sum / o_.frames : 0;
  summary_.valid_fraction = o_.ground_truth ? totals.valid_sum / o_.frames : 0;
  summary_.disparity_min = totals.dmin;
  summary_.disparity_max = totals.dmax;
  summary_.ranks = ranks_;
  WriteRunJson(partial_ / "run.json", o_, renderer_->exposure(), summary_);
  if (o_.ground_truth) summary_.realized_hm0 = WriteSpectrumJson(partial_ / "gt" / "spectrum.json", scene_, sea_.get());
}

// <out>.partial becomes <out> (an earlier <out> replaced only once it is whole); the records and
// the resume bookkeeping go.
void SynthRun::Publish() {
  RemoveTemporaryFiles(partial_);
  RemoveUnusedFolders(partial_, o_, occlude_);
  ReplaceFolder(partial_, out_);
  std::error_code ec;
  for (const char* name : {"frames", "progress", "manifest.json", "setup.json"}) fs::remove_all(out_ / name, ec);
}

void SynthRun::FillSummary() {
  summary_.frames = o_.frames;
  summary_.ranks = ranks_;
  summary_.images = o_.images;
  summary_.ground_truth = o_.ground_truth;
  summary_.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start_).count();
  summary_.seconds_per_pair = summary_.seconds / std::max(1, o_.frames - summary_.frames_resumed);
  summary_.grid_nx = int(grid_.x.size());
  summary_.grid_ny = int(grid_.y.size());
  summary_.grid_x_min = grid_.x.front(), summary_.grid_x_max = grid_.x.back();
  summary_.grid_y_min = grid_.y.front(), summary_.grid_y_max = grid_.y.back();
}

// After an error on rank 0: <out>.partial goes when this run made it and no frame is recorded
// in it (nothing to lose), else it stays for a rerun.
void SynthRun::KeepOrRemovePartial() const {
  if (rank_ != 0) return;
  std::error_code ec;
  const size_t records = CountRecords(partial_);
  if (records == 0 && fresh_)
    fs::remove_all(partial_, ec);
  else if (fs::exists(partial_, ec))
    WHVS_LOG_WARN(partial_.string(), " kept: ", records, " of ", o_.frames,
                  " frames done; rerun the same command to continue");
}

void SynthRun::WriteEtaPreview(const fs::path& file, const std::vector<float>& field) const {
  const int nx = int(grid_.x.size()), ny = int(grid_.y.size());
  cv::Mat eta_show(ny, nx, CV_32FC1);
  std::copy(field.begin(), field.end(), eta_show.ptr<float>());
  for (int j = 0; j < ny; ++j)
    for (int k = 0; k < nx; ++k)
      if (!grid_.valid[size_t(j) * nx + k]) eta_show.at<float>(j, k) = NAN;
  const double a = 2.0 * scene_.sea.spectrum.hs / 2;
  // As the camera sees it: X (away from the camera) up the page, +Y to the left.
  cv::Mat eta_col = ColourMap(eta_show.t(), -a, a);
  cv::flip(eta_col, eta_col, -1);
  cv::resize(eta_col, eta_col, cv::Size(), 3, 3, cv::INTER_NEAREST);
  WriteImage(file, eta_col);
}

void SynthRun::WritePairPreviews(const fs::path& preview_dir, const FramePair& p) {
  cv::Mat a, b, pair;
  cv::resize(p.raw[0], a, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::resize(p.raw[1], b, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::hconcat(a, b, pair);
  WriteImage(preview_dir / "pair_000000.png", pair);
  cv::Mat r0, r1, rp;
  cv::resize(p.rectified[0], r0, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::resize(p.rectified[1], r1, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::hconcat(r0, r1, rp);
  cv::cvtColor(rp, rp, cv::COLOR_GRAY2BGR);
  for (int y = 0; y < rp.rows; y += rp.rows / 12) cv::line(rp, {0, y}, {rp.cols - 1, y}, {0, 200, 255}, 1);
  WriteImage(preview_dir / "rectified_000000.png", rp);
  // cam0 with the pixels whose first hit is not the sea (objects, sky) tinted red.
  cv::Mat grey = p.raw[0], bgr, tinted;
  if (grey.depth() != CV_8U) grey.convertTo(grey, CV_8U, 1.0 / 256);
  cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
  cv::addWeighted(bgr, 0.55, cv::Mat(bgr.size(), CV_8UC3, cv::Scalar(40, 40, 230)), 0.45, 0, tinted);
  tinted.copyTo(bgr, p.sea[0] == 0);
  cv::resize(bgr, bgr, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  WriteImage(preview_dir / "sea_000000.png", bgr);
}

}  // namespace

SynthSummary RunSynth(const SynthOptions& o) {
  o.Check();
  // Threads per rank: --threads, else the node's cores shared among its ranks (0 = all).
  ProcessGroup& group = ProcessGroup::World();
  const int threads = o.threads > 0            ? o.threads
                      : group.local_size() > 1 ? std::max(1, omp_get_num_procs() / group.local_size())
                                               : 0;
  if (threads > 0) omp_set_num_threads(threads);
  SynthRun run(o, group);
  return run.Run();
}

}  // namespace whvs
