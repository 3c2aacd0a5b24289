#include "whvs/pipeline/occlusion_study.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/core/logging.h"
#include "whvs/eval/occlusion.h"
#include "whvs/io/figure.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/pipeline/reconstruct.h"
#include "whvs/pipeline/synth_sequence.h"
#include "whvs/synth/occlusion.h"
#include "whvs/synth/scene.h"
#ifdef WHVS_HAVE_MODEL
#include "whvs/stereo/whvs_estimator.h"
#endif

namespace whvs {
namespace fs = std::filesystem;

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

bool Contains(const std::vector<double>& v, double x) {
  return std::any_of(v.begin(), v.end(), [&](double y) { return std::fabs(x - y) < 1e-9; });
}

// Sorted, unique, with 0.
std::vector<double> RatioList(std::vector<double> r) {
  r.push_back(0.0);
  std::sort(r.begin(), r.end());
  std::vector<double> out;
  for (double x : r)
    if (out.empty() || std::fabs(x - out.back()) > 1e-9) out.push_back(x);
  return out;
}

std::string RatioName(double ratio) {
  char b[16];
  std::snprintf(b, sizeof(b), "%04.1f", 100 * ratio);
  return b;
}

std::string FrameFile(int i) {
  char b[32];
  std::snprintf(b, sizeof(b), "%06d.png", i);
  return b;
}

nlohmann::json ToJson(const AreaError& e) {
  auto num = [](double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); };
  return {{"mean_abs_m", num(e.mean_abs)}, {"rmse_m", num(e.rmse)}, {"bias_m", num(e.bias)},
          {"samples", e.samples}, {"coverage", num(e.coverage)}};
}

double Num(const nlohmann::json& j) { return j.is_number() ? double(j) : kNaN; }

// The exact surface on the grid and which footprint nodes each camera sees where.
struct Truth {
  std::vector<double> x, y;
  int nt = 0, ny = 0, nx = 0;
  std::vector<float> eta;          // (nt, ny, nx)
  std::vector<uint8_t> domain;     // (nt, ny, nx): footprint node with a finite truth
  // Pixel of each node's exact point in the raw images, (nt, ny, nx); -1 = not in the image.
  std::vector<cv::Point> px0, px1;
};

Truth ReadTruth(const fs::path& gt, const SceneGeometry& geometry) {
  Truth t;
  NetcdfReader r(gt);
  t.x = r.ReadDouble("x");
  t.y = r.ReadDouble("y");
  t.eta = r.ReadFloat("eta");
  const std::vector<double> valid = r.ReadDouble("valid");
  t.nx = int(t.x.size()), t.ny = int(t.y.size());
  t.nt = int(t.eta.size() / (size_t(t.nx) * t.ny));
  const size_t n2 = size_t(t.nx) * t.ny, n = t.eta.size();
  t.domain.assign(n, 0);
  t.px0.assign(n, cv::Point(-1, -1));
  t.px1.assign(n, cv::Point(-1, -1));
  auto project = [](const Camera& cam, const Rigid3& cam_from_sea, const Eigen::Vector3d& p) {
    const Eigen::Vector3d pc = cam_from_sea * p;
    if (pc.z() <= 0) return cv::Point(-1, -1);
    const Eigen::Vector2d q = cam.Project(pc);
    const int u = int(std::lround(q.x())), v = int(std::lround(q.y()));
    if (u < 0 || v < 0 || u >= cam.width || v >= cam.height) return cv::Point(-1, -1);
    return cv::Point(u, v);
  };
  for (int k = 0; k < t.nt; ++k)
    for (int j = 0; j < t.ny; ++j)
      for (int i = 0; i < t.nx; ++i) {
        const size_t q = size_t(k) * n2 + size_t(j) * t.nx + i;
        if (!valid[size_t(j) * t.nx + i] || !std::isfinite(t.eta[q])) continue;
        t.domain[q] = 1;
        const Eigen::Vector3d p(t.x[i], t.y[j], t.eta[q]);
        t.px0[q] = project(geometry.rig.cam0, geometry.cam0_from_sea, p);
        t.px1[q] = project(geometry.rig.cam1, geometry.cam1_from_sea, p);
      }
  return t;
}

// Footprint nodes whose exact point lands on a non-zero pixel of mask0 (cam0) or mask1 (cam1).
std::vector<uint8_t> NodesOnMasks(const Truth& t, const cv::Mat& mask0, const cv::Mat& mask1) {
  std::vector<uint8_t> sel(t.domain.size(), 0);
  for (size_t q = 0; q < sel.size(); ++q) {
    if (!t.domain[q]) continue;
    const cv::Point a = t.px0[q], b = t.px1[q];
    sel[q] = (a.x >= 0 && mask0.at<uint8_t>(a)) || (b.x >= 0 && mask1.at<uint8_t>(b));
  }
  return sel;
}

std::vector<uint8_t> AndNot(const std::vector<uint8_t>& domain, const std::vector<uint8_t>& sel) {
  std::vector<uint8_t> out(domain.size());
  for (size_t q = 0; q < out.size(); ++q) out[q] = domain[q] && !sel[q];
  return out;
}

struct RunResult {
  std::vector<float> raw, filled;  // (nt, ny, nx)
  double seconds = 0;
  std::string error;               // why the reconstruction failed (then raw, filled are NaN)
  Plane plane;                     // the sea plane used (cam0 frame)
};

}  // namespace

