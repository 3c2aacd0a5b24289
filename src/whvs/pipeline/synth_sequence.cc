#include "whvs/pipeline/synth_sequence.h"

#include <omp.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <future>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "whvs/camera/rectification.h"
#include "whvs/camera/wass_calibration.h"
#include "whvs/core/fs.h"
#include "whvs/core/error.h"
#include "whvs/core/logging.h"
#include "whvs/core/progress.h"
#include "whvs/core/version.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/io/pfm.h"
#include "whvs/pipeline/synth_options.h"
#include "whvs/synth/objects.h"
#include "whvs/synth/occlusion.h"
#include "whvs/synth/renderer.h"
#include "whvs/waves/eta_volume.h"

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
  std::snprintf(buf, sizeof(buf), "frames %-13s %d %s in %.1f s (%.2f s per frame, %.2f frames/s)\n",
                images ? "rendered" : "(surface)", frames, images ? "stereo pairs" : "surface frames", seconds,
                seconds_per_pair, seconds_per_pair > 0 ? 1.0 / seconds_per_pair : 0.0);
  os << buf;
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

GroundTruthFiles OpenGroundTruthFiles(const fs::path& gt_dir, bool velocity, const SeaGrid& grid,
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
  v.SetAttribute("z", "long_name", "depth level (0 = mean sea level, linear theory)");
  v.SetAttribute("z", "axis", "Z");
  const char* names[] = {"u", "v", "w"};
  const char* longs[] = {"velocity along X", "velocity along Y", "vertical velocity (up)"};
  for (int k = 0; k < 3; ++k) {
    v.AddVariable(names[k], NcType::kFloat, {"time", "z", "y", "x"});
    v.SetAttribute(names[k], "units", "m s-1");
    v.SetAttribute(names[k], "long_name", std::string("linear-theory ") + longs[k]);
  }
  v.SetAttribute("", "title", "WHVS synthetic sea: exact linear-theory velocity field");
  v.EndDefine();
  v.Write("x", grid.x);
  v.Write("y", grid.y);
  v.Write("z", depths);
  return f;
}

// Range and coverage of the ground-truth disparity over the region, summed over the frames.
struct DisparityStats {
  double dmin = 1e300, dmax = -1e300;
  double valid_sum = 0;            // sum over the frames of the valid fraction of region pixels
  double sea_sum = 0;              // sum over the frames of the fraction of region pixels that see the sea

  void AddSea(const cv::Mat& sea_mask, const cv::Rect& region) {
    sea_sum += double(cv::countNonZero(sea_mask(region))) / region.area();
  }

  // disparity is empty without images (then the frame adds no valid pixel).
  void Add(const cv::Mat& disparity, const cv::Rect& region, bool images) {
    long nvalid = 0;
    for (int v = region.y; v < region.y + region.height && images; ++v)
      for (int u = region.x; u < region.x + region.width; ++u) {
        const float d = disparity.at<float>(v, u);
        if (std::isfinite(d)) {
          ++nvalid;
          dmin = std::min(dmin, double(d));
          dmax = std::max(dmax, double(d));
        }
      }
    valid_sum += double(nvalid) / region.area();
  }
};

// The stereo pair of one frame: raw (occluded when the scene says so) and rectified.
struct FramePair {
  cv::Mat raw[2], rectified[2];
  cv::Mat sea[2];  // the sea masks of the raw images (255 = the first hit is the sea)
};