void OcclusionStudyOptions::Check() const {
  WHVS_CHECK(!out.empty(), "--out: an output folder is required");
  CheckOutputFolder(out, {scene_file, model}, overwrite);
  WHVS_CHECK(scene_file.empty() || fs::is_regular_file(scene_file), "--scene: ", scene_file.string(), " not found");
  WHVS_CHECK(scale > 0 && scale <= 1, "--scale: must be in (0, 1], got ", scale);
  WHVS_CHECK(region_fraction > 0.05 && region_fraction <= 1, "--region-fraction: must be in (0.05, 1], got ",
             region_fraction);
  WHVS_CHECK(frames >= 1 && frames <= 1000, "--frames: must be in 1..1000, got ", frames);
  WHVS_CHECK(fps > 0 && std::isfinite(fps), "--fps: must be > 0, got ", fps);
  WHVS_CHECK(!patterns.empty(), "--patterns: at least one of localized, distributed");
  WHVS_CHECK(nn_mask == "unknown" || nn_mask == "known", "--nn-mask: expected unknown or known, got '", nn_mask, "'");
  WHVS_CHECK(nn_mask_paint_radius >= 0, "--nn-mask-paint-radius: must be >= 0, got ", nn_mask_paint_radius);
  WHVS_CHECK(nn_mask_drop_margin >= 0, "--nn-mask-drop-margin: must be >= 0, got ", nn_mask_drop_margin);
  for (const auto& p : patterns)
    WHVS_CHECK(p == "localized" || p == "distributed", "--patterns: expected localized or distributed, got '", p, "'");
  for (const auto* list : {&ratios, &nn_ratios})
    for (double r : *list)
      WHVS_CHECK(std::isfinite(r) && r >= 0 && r <= 0.9, list == &ratios ? "--ratios" : "--nn-ratios",
                 ": each ratio must be in [0, 0.9] (a fraction, 0.15 = 15%), got ", r);
  for (double r : nn_ratios)
    WHVS_CHECK(r == 0 || Contains(ratios, r), "--nn-ratios: ", r, " is not one of --ratios (NN runs a subset of them)");
  WHVS_CHECK(fill_dn >= 0 && fill_dn <= 255, "--fill-dn: must be in 0..255, got ", fill_dn);
  WHVS_CHECK(map_ratio > 0 && map_ratio <= 0.9, "--map-ratio: must be in (0, 0.9], got ", map_ratio);
  WHVS_CHECK(centre_fraction > 0 && centre_fraction < 1, "--centre-fraction: must be in (0, 1), got ", centre_fraction);
  WHVS_CHECK(goal_max_ratio >= 0 && goal_max_ratio <= 0.9, "goal_max_ratio: must be in [0, 0.9]");
  WHVS_CHECK(threads >= 0, "--threads: must be >= 0");
  WHVS_CHECK(plane == "clean" || plane == "fit" || plane == "exact", "--plane: expected clean, fit or exact, got '",
             plane, "'");
#ifndef WHVS_HAVE_MODEL
  WHVS_CHECK(!nn, "study occlusion: this build has no WHVS-Net (libtorch); pass --no-nn for SV only");
#else
  if (nn) (void)WhvsEstimator::ResolveModelPath(model);  // throws naming the missing file
#endif
}

nlohmann::json RunOcclusionStudy(const OcclusionStudyOptions& o) {
  o.Check();
  const auto t_start = std::chrono::steady_clock::now();
  // ---- the scene ----
  Scene scene = ScenePreset(o.preset);
  if (!o.scene_file.empty()) scene = ReadScene(o.scene_file, scene);
  scene.sea.seed = uint64_t(o.sea_seed);
  scene.occlusion = OcclusionOptions();
  if (o.scale != 1.0) {
    const double s = o.scale;
    scene.rig.width = int(scene.rig.width * s);
    scene.rig.height = int(scene.rig.height * s);
    scene.rig.focal_px *= s;
    scene.rig.principal_offset_px *= s;
    if (scene.rig.cx >= 0) scene.rig.cx *= s;
    if (scene.rig.cy >= 0) scene.rig.cy *= s;
    scene.region = {int(scene.region.u0 * s), int(scene.region.u1 * s), int(scene.region.v0 * s),
                    int(scene.region.v1 * s)};
  }
  if (o.region_fraction < 1.0) {
    auto shrink = [&](int a, int b, int* na, int* nb) {
      const double c = 0.5 * (a + b), h = 0.5 * (b - a) * o.region_fraction;
      *na = int(std::lround(c - h)), *nb = int(std::lround(c + h));
    };
    RegionOptions r = scene.region;
    shrink(scene.region.u0, scene.region.u1, &r.u0, &r.u1);
    shrink(scene.region.v0, scene.region.v1, &r.v0, &r.v1);
    scene.region = r;
  }
  scene.Check();
  const cv::Rect region(scene.region.u0, scene.region.v0, scene.region.u1 - scene.region.u0,
                        scene.region.v1 - scene.region.v0);
  WHVS_CHECK(region.width >= 32 && region.height >= 32, "study occlusion: the reconstruction region ", region,
             " is smaller than 32 x 32 px (raise --scale or --region-fraction)");
  const SceneGeometry geometry = BuildSceneGeometry(scene);
  const std::vector<double> sv_ratios = RatioList(o.ratios);
  const std::vector<double> nn_ratios = o.nn ? RatioList(o.nn_ratios.empty() ? o.ratios : o.nn_ratios)
                                             : std::vector<double>{};
  const LogLevel saved_level = GetLogLevel();
  auto say = [&](const std::string& s) {
    if (!o.quiet) std::fprintf(stderr, "study occlusion: %s\n", s.c_str());
  };
#ifdef WHVS_HAVE_MODEL
  const std::string model_path = o.nn ? WhvsEstimator::ResolveModelPath(o.model) : std::string();
#else
  const std::string model_path;
#endif

  nlohmann::json result;
  WriteFolderAtomically(o.out, "study occlusion", [&](const fs::path& partial) {
    SetLogLevel(LogLevel::kWarning);  // the reconstructions' own messages
    struct LevelGuard {
      LogLevel level;
      ~LevelGuard() { SetLogLevel(level); }
    } guard{saved_level};
    const fs::path work = partial / "work";
    fs::create_directories(work);
    fs::create_directories(partial / "masks");
    fs::create_directories(partial / "runs");

    // ---- 1. the clean sequence ----
    SynthOptions so;
    so.scene = scene;
    so.frames = o.frames;
    so.fps = o.fps;
    so.out = work / "clean";
    so.rectified = false;
    so.velocity = false;
    so.preview = false;
    so.threads = o.threads;
    say("rendering " + std::to_string(o.frames) + " pairs of " + o.preset + " (sea seed " +
        std::to_string(o.sea_seed) + ") at " + std::to_string(scene.rig.width) + "x" +
        std::to_string(scene.rig.height) + " px");
    const SynthSummary synth = RunSynth(so);
    const fs::path gt_eta = so.out / "gt" / "eta.nc";
    const Truth truth = ReadTruth(gt_eta, geometry);
    const size_t n2 = size_t(truth.nx) * truth.ny;
    std::vector<cv::Mat> clean[2];
    for (int i = 0; i < o.frames; ++i)
      for (int c = 0; c < 2; ++c) clean[c].push_back(ReadGrayImage(so.out / (c ? "cam1" : "cam0") / FrameFile(i)));
    const cv::Size size = clean[0][0].size();

    // ---- conditions ----
    struct Condition {
      std::string name, pattern;  // pattern: none | localized | distributed | non-overlap
      double ratio = 0;
      cv::Mat occ[2];             // 255 = occluded / not seen (raw geometry)
      std::vector<uint8_t> nodes; // occluded (band for non-overlap) footprint nodes
    };
    std::vector<Condition> conditions;
    {
      Condition c;
      c.name = "clean", c.pattern = "none";
      for (auto& m : c.occ) m = cv::Mat::zeros(size, CV_8UC1);
      conditions.push_back(c);
    }
    for (size_t p = 0; p < o.patterns.size(); ++p) {
      const std::string& pattern = o.patterns[p];
      const uint64_t pattern_id = pattern == "localized" ? 0 : 1;
      for (double r : sv_ratios) {
        if (r == 0) continue;
        Condition c;
        c.name = pattern + "_" + RatioName(r), c.pattern = pattern, c.ratio = r;
        for (int cam = 0; cam < 2; ++cam)
          c.occ[cam] = MakeOcclusionMask(size, region, pattern, r,
                                         uint64_t(o.mask_seed) * 1000003ull + pattern_id * 2 + uint64_t(cam));
        conditions.push_back(c);
      }
    }
    if (o.non_overlap) {
      Condition c;
      c.name = "non-overlap", c.pattern = "non-overlap";
      for (auto& m : c.occ) {
        m = cv::Mat(size, CV_8UC1, cv::Scalar(255));
        m(region).setTo(0);
      }
      conditions.push_back(c);
    }
    // Occluded nodes; non-overlap: the band cam1's crop does not see.
    for (auto& c : conditions) {
      if (c.pattern == "non-overlap") {
        c.nodes.assign(truth.domain.size(), 0);
        for (size_t q = 0; q < c.nodes.size(); ++q) {
          const cv::Point b = truth.px1[q];
          c.nodes[q] = truth.domain[q] && (b.x < 0 || !region.contains(b));
        }
      } else {
        c.nodes = NodesOnMasks(truth, c.occ[0], c.occ[1]);
      }
    }

    // ---- 2. reconstructions ----
    std::optional<Plane> plane;  // of every run but the clean SV one (with "clean")
    if (o.plane == "exact") {
      const Eigen::Vector3d n = geometry.cam0_from_sea.R * Eigen::Vector3d::UnitZ();
      plane = Plane{n, -n.dot(geometry.cam0_from_sea.t)};
    }
    auto reconstruct = [&](const Condition& c, const std::string& method) -> RunResult {
      const auto t0 = std::chrono::steady_clock::now();
      fs::path input = so.out;
      if (c.pattern != "none") {
        input = work / c.name;
        if (!fs::exists(input)) {
          fs::create_directories(input / "cam0");
          fs::create_directories(input / "cam1");
          fs::copy(so.out / "config", input / "config", fs::copy_options::recursive);
          const double fill = c.pattern == "non-overlap" ? 0.0 : o.fill_dn;
          for (int i = 0; i < o.frames; ++i)
            for (int cam = 0; cam < 2; ++cam) {
              cv::Mat img = clean[cam][size_t(i)].clone();
              ApplyOcclusion(&img, c.occ[cam], fill);
              WriteImage(input / (cam ? "cam1" : "cam0") / FrameFile(i), img);
            }
          for (int cam = 0; cam < 2; ++cam)
            WriteImage(input / ("sea_mask_cam" + std::to_string(cam) + ".png"), 255 - c.occ[cam]);
        }
      }
      ReconstructOptions ro;
      ro.input = input;
      ro.out = partial / "runs" / (c.name + "." + method);
      ro.overwrite = true;
      ro.sequence.fps = o.fps;
      ro.grid_like = gt_eta;
      ro.triangulation.region = region;
      ro.threads = o.threads;
      if (method == "SV") {
        ro.disparity.method = "sgbm";
        if (c.pattern != "none") {
          ro.mask = input / "sea_mask_cam0.png";
          ro.mask1 = input / "sea_mask_cam1.png";
        }
      } else {
        ro.disparity.method = "whvs";
        ro.disparity.model = model_path;
        ro.disparity.temporal = o.nn_temporal;
        if (c.pattern != "none" && o.nn_mask == "known") {
          ro.mask = input / "sea_mask_cam0.png";
          ro.mask1 = input / "sea_mask_cam1.png";
          ro.mask_fill = true;
          ro.mask_paint_radius = o.nn_mask_paint_radius;
          ro.mask_cross_fill = o.nn_mask_cross_fill;
          ro.mask_drop_margin = o.nn_mask_drop_margin;
          ro.disparity.key_prior = o.nn_mask_key_prior;
        }
      }
      ro.fixed_plane = plane;
      RunResult r;
      try {
        const ReconstructSummary summary = RunReconstruct(ro);
        if (o.plane == "clean" && !plane) plane = summary.mean_plane;  // the clean SV run comes first
        r.plane = summary.mean_plane;
      } catch (const Error& e) {
        // A reconstruction that fails (e.g. no sea plane from a heavily occluded view) is a
        // result too: no value anywhere. Without the reference there is no study.
        if (c.pattern == "none" && method == "SV") throw;
        r.error = e.what();
        r.raw.assign(truth.eta.size(), std::numeric_limits<float>::quiet_NaN());
        r.filled = r.raw;
        r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        return r;
      }
      NetcdfReader nc(ro.out / "eta.nc");
      r.raw = nc.ReadFloat("eta");
      WHVS_CHECK(r.raw.size() == truth.eta.size(), ro.out.string(), "/eta.nc: ", r.raw.size(),
                 " values, expected the truth's ", truth.eta.size());
      r.filled = r.raw;
      for (int k = 0; k < truth.nt; ++k)
        FillHolesHarmonic(r.filled.data() + size_t(k) * n2, truth.ny, truth.nx, truth.domain.data() + size_t(k) * n2);
      r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return r;
    };

    std::map<std::string, RunResult> runs;  // "name.method"
    int total = 0, done = 0;
    for (const auto& c : conditions) {
      total += 1;  // SV
      if (o.nn && (c.pattern == "none" || c.pattern == "non-overlap" || Contains(nn_ratios, c.ratio))) total += 1;
    }
    for (const auto& c : conditions) {
      for (const std::string method : {"SV", "NN"}) {
        if (method == "NN" && !(o.nn && (c.pattern == "none" || c.pattern == "non-overlap" || Contains(nn_ratios, c.ratio))))
          continue;
        runs[c.name + "." + method] = reconstruct(c, method);
        ++done;
        char b[160];
        const RunResult& rr = runs[c.name + "." + method];
        std::snprintf(b, sizeof(b), "[%d/%d] %s %s: %.1f s", done, total, c.name.c_str(), method.c_str(), rr.seconds);
        say(b + (rr.error.empty() ? std::string() : " (failed: " + rr.error + ")"));
      }
      for (int cam = 0; cam < 2 && c.pattern != "none"; ++cam)
        WriteImage(partial / "masks" / (c.name + "_cam" + std::to_string(cam) + ".png"), c.occ[cam]);
    }
    const RunResult& sv0 = runs.at("clean.SV");

    // ---- 3. metrics ----
    auto metrics = [&](const RunResult& r, const std::vector<uint8_t>& occluded) {
      const std::vector<uint8_t> visible = AndNot(truth.domain, occluded);
      nlohmann::json m;
      const std::pair<const char*, const std::vector<uint8_t>*> areas[] = {
          {"all", &truth.domain}, {"occluded", &occluded}, {"visible", &visible}};
      for (const auto& [name, sel] : areas) {
        m["vs_sv0"][name] = ToJson(CompareOver(r.filled, sv0.raw, *sel));
        m["vs_truth"][name] = ToJson(CompareOver(r.filled, truth.eta, *sel));
        m["raw"]["vs_sv0"][name] = ToJson(CompareOver(r.raw, sv0.raw, *sel));
        m["raw"]["vs_truth"][name] = ToJson(CompareOver(r.raw, truth.eta, *sel));
        m["coverage"][name] = CompareOver(r.raw, truth.eta, *sel).coverage;
      }
      m["seconds"] = r.seconds;
      m["plane"] = {r.plane.n.x(), r.plane.n.y(), r.plane.n.z(), r.plane.d};
      if (!r.error.empty()) m["error"] = r.error;
      return m;
    };
    auto node_fraction = [&](const std::vector<uint8_t>& sel) {
      long a = 0, b = 0;
      for (size_t q = 0; q < sel.size(); ++q) a += truth.domain[q], b += sel[q] && truth.domain[q];
      return a ? double(b) / a : kNaN;
    };
    nlohmann::json rows = nlohmann::json::array();
    for (const auto& pattern : o.patterns)
      for (double r : sv_ratios)
        for (const std::string method : {"SV", "NN"}) {
          const Condition* c = nullptr;
          for (const auto& cc : conditions)
            if ((r == 0 && cc.pattern == "none") || (cc.pattern == pattern && std::fabs(cc.ratio - r) < 1e-9)) c = &cc;
          const auto it = runs.find(c->name + "." + method);
          if (it == runs.end()) continue;
          nlohmann::json row = metrics(it->second, c->nodes);
          row["pattern"] = pattern;
          row["ratio"] = r;
          row["method"] = method;
          row["run"] = "runs/" + c->name + "." + method;
          row["mask_ratio_cam0"] = MaskRatio(c->occ[0], region);
          row["mask_ratio_cam1"] = MaskRatio(c->occ[1], region);
          row["occluded_node_fraction"] = node_fraction(c->nodes);
          rows.push_back(row);
        }

    nlohmann::json non_overlap = nullptr;
    const Condition* nov = nullptr;
    for (const auto& c : conditions)
      if (c.pattern == "non-overlap") nov = &c;
    if (nov) {
      std::vector<uint8_t> centre(truth.domain.size(), 0);
      const double cf = o.centre_fraction;
      const cv::Rect box(int(std::lround(region.x + 0.5 * (1 - cf) * region.width)),
                         int(std::lround(region.y + 0.5 * (1 - cf) * region.height)),
                         int(std::lround(cf * region.width)), int(std::lround(cf * region.height)));
      for (size_t q = 0; q < centre.size(); ++q) centre[q] = truth.domain[q] && box.contains(truth.px0[q]);
      non_overlap["band_node_fraction"] = node_fraction(nov->nodes);
      non_overlap["centre_node_fraction"] = node_fraction(centre);
      non_overlap["centre_box_px"] = {box.x, box.y, box.width, box.height};
      for (const std::string method : {"SV", "NN"}) {
        const auto it = runs.find(nov->name + "." + method);
        if (it == runs.end()) continue;
        nlohmann::json m = metrics(it->second, nov->nodes);
        const AreaError band = CompareOver(it->second.filled, truth.eta, nov->nodes);
        const AreaError mid = CompareOver(it->second.filled, truth.eta, centre);
        const AreaError band_raw = CompareOver(it->second.raw, truth.eta, nov->nodes);
        m["band_vs_truth"] = ToJson(band);
        m["centre_vs_truth"] = ToJson(mid);
        m["band_raw_vs_truth"] = ToJson(band_raw);
        m["band_to_centre_rmse"] = std::isfinite(band.rmse / mid.rmse) ? nlohmann::json(band.rmse / mid.rmse)
                                                                       : nlohmann::json(nullptr);
        m["run"] = "runs/" + nov->name + "." + method;
        non_overlap[method] = m;
      }
    }

    // ---- goals (the issue's) ----
    nlohmann::json goals;
    {
      // NN below SV in mean |η − η_true| over the footprint, for every ratio <= goal_max_ratio
      // (against the truth: against SV without occlusion, SV is 0 at ratio 0 by definition).
      for (const auto& pattern : o.patterns) {
        bool all = true, any = false;
        nlohmann::json by = nlohmann::json::array();
        for (double r : nn_ratios) {
          if (r > o.goal_max_ratio + 1e-9) continue;
          double e[2] = {kNaN, kNaN};
          for (const auto& row : rows)
            if (row["pattern"] == pattern && std::fabs(double(row["ratio"]) - r) < 1e-9)
              e[row["method"] == "NN"] = Num(row["vs_truth"]["all"]["mean_abs_m"]);
          if (!std::isfinite(e[0]) || !std::isfinite(e[1])) continue;
          any = true;
          all = all && e[1] < e[0];
          by.push_back({{"ratio", r}, {"sv_m", e[0]}, {"nn_m", e[1]}, {"nn_below_sv", e[1] < e[0]}});
        }
        goals["nn_below_sv_vs_truth"][pattern] = {{"met", any ? nlohmann::json(all) : nlohmann::json(nullptr)},
                                                   {"up_to_ratio", o.goal_max_ratio}, {"by_ratio", by}};
      }
      if (non_overlap.is_object() && non_overlap.contains("NN")) {
        const double q = Num(non_overlap["NN"]["band_to_centre_rmse"]);
        goals["nn_band_rmse_within_2x_centre"] = {{"met", std::isfinite(q) ? nlohmann::json(q <= 2.0) : nlohmann::json(nullptr)},
                                                  {"band_to_centre_rmse", std::isfinite(q) ? nlohmann::json(q) : nlohmann::json(nullptr)}};
      }
    }

    // ---- 4. figures ----
    nlohmann::json figures = nlohmann::json::array();
    {
      const cv::Scalar sv_colour(180, 90, 20), nn_colour(40, 40, 215);
      auto curves = [&](const std::string& key, const std::string& ylabel, const std::string& title) {
        std::vector<PlotSeries> series;
        for (const std::string method : {"SV", "NN"})
          for (const auto& pattern : o.patterns) {
            PlotSeries s;
            for (const auto& row : rows)
              if (row["method"] == method && row["pattern"] == pattern) {
                const double v = Num(row[key]["all"]["mean_abs_m"]);
                if (std::isfinite(v)) s.x.push_back(100 * double(row["ratio"])), s.y.push_back(1000 * v);
              }
            if (s.x.empty()) continue;
            s.color = method == "SV" ? sv_colour : nn_colour;
            s.dashed = pattern == "distributed";
            s.label = method + "-" + (pattern == "localized" ? "L" : "D");
            series.push_back(s);
          }
        PlotOptions po;
        po.width = 760, po.height = 560;
        po.title = title;
        po.x.label = "occlusion ratio (% of the region)";
        po.y.label = ylabel + ", log scale";
        po.y.log = true;  // the methods' errors differ by orders of magnitude
        po.legend_corner = 1;
        return series.empty() ? cv::Mat() : RenderLinePlot(po, series);
      };
      const cv::Mat a = curves("vs_sv0", "mean |d eta| vs SV without occlusion (mm)", "Fig. 5c  error vs SV (no occlusion)");
      const cv::Mat b = curves("vs_truth", "mean |eta - eta_true| (mm)", "Fig. 5c  error vs exact surface");
      if (!a.empty() && !b.empty()) {
        cv::Mat ab;
        cv::hconcat(a, b, ab);
        WriteImage(partial / "fig5c_error_vs_ratio.png", ab);
        figures.push_back("fig5c_error_vs_ratio.png");
      }

      // Fig. 5d: |Δη| of frame 0, SV and NN, for localized, distributed (at the map ratio)
      // and the non-overlap case.
      double map_r = kNaN;
      const std::vector<double>& pool = o.nn ? nn_ratios : sv_ratios;
      for (double r : pool)
        if (r > 0 && (!std::isfinite(map_r) || std::fabs(r - o.map_ratio) < std::fabs(map_r - o.map_ratio))) map_r = r;
      std::vector<std::pair<std::string, const Condition*>> scen;
      for (const auto& pattern : {std::string("localized"), std::string("distributed")})
        for (const auto& c : conditions)
          if (c.pattern == pattern && std::isfinite(map_r) && std::fabs(c.ratio - map_r) < 1e-9)
            scen.push_back({pattern + " " + RatioName(map_r) + "%", &c});
      if (nov) scen.push_back({"non-overlapping field of view", nov});
      std::vector<std::pair<std::string, std::vector<double>>> maps;  // (name, (ny, nx))
      std::map<std::string, std::vector<double>> all_abs;             // per method
      for (const std::string method : {"SV", "NN"})
        for (const auto& [label, c] : scen) {
          const auto it = runs.find(c->name + "." + method);
          if (it == runs.end()) continue;
          std::vector<double> m(n2, kNaN);
          for (size_t q = 0; q < n2; ++q)
            if (truth.domain[q] && std::isfinite(it->second.filled[q]) && std::isfinite(sv0.raw[q])) {
              m[q] = std::fabs(double(it->second.filled[q]) - sv0.raw[q]);
              all_abs[method].push_back(m[q]);
            }
          maps.push_back({method + ", " + label, m});
        }
      // One colour scale per method (row): the 99th percentile of its |Δη| over its panels.
      std::map<std::string, double> vmax;
      for (auto& [method, v] : all_abs) {
        const size_t k = size_t(0.99 * double(v.size() - 1));
        std::nth_element(v.begin(), v.begin() + long(k), v.end());
        vmax[method] = std::max(1e-3, v[k]);
      }
      if (!maps.empty()) {
        const int cols = int(scen.size());
        std::vector<cv::Mat> rows_img;
        for (size_t k = 0; k < maps.size(); k += size_t(cols)) {
          std::vector<cv::Mat> panels;
          for (size_t m = k; m < k + size_t(cols) && m < maps.size(); ++m) {
            FieldImageOptions fo;
            fo.width = 620, fo.height = 520;
            fo.title = "|d eta| " + maps[m].first;
            fo.colorbar_label = "|d eta| vs SV without occlusion (m)";
            fo.vmin = 0, fo.vmax = vmax.count(maps[m].first.substr(0, 2)) ? vmax[maps[m].first.substr(0, 2)] : NAN;
            std::vector<double> mm(maps[m].second.size());
            std::transform(maps[m].second.begin(), maps[m].second.end(), mm.begin(), [](double v) { return v; });
            panels.push_back(RenderFieldImage(fo, truth.x, truth.y, mm));
          }
          while (int(panels.size()) < cols) panels.push_back(cv::Mat(panels[0].size(), panels[0].type(), cv::Scalar(255, 255, 255)));
          cv::Mat row;
          cv::hconcat(panels, row);
          rows_img.push_back(row);
        }
        cv::Mat grid;
        cv::vconcat(rows_img, grid);
        WriteImage(partial / "fig5d_error_maps.png", grid);
        figures.push_back("fig5d_error_maps.png");

        NetcdfWriter nc(partial / "error_maps.nc");
        nc.AddDimension("y", truth.y.size());
        nc.AddDimension("x", truth.x.size());
        nc.AddVariable("x", NcType::kDouble, {"x"});
        nc.SetAttribute("x", "units", "m");
        nc.SetAttribute("x", "long_name", "sea-frame X");
        nc.AddVariable("y", NcType::kDouble, {"y"});
        nc.SetAttribute("y", "units", "m");
        nc.SetAttribute("y", "long_name", "sea-frame Y");
        auto var_name = [](std::string name) {  // a NetCDF-safe name
          for (char& ch : name)
            if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
          return name;
        };
        std::vector<std::string> names;
        for (const auto& [label, m] : maps) {
          const std::string name = var_name("abs_deta_" + label);
          names.push_back(name);
          nc.AddVariable(name, NcType::kFloat, {"y", "x"});
          nc.SetAttribute(name, "units", "m");
          nc.SetAttribute(name, "long_name", "|eta - eta of SV without occlusion|, frame 0: " + label);
        }
        // The nodes each scenario's metrics call occluded (the band for the non-overlap case).
        std::vector<std::string> mask_names;
        for (const auto& [label, c] : scen) {
          const std::string name = var_name("occluded_" + label);
          mask_names.push_back(name);
          nc.AddVariable(name, NcType::kInt, {"y", "x"});
          nc.SetAttribute(name, "long_name", "1 where the node counts as occluded, frame 0: " + label +
                                                 (c->pattern == "non-overlap" ? " (the band cam1's crop does not see)" : ""));
        }
        nc.SetAttribute("", "title", "WHVS occlusion study: per-node error maps of frame 0 (Fig. 5d)");
        nc.EndDefine();
        nc.Write("x", truth.x);
        nc.Write("y", truth.y);
        for (size_t k = 0; k < maps.size(); ++k) {
          std::vector<float> f(maps[k].second.begin(), maps[k].second.end());
          nc.Write(names[k], f);
        }
        for (size_t k = 0; k < scen.size(); ++k)
          nc.Write(mask_names[k], std::vector<int>(scen[k].second->nodes.begin(), scen[k].second->nodes.begin() + long(n2)));
        nc.Close();
        figures.push_back("error_maps.nc");
      }
    }

    // ---- 5. table ----
    result["study"] = "occlusion";
    result["paper"] = "WHVS-Net Fig. 5";
    result["options"] = {{"preset", o.preset}, {"scene_file", o.scene_file.string()}, {"sea_seed", o.sea_seed},
                         {"scale", o.scale}, {"region_fraction", o.region_fraction}, {"frames", o.frames},
                         {"fps", o.fps}, {"patterns", o.patterns}, {"sv_ratios", sv_ratios},
                         {"nn_ratios", nn_ratios}, {"non_overlap", o.non_overlap}, {"plane", o.plane}, {"nn", o.nn},
                         {"model", model_path}, {"nn_temporal", o.nn_temporal}, {"nn_mask", o.nn_mask},
                         {"nn_mask_paint_radius", o.nn_mask_paint_radius},
                         {"nn_mask_cross_fill", o.nn_mask_cross_fill},
                         {"nn_mask_drop_margin", o.nn_mask_drop_margin},
                         {"nn_mask_key_prior", o.nn_mask_key_prior}, {"mask_seed", o.mask_seed},
                         {"fill_dn", o.fill_dn}, {"map_ratio", o.map_ratio}, {"centre_fraction", o.centre_fraction}};
    result["image_size"] = {size.width, size.height};
    result["region_px"] = {region.x, region.y, region.width, region.height};
    result["grid"] = {{"nx", truth.nx}, {"ny", truth.ny}, {"dx_m", truth.x.size() > 1 ? truth.x[1] - truth.x[0] : 0.0}};
    result["realized_hm0_m"] = synth.realized_hm0;
    result["reference"] = "SV (SGBM, plane prior) of the same sequence without occlusion";
    result["treatment"] = {
        {"SV", "told the masks: no point from a masked cam0 pixel or from a cam0 pixel whose match lands on a masked "
               "cam1 pixel; grid cells without points are holes, filled for the comparisons with the harmonic "
               "interpolant of the surrounding values (\"raw\": the holes left out)"},
        {"NN", o.nn_mask == "known"
                   ? "told the occlusion masks: masked pixels whose match by the sea plane the other view sees show "
                     "that view's pixel (nn_mask_cross_fill), the rest a smooth fill before the network (regions "
                     "holding a disk of nn_mask_paint_radius px painted instead, when > 0), the attention value of "
                     "a masked pixel or of one whose match (by the sea-plane guess) lands on a masked cam1 pixel set "
                     "to the sea-plane guess (nn_mask_key_prior; off: no attention key there), no correlation "
                     "candidate on a masked cam1 pixel, masked pixels left out of the encoders' GroupNorm "
                     "statistics; disparities dropped as SV's (and within nn_mask_drop_margin px of a masked region "
                     "that wide) and holes filled alike (non-overlap: the crop as masks, as SV)"
                   : "not told the masks: WHVS-Net sees the painted (or cropped) images; all its points are used"},
        {"occluded_area", "footprint nodes whose exact surface point projects onto a masked pixel of cam0 or cam1"},
        {"non_overlap", "both raw images cropped to the region (0 outside); band = footprint nodes whose exact point "
                        "projects outside cam1's crop; centre = nodes inside the central centre_fraction of the "
                        "region in cam0"}};
    result["rows"] = rows;
    result["non_overlap"] = non_overlap;
    result["goals"] = goals;
    result["figures"] = figures;
    result["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    WriteJson(partial / "study.json", result);

    auto f = [](const nlohmann::json& v) {
      if (!v.is_number()) return std::string("");
      char b[32];
      std::snprintf(b, sizeof(b), "%.6g", double(v));
      return std::string(b);
    };
    std::ostringstream csv;
    csv << "pattern,ratio_pct,method,mask_ratio_cam0_pct,mask_ratio_cam1_pct,occluded_nodes_pct,"
           "dsv0_mean_abs_all_m,dsv0_mean_abs_occluded_m,dsv0_mean_abs_visible_m,"
           "truth_mean_abs_all_m,truth_mean_abs_occluded_m,truth_mean_abs_visible_m,"
           "truth_rmse_all_m,truth_rmse_occluded_m,truth_rmse_visible_m,coverage_all,coverage_occluded,coverage_visible\n";
    auto csv_row = [&](const std::string& pattern, double ratio_pct, const nlohmann::json& row, double m0, double m1,
                       double occ) {
      csv << pattern << "," << f(ratio_pct) << "," << std::string(row["method"]) << "," << f(m0) << "," << f(m1) << ","
          << f(occ);
      for (const char* k : {"vs_sv0", "vs_truth"})
        for (const char* a : {"all", "occluded", "visible"}) csv << "," << f(row[k][a]["mean_abs_m"]);
      for (const char* a : {"all", "occluded", "visible"}) csv << "," << f(row["vs_truth"][a]["rmse_m"]);
      for (const char* a : {"all", "occluded", "visible"}) csv << "," << f(row["coverage"][a]);
      csv << "\n";
    };
    for (const auto& row : rows)
      csv_row(row["pattern"], 100 * double(row["ratio"]), row, 100 * double(row["mask_ratio_cam0"]),
              100 * double(row["mask_ratio_cam1"]), 100 * double(row["occluded_node_fraction"]));
    if (non_overlap.is_object())
      for (const std::string method : {"SV", "NN"})
        if (non_overlap.contains(method)) {
          nlohmann::json row = non_overlap[method];
          row["method"] = method;
          const double band = 100 * double(non_overlap["band_node_fraction"]);
          csv_row("non-overlap", band, row, kNaN, kNaN, band);
        }
    WriteAtomically(partial / "table.csv", [&](const fs::path& tmp) {
      std::ofstream os(tmp);
      os << csv.str();
      WHVS_CHECK(os.good(), tmp.string(), ": cannot write");
    });
    if (!o.keep_work) fs::remove_all(work);
  });
  return result;
}

std::string FormatOcclusionStudy(const nlohmann::json& r) {
  std::ostringstream s;
  auto mm = [](const nlohmann::json& v) {
    char b[32];
    if (v.is_number())
      std::snprintf(b, sizeof(b), "%7.1f", 1000 * double(v));
    else
      std::snprintf(b, sizeof(b), "%7s", "-");
    return std::string(b);
  };
  if (r.contains("options") && r["options"].contains("nn_mask"))
    s << "NN: occlusion masks " << std::string(r["options"]["nn_mask"]) << " to the network ("
      << (r["options"]["nn_mask"] == "known"
              ? "masked pixels cross-filled or filled, no attention keys or correlation candidates there, their disparities dropped"
              : "painted images only")
      << ")\n";
  s << "pattern      ratio  method  mean|deta| vs SV0 (mm): all occl  visible | vs truth (mm): all occl  visible | coverage occl\n";
  for (const auto& row : r["rows"]) {
    char b[64];
    std::snprintf(b, sizeof(b), "%-11s %5.1f%%  %-6s", std::string(row["pattern"]).c_str(), 100 * double(row["ratio"]),
                  std::string(row["method"]).c_str());
    s << b << "  " << mm(row["vs_sv0"]["all"]["mean_abs_m"]) << mm(row["vs_sv0"]["occluded"]["mean_abs_m"])
      << mm(row["vs_sv0"]["visible"]["mean_abs_m"]) << "             |" << mm(row["vs_truth"]["all"]["mean_abs_m"])
      << mm(row["vs_truth"]["occluded"]["mean_abs_m"]) << mm(row["vs_truth"]["visible"]["mean_abs_m"]) << "         | ";
    const auto& cov = row["coverage"]["occluded"];
    if (cov.is_number()) {
      std::snprintf(b, sizeof(b), "%.2f", double(cov));
      s << b;
    } else {
      s << "-";
    }
    s << "\n";
  }
  if (r["non_overlap"].is_object()) {
    const auto& n = r["non_overlap"];
    char b[200];
    std::snprintf(b, sizeof(b), "non-overlapping field of view: band = %.1f%% of the footprint nodes\n",
                  100 * double(n["band_node_fraction"]));
    s << b;
    for (const std::string method : {"SV", "NN"}) {
      if (!n.contains(method)) continue;
      const auto& m = n[method];
      s << "  " << method << ": RMSE vs truth band" << mm(m["band_vs_truth"]["rmse_m"]) << " mm, centre"
        << mm(m["centre_vs_truth"]["rmse_m"]) << " mm, band/centre ";
      if (m["band_to_centre_rmse"].is_number()) {
        std::snprintf(b, sizeof(b), "%.2f", double(m["band_to_centre_rmse"]));
        s << b;
      } else {
        s << "-";
      }
      std::snprintf(b, sizeof(b), "; coverage in the band %.2f\n",
                    m["coverage"]["occluded"].is_number() ? double(m["coverage"]["occluded"]) : kNaN);
      s << b;
    }
  }
  return s.str();
}

}  // namespace whvs