// run.json: what, besides scene.json, reproduces this run.
void WriteRunJson(const fs::path& file, const SynthOptions& o, double exposure, double sea_fraction) {
  nlohmann::json run;
  run["software"] = std::string("whvs ") + WHVS_VERSION;
  run["frames"] = o.frames;
  run["fps"] = o.fps;
  run["t0_s"] = o.t0;
  run["exposure"] = exposure;
  if (o.images) run["region_sea_fraction"] = sea_fraction;  // of cam0's region pixels, mean over the frames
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

// One run of `whvs synth`: the scene's geometry, grid, sea and renderer, and the stages that
// write <out>.partial frame by frame.
class SynthRun {
 public:
  explicit SynthRun(const SynthOptions& o)
      : o_(o),
        scene_(o.scene),
        geometry_(BuildSceneGeometry(scene_)),
        rect_(ComputeRectification(geometry_.rig, 0.0)),
        grid_(MakeSeaGrid(scene_, geometry_)),  // also validates the region
        sea_(scene_.flat_sea ? nullptr : std::make_unique<SeaSurface>(scene_.sea)),
        renderer_(scene_, geometry_, rect_),
        region_(scene_.region.u0, scene_.region.v0, scene_.region.u1 - scene_.region.u0,
                scene_.region.v1 - scene_.region.v0),
        occlude_(scene_.occlusion.pattern != "none" && scene_.occlusion.ratio > 0) {}

  SynthSummary Run();

 private:
  // All frames; the image files of each frame are written by *pending in the background.
  DisparityStats RenderFrames(const fs::path& partial, const GroundTruthFiles& gt, std::future<void>* pending);
  // Renders (and occludes) the pair of frame i at time t and rectifies it.
  FramePair RenderPair(const fs::path& partial, int i, double t, WriteJobs* jobs);
  // Disparity, eta and velocities of frame i; the frame-0 ground-truth previews.
  void WriteGroundTruthFrame(const fs::path& partial, int i, double t, const GroundTruthFiles& gt,
                             std::vector<float>* field, DisparityStats* stats, WriteJobs* jobs);
  // Linear velocities of the current time at the depth levels, as frame i (time tv) of gt/velocity.nc.
  void WriteVelocityFrame(int i, const std::vector<double>& tv, NetcdfWriter& nc, size_t cells);
  // preview/eta_000000.png from eta on the grid.
  void WriteEtaPreview(const fs::path& file, const std::vector<float>& field) const;
  // preview/pair_000000.png and preview/rectified_000000.png.
  static void WritePairPreviews(const fs::path& preview_dir, const FramePair& pair);

  const SynthOptions& o_;
  const Scene& scene_;
  const SceneGeometry geometry_;
  const Rectification rect_;
  const SeaGrid grid_;
  const std::unique_ptr<SeaSurface> sea_;  // null for the flat sea
  StereoRenderer renderer_;
  const cv::Rect region_;
  const bool occlude_;
};

SynthSummary SynthRun::Run() {
  // Everything goes to <out>.partial, renamed to <out> when complete.
  const fs::path out = NormalizePath(o_.out);
  const fs::path partial = MakePartialFolder(out, "synth");
  const char* dirs[] = {"config",       "cam0",     "cam1",        "rectified/cam0", "rectified/cam1",
                        "gt/disparity", "gt/valid", "gt/sea/cam0", "gt/sea/cam1",    "masks/cam0",
                        "masks/cam1",   "preview"};
  for (const char* d : dirs) fs::create_directories(partial / d);

  SynthSummary summary;
  std::future<void> pending;  // background writes of the previous frame
  const auto t_start = std::chrono::steady_clock::now();
  try {
    WriteWassCalibration(geometry_.rig, partial / "config");
    const nlohmann::json sj = SceneToJson(scene_);
    WriteJson(partial / "scene.json", sj);
    GroundTruthFiles gt;
    if (o_.ground_truth)
      gt = OpenGroundTruthFiles(partial / "gt", o_.velocity, grid_, scene_.velocity_depths, o_.fps,
                                geometry_.rig.Baseline(), sj, !scene_.objects.empty());
    const DisparityStats stats = RenderFrames(partial, gt, &pending);
    summary.sea_fraction = o_.images ? stats.sea_sum / o_.frames : 0;
    WriteRunJson(partial / "run.json", o_, renderer_.exposure(), summary.sea_fraction);
    if (gt.eta) gt.eta->Close();
    if (gt.velocity) gt.velocity->Close();
    if (o_.ground_truth) summary.realized_hm0 = WriteSpectrumJson(partial / "gt" / "spectrum.json", scene_, sea_.get());
    summary.disparity_min = stats.dmin;
    summary.disparity_max = stats.dmax;
    summary.valid_fraction = o_.ground_truth ? stats.valid_sum / o_.frames : 0;
  } catch (...) {
    if (pending.valid()) pending.wait();  // let the background writes finish before cleaning up
    std::error_code ec;
    fs::remove_all(partial, ec);
    throw;
  }
  RemoveUnusedFolders(partial, o_, occlude_);
  ReplaceFolder(partial, out);
  summary.frames = o_.frames;
  summary.images = o_.images;
  summary.ground_truth = o_.ground_truth;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  summary.seconds_per_pair = summary.seconds / o_.frames;
  summary.grid_nx = int(grid_.x.size());
  summary.grid_ny = int(grid_.y.size());
  summary.grid_x_min = grid_.x.front(), summary.grid_x_max = grid_.x.back();
  summary.grid_y_min = grid_.y.front(), summary.grid_y_max = grid_.y.back();
  return summary;
}

DisparityStats SynthRun::RenderFrames(const fs::path& partial, const GroundTruthFiles& gt,
                                      std::future<void>* pending) {
  DisparityStats stats;
  Progress progress("synth", o_.frames, "pairs");
  std::vector<float> field(grid_.x.size() * grid_.y.size());
  for (int i = 0; i < o_.frames; ++i) {
    // The image files of frame i are encoded and written in the background while frame
    // i + 1 renders (one frame in flight; NetCDF stays on this thread).
    WriteJobs jobs;
    const double t = o_.t0 + i / o_.fps;
    if (sea_) sea_->SetTime(t);
    const FramePair pair = RenderPair(partial, i, t, &jobs);
    if (o_.images) stats.AddSea(pair.sea[0], region_);
    if (o_.ground_truth) WriteGroundTruthFrame(partial, i, t, gt, &field, &stats, &jobs);
    if (i == 0 && o_.preview && o_.images) WritePairPreviews(partial / "preview", pair);
    if (pending->valid()) pending->get();  // rethrows a failed write
    *pending = std::async(std::launch::async, [jobs = std::move(jobs)] {
      for (const auto& job : jobs) job();
    });
    progress.Advance();
  }
  if (pending->valid()) pending->get();
  progress.Finish();
  return stats;
}

FramePair SynthRun::RenderPair(const fs::path& partial, int i, double t, WriteJobs* jobs) {
  FramePair p;
  for (int cam = 0; cam < 2 && o_.images; ++cam) {
    p.raw[cam] = renderer_.Render(sea_.get(), cam, i, t);
    p.sea[cam] = renderer_.last_sea_mask(cam);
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
    jobs->push_back([=] { WriteImage(partial / "rectified/cam0" / FrameName(i, "png"), r0); });
    jobs->push_back([=] { WriteImage(partial / "rectified/cam1" / FrameName(i, "png"), r1); });
  }
  return p;
}

void SynthRun::WriteGroundTruthFrame(const fs::path& partial, int i, double t, const GroundTruthFiles& gt,
                                     std::vector<float>* field, DisparityStats* stats, WriteJobs* jobs) {
  const int nx = int(grid_.x.size()), ny = int(grid_.y.size());
  cv::Mat disparity, valid;
  if (o_.images) {
    renderer_.GroundTruthDisparity(sea_.get(), &disparity, &valid);
    jobs->push_back([=] { WritePfm(partial / "gt/disparity" / FrameName(i, "pfm"), disparity); });
    jobs->push_back([=] { WriteImage(partial / "gt/valid" / FrameName(i, "png"), valid); });
  }
  stats->Add(disparity, region_, o_.images);
  // eta on the grid
  float* eta = field->data();
#pragma omp parallel for schedule(static)
  for (int j = 0; j < ny; ++j)
    for (int k = 0; k < nx; ++k) eta[size_t(j) * nx + k] = sea_ ? float(sea_->Height(grid_.x[k], grid_.y[j])) : 0.f;
  const std::vector<double> tv{t - o_.t0};
  WriteEtaFrame(*gt.eta, size_t(i), tv[0], size_t(ny), size_t(nx), field->data());
  if (gt.velocity) WriteVelocityFrame(i, tv, *gt.velocity, field->size());
  if (i == 0 && o_.preview) {
    if (o_.images) {
      double lo = 0, hi = 0;
      cv::minMaxLoc(disparity, &lo, &hi, nullptr, nullptr, valid);
      cv::Mat small;
      cv::resize(ColourMap(disparity, lo, hi), small, cv::Size(), 0.25, 0.25, cv::INTER_AREA);
      WriteImage(partial / "preview/disparity_000000.png", small);
    }
    WriteEtaPreview(partial / "preview/eta_000000.png", *field);
  }
}

void SynthRun::WriteVelocityFrame(int i, const std::vector<double>& tv, NetcdfWriter& nc, size_t cells) {
  const int nx = int(grid_.x.size()), ny = int(grid_.y.size());
  const std::vector<double>& depths = scene_.velocity_depths;
  if (sea_) sea_->PrepareVelocities(depths);
  nc.WriteSlab("time", {size_t(i)}, {1}, tv.data());
  std::vector<float> uu(cells), vv(cells), ww(cells);
  for (int z = 0; z < int(depths.size()); ++z) {
#pragma omp parallel for schedule(static)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < nx; ++k) {
        const Velocity vel = sea_ ? sea_->EvaluateVelocity(grid_.x[k], grid_.y[j], depths[z]) : Velocity{};
        const size_t q = size_t(j) * nx + k;
        uu[q] = float(vel.u), vv[q] = float(vel.v), ww[q] = float(vel.w);
      }
    const std::vector<size_t> start{size_t(i), size_t(z), 0, 0}, count{1, 1, size_t(ny), size_t(nx)};
    nc.WriteSlab("u", start, count, uu.data());
    nc.WriteSlab("v", start, count, vv.data());
    nc.WriteSlab("w", start, count, ww.data());
  }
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
  if (o.threads > 0) omp_set_num_threads(o.threads);
  SynthRun run(o);
  return run.Run();
}

}  // namespace whvs
