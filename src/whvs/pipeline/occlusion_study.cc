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
#include <utility>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/core/logging.h"
#include "whvs/eval/occlusion.h"
#include "whvs/io/figure.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/pipeline/occlusion_study_options.h"
#include "whvs/pipeline/reconstruct.h"
#include "whvs/pipeline/synth_sequence.h"
#include "whvs/synth/occlusion.h"
#include "whvs/synth/scene.h"
#include "whvs/stereo/disparity_method.h"

namespace whvs {
namespace fs = std::filesystem;

namespace {

// The study's two arms: SV, the plane-prior search of the classical method, and NN, the network.
constexpr const char* kSvMethod = "sgbm";
constexpr const char* kNnMethod = "whvs";

// The network's weights file as the reconstructions use it (--model, $WHVS_MODEL or the shipped
// weights); throws naming a missing file.
std::string NnModelPath(const std::string& model) {
  DisparityOptions d;
  d.method = kNnMethod;
  d.whvs.model = model;
  return FindDisparityMethod(kNnMethod).resolve(d).whvs.model;
}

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
  WHVS_CHECK(!nn || HasDisparityMethod(kNnMethod),
             "study occlusion: this build has no WHVS-Net (libtorch); pass --no-nn for SV only");
  if (nn) (void)NnModelPath(model);  // throws naming the missing file
}

namespace {

// ---- the scene ----

// The preset (and scene file) with the held-out sea seed and no occlusion of its own, scaled
// and cut to the central part of its region as the options say.
struct StudyScene {
  Scene scene;
  cv::Rect region;  // the reconstruction region (raw pixels)
  SceneGeometry geometry;
};

// Camera resolution factor s: focal length, principal point and region scaled alike.
void ScaleRig(double s, Scene* scene) {
  scene->rig.width = int(scene->rig.width * s);
  scene->rig.height = int(scene->rig.height * s);
  scene->rig.focal_px *= s;
  scene->rig.principal_offset_px *= s;
  if (scene->rig.cx >= 0) scene->rig.cx *= s;
  if (scene->rig.cy >= 0) scene->rig.cy *= s;
  scene->region = {int(scene->region.u0 * s), int(scene->region.u1 * s), int(scene->region.v0 * s),
                   int(scene->region.v1 * s)};
}

// The central `fraction` of the region (width and height).
RegionOptions ShrinkRegion(const RegionOptions& region, double fraction) {
  auto shrink = [&](int a, int b, int* na, int* nb) {
    const double c = 0.5 * (a + b), h = 0.5 * (b - a) * fraction;
    *na = int(std::lround(c - h)), *nb = int(std::lround(c + h));
  };
  RegionOptions r = region;
  shrink(region.u0, region.u1, &r.u0, &r.u1);
  shrink(region.v0, region.v1, &r.v0, &r.v1);
  return r;
}

StudyScene MakeStudyScene(const OcclusionStudyOptions& o) {
  StudyScene s;
  s.scene = ScenePreset(o.preset);
  if (!o.scene_file.empty()) s.scene = ReadScene(o.scene_file, s.scene);
  s.scene.sea.seed = uint64_t(o.sea_seed);
  s.scene.occlusion = OcclusionOptions();
  if (o.scale != 1.0) ScaleRig(o.scale, &s.scene);
  if (o.region_fraction < 1.0) s.scene.region = ShrinkRegion(s.scene.region, o.region_fraction);
  s.scene.Check();
  const RegionOptions& r = s.scene.region;
  s.region = cv::Rect(r.u0, r.v0, r.u1 - r.u0, r.v1 - r.v0);
  WHVS_CHECK(s.region.width >= 32 && s.region.height >= 32, "study occlusion: the reconstruction region ", s.region,
             " is smaller than 32 x 32 px (raise --scale or --region-fraction)");
  s.geometry = BuildSceneGeometry(s.scene);
  return s;
}

// ---- 1. the clean sequence ----

struct CleanSequence {
  fs::path dir;                    // the `whvs synth` output (cam0/, cam1/, config/, gt/)
  fs::path gt_eta;                 // dir/gt/eta.nc: the exact surface; its grid is every run's grid
  SynthSummary synth;
  Truth truth;
  std::vector<cv::Mat> images[2];  // per camera, per frame (raw geometry)
  cv::Size size;                   // of the raw images
};

// ---- conditions ----

struct Condition {
  std::string name, pattern;  // pattern: none | localized | distributed | non-overlap
  double ratio = 0;
  cv::Mat occ[2];             // 255 = occluded / not seen (raw geometry)
  std::vector<uint8_t> nodes; // occluded (band for non-overlap) footprint nodes
};

Condition CleanCondition(cv::Size size) {
  Condition c;
  c.name = "clean", c.pattern = "none";
  for (auto& m : c.occ) m = cv::Mat::zeros(size, CV_8UC1);
  return c;
}

// One mask per view, seeded per pattern and camera.
Condition PatternCondition(const std::string& pattern, double ratio, cv::Size size, const cv::Rect& region,
                           long long mask_seed) {
  const uint64_t pattern_id = pattern == "localized" ? 0 : 1;
  Condition c;
  c.name = pattern + "_" + RatioName(ratio), c.pattern = pattern, c.ratio = ratio;
  for (int cam = 0; cam < 2; ++cam)
    c.occ[cam] = MakeOcclusionMask(size, region, pattern, ratio,
                                   uint64_t(mask_seed) * 1000003ull + pattern_id * 2 + uint64_t(cam));
  return c;
}

// Both views cropped to the region.
Condition NonOverlapCondition(cv::Size size, const cv::Rect& region) {
  Condition c;
  c.name = "non-overlap", c.pattern = "non-overlap";
  for (auto& m : c.occ) {
    m = cv::Mat(size, CV_8UC1, cv::Scalar(255));
    m(region).setTo(0);
  }
  return c;
}

// Occluded nodes; non-overlap: the band cam1's crop does not see.
std::vector<uint8_t> ConditionNodes(const Condition& c, const Truth& truth, const cv::Rect& region) {
  if (c.pattern != "non-overlap") return NodesOnMasks(truth, c.occ[0], c.occ[1]);
  std::vector<uint8_t> nodes(truth.domain.size(), 0);
  for (size_t q = 0; q < nodes.size(); ++q) {
    const cv::Point b = truth.px1[q];
    nodes[q] = truth.domain[q] && (b.x < 0 || !region.contains(b));
  }
  return nodes;
}

// clean, then each pattern's ratios > 0, then (with non_overlap) the non-overlap case.
std::vector<Condition> BuildConditions(const OcclusionStudyOptions& o, const std::vector<double>& sv_ratios,
                                       const cv::Rect& region, const CleanSequence& clean) {
  std::vector<Condition> conditions;
  conditions.push_back(CleanCondition(clean.size));
  for (const std::string& pattern : o.patterns)
    for (double r : sv_ratios)
      if (r != 0) conditions.push_back(PatternCondition(pattern, r, clean.size, region, o.mask_seed));
  if (o.non_overlap) conditions.push_back(NonOverlapCondition(clean.size, region));
  for (auto& c : conditions) c.nodes = ConditionNodes(c, clean.truth, region);
  return conditions;
}

// The first condition with this pattern and ratio; ratio 0 is the clean one.
const Condition* FindCondition(const std::vector<Condition>& conditions, const std::string& pattern, double ratio) {
  const Condition* c = nullptr;
  for (const auto& cc : conditions)
    if ((ratio == 0 && cc.pattern == "none") || (cc.pattern == pattern && std::fabs(cc.ratio - ratio) < 1e-9)) c = &cc;
  return c;
}

const Condition* NonOverlap(const std::vector<Condition>& conditions) {
  const Condition* nov = nullptr;
  for (const auto& c : conditions)
    if (c.pattern == "non-overlap") nov = &c;
  return nov;
}

// ---- 2. reconstructions ----

// The reconstruction of one condition by one method: the grid as read and with its holes filled.
struct RunResult {
  std::vector<float> raw, filled;  // (nt, ny, nx)
  double seconds = 0;
  std::string error;               // why the reconstruction failed (then raw, filled are NaN)
  Plane plane;                     // the sea plane used (cam0 frame)
};

using Runs = std::map<std::string, RunResult>;  // "name.method"

std::string RunName(const Condition& c, const std::string& method) { return c.name + "." + method; }

// The read grid and its copy with the holes of each frame filled (FillHolesHarmonic).
RunResult ReadRun(const fs::path& eta_nc, const Truth& truth) {
  RunResult r;
  NetcdfReader nc(eta_nc);
  r.raw = nc.ReadFloat("eta");
  WHVS_CHECK(r.raw.size() == truth.eta.size(), eta_nc.string(), ": ", r.raw.size(), " values, expected the truth's ",
             truth.eta.size());
  r.filled = r.raw;
  const size_t n2 = size_t(truth.nx) * truth.ny;
  for (int k = 0; k < truth.nt; ++k)
    FillHolesHarmonic(r.filled.data() + size_t(k) * n2, truth.ny, truth.nx, truth.domain.data() + size_t(k) * n2);
  return r;
}

// ---- 3. metrics ----

// A run against SV without occlusion and against the exact surface over the footprint ("all"),
// the occluded nodes and the rest of the footprint ("visible"), hole-filled and raw.
nlohmann::json CaseMetrics(const RunResult& r, const RunResult& sv0, const Truth& truth,
                           const std::vector<uint8_t>& occluded) {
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
}

// The fraction of the footprint nodes that sel holds.
double NodeFraction(const Truth& truth, const std::vector<uint8_t>& sel) {
  long a = 0, b = 0;
  for (size_t q = 0; q < sel.size(); ++q) a += truth.domain[q], b += sel[q] && truth.domain[q];
  return a ? double(b) / a : kNaN;
}

// One row per (pattern, ratio, method) that ran.
nlohmann::json TableRows(const OcclusionStudyOptions& o, const std::vector<double>& sv_ratios,
                         const std::vector<Condition>& conditions, const Runs& runs, const Truth& truth,
                         const cv::Rect& region) {
  const RunResult& sv0 = runs.at("clean.SV");
  nlohmann::json rows = nlohmann::json::array();
  for (const auto& pattern : o.patterns)
    for (double r : sv_ratios)
      for (const std::string method : {"SV", "NN"}) {
        const Condition* c = FindCondition(conditions, pattern, r);
        const auto it = runs.find(RunName(*c, method));
        if (it == runs.end()) continue;
        nlohmann::json row = CaseMetrics(it->second, sv0, truth, c->nodes);
        row["pattern"] = pattern;
        row["ratio"] = r;
        row["method"] = method;
        row["run"] = "runs/" + RunName(*c, method);
        row["mask_ratio_cam0"] = MaskRatio(c->occ[0], region);
        row["mask_ratio_cam1"] = MaskRatio(c->occ[1], region);
        row["occluded_node_fraction"] = NodeFraction(truth, c->nodes);
        rows.push_back(row);
      }
  return rows;
}

// The non-overlap case: band (nov.nodes) and centre errors against the truth per method.
nlohmann::json NonOverlapMetrics(const Condition& nov, double centre_fraction, const Runs& runs, const Truth& truth,
                                 const cv::Rect& region) {
  const RunResult& sv0 = runs.at("clean.SV");
  nlohmann::json non_overlap = nullptr;
  std::vector<uint8_t> centre(truth.domain.size(), 0);
  const double cf = centre_fraction;
  const cv::Rect box(int(std::lround(region.x + 0.5 * (1 - cf) * region.width)),
                     int(std::lround(region.y + 0.5 * (1 - cf) * region.height)),
                     int(std::lround(cf * region.width)), int(std::lround(cf * region.height)));
  for (size_t q = 0; q < centre.size(); ++q) centre[q] = truth.domain[q] && box.contains(truth.px0[q]);
  non_overlap["band_node_fraction"] = NodeFraction(truth, nov.nodes);
  non_overlap["centre_node_fraction"] = NodeFraction(truth, centre);
  non_overlap["centre_box_px"] = {box.x, box.y, box.width, box.height};
  for (const std::string method : {"SV", "NN"}) {
    const auto it = runs.find(RunName(nov, method));
    if (it == runs.end()) continue;
    nlohmann::json m = CaseMetrics(it->second, sv0, truth, nov.nodes);
    const AreaError band = CompareOver(it->second.filled, truth.eta, nov.nodes);
    const AreaError mid = CompareOver(it->second.filled, truth.eta, centre);
    const AreaError band_raw = CompareOver(it->second.raw, truth.eta, nov.nodes);
    m["band_vs_truth"] = ToJson(band);
    m["centre_vs_truth"] = ToJson(mid);
    m["band_raw_vs_truth"] = ToJson(band_raw);
    m["band_to_centre_rmse"] = std::isfinite(band.rmse / mid.rmse) ? nlohmann::json(band.rmse / mid.rmse)
                                                                   : nlohmann::json(nullptr);
    m["run"] = "runs/" + RunName(nov, method);
    non_overlap[method] = m;
  }
  return non_overlap;
}

// ---- goals ----

// NN below SV in mean |η − η_true| over the footprint, for every ratio <= goal_max_ratio
// (against the truth: against SV without occlusion, SV is 0 at ratio 0 by definition).
nlohmann::json NnBelowSvGoal(const std::string& pattern, const std::vector<double>& nn_ratios, double goal_max_ratio,
                             const nlohmann::json& rows) {
  bool all = true, any = false;
  nlohmann::json by = nlohmann::json::array();
  for (double r : nn_ratios) {
    if (r > goal_max_ratio + 1e-9) continue;
    double e[2] = {kNaN, kNaN};
    for (const auto& row : rows)
      if (row["pattern"] == pattern && std::fabs(double(row["ratio"]) - r) < 1e-9)
        e[row["method"] == "NN"] = Num(row["vs_truth"]["all"]["mean_abs_m"]);
    if (!std::isfinite(e[0]) || !std::isfinite(e[1])) continue;
    any = true;
    all = all && e[1] < e[0];
    by.push_back({{"ratio", r}, {"sv_m", e[0]}, {"nn_m", e[1]}, {"nn_below_sv", e[1] < e[0]}});
  }
  return {{"met", any ? nlohmann::json(all) : nlohmann::json(nullptr)}, {"up_to_ratio", goal_max_ratio}, {"by_ratio", by}};
}

nlohmann::json Goals(const OcclusionStudyOptions& o, const std::vector<double>& nn_ratios, const nlohmann::json& rows,
                     const nlohmann::json& non_overlap) {
  nlohmann::json goals;
  for (const auto& pattern : o.patterns)
    goals["nn_below_sv_vs_truth"][pattern] = NnBelowSvGoal(pattern, nn_ratios, o.goal_max_ratio, rows);
  if (non_overlap.is_object() && non_overlap.contains("NN")) {
    const double q = Num(non_overlap["NN"]["band_to_centre_rmse"]);
    goals["nn_band_rmse_within_2x_centre"] = {{"met", std::isfinite(q) ? nlohmann::json(q <= 2.0) : nlohmann::json(nullptr)},
                                              {"band_to_centre_rmse", std::isfinite(q) ? nlohmann::json(q) : nlohmann::json(nullptr)}};
  }
  return goals;
}

// ---- 4. figures ----

// Fig. 5c panel: rows' mean error (row[key]["all"]) against the ratio, SV and NN per pattern;
// empty when no row has a finite value.
cv::Mat ErrorCurves(const std::vector<std::string>& patterns, const nlohmann::json& rows, const std::string& key,
                    const std::string& ylabel, const std::string& title) {
  const cv::Scalar sv_colour(180, 90, 20), nn_colour(40, 40, 215);
  std::vector<PlotSeries> series;
  for (const std::string method : {"SV", "NN"})
    for (const auto& pattern : patterns) {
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
}

// Fig. 5c (both panels side by side) when both have curves; returns whether it was written.
bool WriteErrorVsRatio(const std::vector<std::string>& patterns, const nlohmann::json& rows, const fs::path& png) {
  const cv::Mat a =
      ErrorCurves(patterns, rows, "vs_sv0", "mean |d eta| vs SV without occlusion (mm)", "Fig. 5c  error vs SV (no occlusion)");
  const cv::Mat b = ErrorCurves(patterns, rows, "vs_truth", "mean |eta - eta_true| (mm)", "Fig. 5c  error vs exact surface");
  if (a.empty() || b.empty()) return false;
  cv::Mat ab;
  cv::hconcat(a, b, ab);
  WriteImage(png, ab);
  return true;
}

// The ratio > 0 of the Fig. 5d maps: the one of pool nearest to map_ratio (NaN if none).
double MapRatio(const std::vector<double>& pool, double map_ratio) {
  double map_r = kNaN;
  for (double r : pool)
    if (r > 0 && (!std::isfinite(map_r) || std::fabs(r - map_ratio) < std::fabs(map_r - map_ratio))) map_r = r;
  return map_r;
}

// A column of Fig. 5d.
struct MapScenario {
  std::string label;
  const Condition* condition;
};

// Localized and distributed at map_r, and the non-overlap case (nov, may be null).
std::vector<MapScenario> MapScenarios(const std::vector<Condition>& conditions, double map_r, const Condition* nov) {
  std::vector<MapScenario> scen;
  for (const auto& pattern : {std::string("localized"), std::string("distributed")})
    for (const auto& c : conditions)
      if (c.pattern == pattern && std::isfinite(map_r) && std::fabs(c.ratio - map_r) < 1e-9)
        scen.push_back({pattern + " " + RatioName(map_r) + "%", &c});
  if (nov) scen.push_back({"non-overlapping field of view", nov});
  return scen;
}

// |Δη| of frame 0 of one run, (ny, nx); NaN off the footprint and where either grid has none.
struct ErrorMap {
  std::string method, label;  // label: "SV, <scenario>"
  std::vector<double> values;
};

// Per method (SV first), per scenario that ran.
std::vector<ErrorMap> ErrorMaps(const std::vector<MapScenario>& scen, const Runs& runs, const Truth& truth) {
  const RunResult& sv0 = runs.at("clean.SV");
  const size_t n2 = size_t(truth.nx) * truth.ny;
  std::vector<ErrorMap> maps;
  for (const std::string method : {"SV", "NN"})
    for (const auto& s : scen) {
      const auto it = runs.find(RunName(*s.condition, method));
      if (it == runs.end()) continue;
      std::vector<double> m(n2, kNaN);
      for (size_t q = 0; q < n2; ++q)
        if (truth.domain[q] && std::isfinite(it->second.filled[q]) && std::isfinite(sv0.raw[q]))
          m[q] = std::fabs(double(it->second.filled[q]) - sv0.raw[q]);
      maps.push_back({method, method + ", " + s.label, m});
    }
  return maps;
}

// One colour scale per method (row): the 99th percentile of its |Δη| over its panels.
std::map<std::string, double> ColourScales(const std::vector<ErrorMap>& maps) {
  std::map<std::string, std::vector<double>> all_abs;
  for (const auto& m : maps)
    for (double v : m.values)
      if (std::isfinite(v)) all_abs[m.method].push_back(v);
  std::map<std::string, double> vmax;
  for (auto& [method, v] : all_abs) {
    const size_t k = size_t(0.99 * double(v.size() - 1));
    std::nth_element(v.begin(), v.begin() + long(k), v.end());
    vmax[method] = std::max(1e-3, v[k]);
  }
  return vmax;
}

// Fig. 5d: the maps in rows of `cols` panels (the last row padded white).
cv::Mat ErrorMapFigure(const std::vector<ErrorMap>& maps, int cols, const Truth& truth) {
  const std::map<std::string, double> vmax = ColourScales(maps);
  std::vector<cv::Mat> rows_img;
  for (size_t k = 0; k < maps.size(); k += size_t(cols)) {
    std::vector<cv::Mat> panels;
    for (size_t m = k; m < k + size_t(cols) && m < maps.size(); ++m) {
      FieldImageOptions fo;
      fo.width = 620, fo.height = 520;
      fo.title = "|d eta| " + maps[m].label;
      fo.colorbar_label = "|d eta| vs SV without occlusion (m)";
      const auto it = vmax.find(maps[m].method);
      fo.vmin = 0, fo.vmax = it != vmax.end() ? it->second : kNaN;
      panels.push_back(RenderFieldImage(fo, truth.x, truth.y, maps[m].values));
    }
    while (int(panels.size()) < cols) panels.push_back(cv::Mat(panels[0].size(), panels[0].type(), cv::Scalar(255, 255, 255)));
    cv::Mat row;
    cv::hconcat(panels, row);
    rows_img.push_back(row);
  }
  cv::Mat grid;
  cv::vconcat(rows_img, grid);
  return grid;
}

std::string NetcdfName(std::string name) {  // a NetCDF-safe name
  for (char& ch : name)
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  return name;
}

// error_maps.nc: the maps and, per scenario, the nodes its metrics call occluded (frame 0).
void WriteErrorMapsNetcdf(const fs::path& path, const std::vector<ErrorMap>& maps,
                          const std::vector<MapScenario>& scen, const Truth& truth) {
  const size_t n2 = size_t(truth.nx) * truth.ny;
  NetcdfWriter nc(path);
  nc.AddDimension("y", truth.y.size());
  nc.AddDimension("x", truth.x.size());
  nc.AddVariable("x", NcType::kDouble, {"x"});
  nc.SetAttribute("x", "units", "m");
  nc.SetAttribute("x", "long_name", "sea-frame X");
  nc.AddVariable("y", NcType::kDouble, {"y"});
  nc.SetAttribute("y", "units", "m");
  nc.SetAttribute("y", "long_name", "sea-frame Y");
  std::vector<std::string> names;
  for (const auto& m : maps) {
    const std::string name = NetcdfName("abs_deta_" + m.label);
    names.push_back(name);
    nc.AddVariable(name, NcType::kFloat, {"y", "x"});
    nc.SetAttribute(name, "units", "m");
    nc.SetAttribute(name, "long_name", "|eta - eta of SV without occlusion|, frame 0: " + m.label);
  }
  // The nodes each scenario's metrics call occluded (the band for the non-overlap case).
  std::vector<std::string> mask_names;
  for (const auto& s : scen) {
    const std::string name = NetcdfName("occluded_" + s.label);
    mask_names.push_back(name);
    nc.AddVariable(name, NcType::kInt, {"y", "x"});
    nc.SetAttribute(name, "long_name", "1 where the node counts as occluded, frame 0: " + s.label +
                                           (s.condition->pattern == "non-overlap" ? " (the band cam1's crop does not see)" : ""));
  }
  nc.SetAttribute("", "title", "WHVS occlusion study: per-node error maps of frame 0 (Fig. 5d)");
  nc.EndDefine();
  nc.Write("x", truth.x);
  nc.Write("y", truth.y);
  for (size_t k = 0; k < maps.size(); ++k) nc.Write(names[k], std::vector<float>(maps[k].values.begin(), maps[k].values.end()));
  for (size_t k = 0; k < scen.size(); ++k) {
    const std::vector<uint8_t>& nodes = scen[k].condition->nodes;
    nc.Write(mask_names[k], std::vector<int>(nodes.begin(), nodes.begin() + long(n2)));
  }
  nc.Close();
}

// ---- 5. study.json and table.csv ----

nlohmann::json OptionsJson(const OcclusionStudyOptions& o, const std::vector<double>& sv_ratios,
                           const std::vector<double>& nn_ratios, const std::string& model_path) {
  return {{"preset", o.preset}, {"scene_file", o.scene_file.string()}, {"sea_seed", o.sea_seed},
          {"scale", o.scale}, {"region_fraction", o.region_fraction}, {"frames", o.frames},
          {"fps", o.fps}, {"patterns", o.patterns}, {"sv_ratios", sv_ratios},
          {"nn_ratios", nn_ratios}, {"non_overlap", o.non_overlap}, {"plane", o.plane}, {"nn", o.nn},
          {"model", model_path}, {"nn_temporal", o.nn_temporal}, {"nn_mask", o.nn_mask},
          {"nn_mask_paint_radius", o.nn_mask_paint_radius},
          {"nn_mask_cross_fill", o.nn_mask_cross_fill},
          {"nn_mask_drop_margin", o.nn_mask_drop_margin},
          {"nn_mask_key_prior", o.nn_mask_key_prior}, {"mask_seed", o.mask_seed},
          {"fill_dn", o.fill_dn}, {"map_ratio", o.map_ratio}, {"centre_fraction", o.centre_fraction}};
}

// How each method treats the masked pixels, and what the areas are.
nlohmann::json TreatmentJson(const std::string& nn_mask) {
  return {
      {"SV", "told the masks: no point from a masked cam0 pixel or from a cam0 pixel whose match lands on a masked "
             "cam1 pixel; grid cells without points are holes, filled for the comparisons with the harmonic "
             "interpolant of the surrounding values (\"raw\": the holes left out)"},
      {"NN", nn_mask == "known"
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
}

std::string CsvNumber(const nlohmann::json& v) {
  if (!v.is_number()) return std::string("");
  char b[32];
  std::snprintf(b, sizeof(b), "%.6g", double(v));
  return std::string(b);
}

void CsvRow(const std::string& pattern, double ratio_pct, const nlohmann::json& row, double m0, double m1, double occ,
            std::ostream& csv) {
  csv << pattern << "," << CsvNumber(ratio_pct) << "," << std::string(row["method"]) << "," << CsvNumber(m0) << ","
      << CsvNumber(m1) << "," << CsvNumber(occ);
  for (const char* k : {"vs_sv0", "vs_truth"})
    for (const char* a : {"all", "occluded", "visible"}) csv << "," << CsvNumber(row[k][a]["mean_abs_m"]);
  for (const char* a : {"all", "occluded", "visible"}) csv << "," << CsvNumber(row["vs_truth"][a]["rmse_m"]);
  for (const char* a : {"all", "occluded", "visible"}) csv << "," << CsvNumber(row["coverage"][a]);
  csv << "\n";
}

// table.csv: the rows, then the non-overlap case per method (ratio = band node fraction).
std::string TableCsv(const nlohmann::json& rows, const nlohmann::json& non_overlap) {
  std::ostringstream csv;
  csv << "pattern,ratio_pct,method,mask_ratio_cam0_pct,mask_ratio_cam1_pct,occluded_nodes_pct,"
         "dsv0_mean_abs_all_m,dsv0_mean_abs_occluded_m,dsv0_mean_abs_visible_m,"
         "truth_mean_abs_all_m,truth_mean_abs_occluded_m,truth_mean_abs_visible_m,"
         "truth_rmse_all_m,truth_rmse_occluded_m,truth_rmse_visible_m,coverage_all,coverage_occluded,coverage_visible\n";
  for (const auto& row : rows)
    CsvRow(row["pattern"], 100 * double(row["ratio"]), row, 100 * double(row["mask_ratio_cam0"]),
           100 * double(row["mask_ratio_cam1"]), 100 * double(row["occluded_node_fraction"]), csv);
  if (non_overlap.is_object())
    for (const std::string method : {"SV", "NN"})
      if (non_overlap.contains(method)) {
        nlohmann::json row = non_overlap[method];
        row["method"] = method;
        const double band = 100 * double(non_overlap["band_node_fraction"]);
        CsvRow("non-overlap", band, row, kNaN, kNaN, band, csv);
      }
  return csv.str();
}

// ---- the study ----

// The stages in order (Run): render the clean sequence, build the conditions, reconstruct each
// with each method, compare, draw the figures, write study.json and table.csv. Holds what every
// stage reads; each stage's results are passed on explicitly.
class OcclusionStudy {
 public:
  OcclusionStudy(const OcclusionStudyOptions& o, const StudyScene& scene, std::string model_path, const fs::path& partial)
      : o_(o), scene_(scene), model_path_(std::move(model_path)), partial_(partial), work_(partial / "work"),
        sv_ratios_(RatioList(o.ratios)),
        nn_ratios_(o.nn ? RatioList(o.nn_ratios.empty() ? o.ratios : o.nn_ratios) : std::vector<double>{}) {}

  nlohmann::json Run(std::chrono::steady_clock::time_point t_start) const;

 private:
  void Say(const std::string& s) const {
    if (!o_.quiet) std::fprintf(stderr, "study occlusion: %s\n", s.c_str());
  }
  CleanSequence RenderClean() const;
  bool RunsNN(const Condition& c) const {
    return o_.nn && (c.pattern == "none" || c.pattern == "non-overlap" || Contains(nn_ratios_, c.ratio));
  }
  fs::path PaintedInput(const Condition& c, const CleanSequence& clean) const;
  ReconstructOptions RunOptions(const Condition& c, const std::string& method, const fs::path& input,
                                const CleanSequence& clean) const;
  RunResult Reconstruct(const Condition& c, const std::string& method, const CleanSequence& clean,
                        std::optional<Plane>* plane) const;
  Runs ReconstructAll(const std::vector<Condition>& conditions, const CleanSequence& clean) const;
  nlohmann::json WriteFigures(const nlohmann::json& rows, const std::vector<Condition>& conditions, const Runs& runs,
                              const Truth& truth) const;
  nlohmann::json StudyJson(const CleanSequence& clean, const nlohmann::json& rows, const nlohmann::json& non_overlap,
                           const nlohmann::json& goals, const nlohmann::json& figures) const;

  const OcclusionStudyOptions& o_;
  const StudyScene& scene_;
  const std::string model_path_;
  const fs::path partial_, work_;
  const std::vector<double> sv_ratios_, nn_ratios_;
};

CleanSequence OcclusionStudy::RenderClean() const {
  SynthOptions so;
  so.scene = scene_.scene;
  so.frames = o_.frames;
  so.fps = o_.fps;
  so.out = work_ / "clean";
  so.rectified = false;
  so.velocity = false;
  so.preview = false;
  so.threads = o_.threads;
  Say("rendering " + std::to_string(o_.frames) + " pairs of " + o_.preset + " (sea seed " +
      std::to_string(o_.sea_seed) + ") at " + std::to_string(scene_.scene.rig.width) + "x" +
      std::to_string(scene_.scene.rig.height) + " px");
  CleanSequence clean;
  clean.synth = RunSynth(so);
  clean.dir = so.out;
  clean.gt_eta = so.out / "gt" / "eta.nc";
  clean.truth = ReadTruth(clean.gt_eta, scene_.geometry);
  for (int i = 0; i < o_.frames; ++i)
    for (int c = 0; c < 2; ++c) clean.images[c].push_back(ReadGrayImage(so.out / (c ? "cam1" : "cam0") / FrameFile(i)));
  clean.size = clean.images[0][0].size();
  return clean;
}

// The input sequence of a condition: the clean one, or (written once into work/NAME) its images
// with the masks painted in (fill_dn; non-overlap: 0) and the masks as sea masks (255 = sea).
fs::path OcclusionStudy::PaintedInput(const Condition& c, const CleanSequence& clean) const {
  if (c.pattern == "none") return clean.dir;
  const fs::path input = work_ / c.name;
  if (fs::exists(input)) return input;
  fs::create_directories(input / "cam0");
  fs::create_directories(input / "cam1");
  fs::copy(clean.dir / "config", input / "config", fs::copy_options::recursive);
  const double fill = c.pattern == "non-overlap" ? 0.0 : o_.fill_dn;
  for (int i = 0; i < o_.frames; ++i)
    for (int cam = 0; cam < 2; ++cam) {
      cv::Mat img = clean.images[cam][size_t(i)].clone();
      ApplyOcclusion(&img, c.occ[cam], fill);
      WriteImage(input / (cam ? "cam1" : "cam0") / FrameFile(i), img);
    }
  for (int cam = 0; cam < 2; ++cam)
    WriteImage(input / ("sea_mask_cam" + std::to_string(cam) + ".png"), 255 - c.occ[cam]);
  return input;
}

// `whvs reconstruct` of a condition's input by SV (sgbm, told the masks) or NN (whvs; told the
// masks with nn_mask = "known"), on the truth's grid, into runs/NAME.METHOD. The automatic sea
// mask is off: the painted occluders stand still from frame to frame, so its motion cue would
// find them, and the study is about what each method does when told the masks or not.
ReconstructOptions OcclusionStudy::RunOptions(const Condition& c, const std::string& method, const fs::path& input,
                                              const CleanSequence& clean) const {
  ReconstructOptions ro;
  ro.input = input;
  ro.out = partial_ / "runs" / RunName(c, method);
  ro.overwrite = true;
  ro.sequence.fps = o_.fps;
  ro.grid_like = clean.gt_eta;
  ro.triangulation.region = scene_.region;
  ro.threads = o_.threads;
  ro.auto_mask = false;
  if (method == "SV") {
    ro.disparity.method = kSvMethod;
    if (c.pattern != "none") {
      ro.mask = input / "sea_mask_cam0.png";
      ro.mask1 = input / "sea_mask_cam1.png";
    }
  } else {
    ro.disparity.method = kNnMethod;
    ro.disparity.whvs.model = model_path_;
    ro.disparity.whvs.temporal = o_.nn_temporal;
    if (c.pattern != "none" && o_.nn_mask == "known") {
      ro.mask = input / "sea_mask_cam0.png";
      ro.mask1 = input / "sea_mask_cam1.png";
      ro.mask_fill = true;
      ro.mask_paint_radius = o_.nn_mask_paint_radius;
      ro.mask_cross_fill = o_.nn_mask_cross_fill;
      ro.mask_drop_margin = o_.nn_mask_drop_margin;
      ro.disparity.whvs.key_prior = o_.nn_mask_key_prior;
    }
  }
  return ro;
}

// One reconstruction with the fixed sea plane *plane (none: the run fits its own); with
// plane = "clean" the clean SV run (the first) sets *plane for all others.
RunResult OcclusionStudy::Reconstruct(const Condition& c, const std::string& method, const CleanSequence& clean,
                                      std::optional<Plane>* plane) const {
  const auto t0 = std::chrono::steady_clock::now();
  const fs::path input = PaintedInput(c, clean);
  ReconstructOptions ro = RunOptions(c, method, input, clean);
  ro.fixed_plane = *plane;
  RunResult r;
  Plane used;
  try {
    const ReconstructSummary summary = RunReconstruct(ro);
    if (o_.plane == "clean" && !*plane) *plane = summary.mean_plane;  // the clean SV run comes first
    used = summary.mean_plane;
  } catch (const Error& e) {
    // A reconstruction that fails (e.g. no sea plane from a heavily occluded view) is a
    // result too: no value anywhere. Without the reference there is no study.
    if (c.pattern == "none" && method == "SV") throw;
    r.error = e.what();
    r.raw.assign(clean.truth.eta.size(), std::numeric_limits<float>::quiet_NaN());
    r.filled = r.raw;
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return r;
  }
  r = ReadRun(ro.out / "eta.nc", clean.truth);
  r.plane = used;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

// Every condition by SV, and by NN where it runs (RunsNN); the masks of each condition written
// to masks/ after its runs.
Runs OcclusionStudy::ReconstructAll(const std::vector<Condition>& conditions, const CleanSequence& clean) const {
  std::optional<Plane> plane;  // of every run but the clean SV one (with "clean")
  if (o_.plane == "exact") {
    const Eigen::Vector3d n = scene_.geometry.cam0_from_sea.R * Eigen::Vector3d::UnitZ();
    plane = Plane{n, -n.dot(scene_.geometry.cam0_from_sea.t)};
  }
  int total = 0, done = 0;
  for (const auto& c : conditions) total += 1 + (RunsNN(c) ? 1 : 0);
  Runs runs;
  for (const auto& c : conditions) {
    for (const std::string method : {"SV", "NN"}) {
      if (method == "NN" && !RunsNN(c)) continue;
      const RunResult& rr = runs[RunName(c, method)] = Reconstruct(c, method, clean, &plane);
      ++done;
      char b[160];
      std::snprintf(b, sizeof(b), "[%d/%d] %s %s: %.1f s", done, total, c.name.c_str(), method.c_str(), rr.seconds);
      Say(b + (rr.error.empty() ? std::string() : " (failed: " + rr.error + ")"));
    }
    for (int cam = 0; cam < 2 && c.pattern != "none"; ++cam)
      WriteImage(partial_ / "masks" / (c.name + "_cam" + std::to_string(cam) + ".png"), c.occ[cam]);
  }
  return runs;
}

// Fig. 5c, and Fig. 5d with error_maps.nc: |Δη| of frame 0, SV and NN, for localized and
// distributed (at the map ratio) and the non-overlap case. Returns the files written.
nlohmann::json OcclusionStudy::WriteFigures(const nlohmann::json& rows, const std::vector<Condition>& conditions,
                                            const Runs& runs, const Truth& truth) const {
  nlohmann::json figures = nlohmann::json::array();
  if (WriteErrorVsRatio(o_.patterns, rows, partial_ / "fig5c_error_vs_ratio.png"))
    figures.push_back("fig5c_error_vs_ratio.png");
  const double map_r = MapRatio(o_.nn ? nn_ratios_ : sv_ratios_, o_.map_ratio);
  const std::vector<MapScenario> scen = MapScenarios(conditions, map_r, NonOverlap(conditions));
  const std::vector<ErrorMap> maps = ErrorMaps(scen, runs, truth);
  if (maps.empty()) return figures;
  WriteImage(partial_ / "fig5d_error_maps.png", ErrorMapFigure(maps, int(scen.size()), truth));
  figures.push_back("fig5d_error_maps.png");
  WriteErrorMapsNetcdf(partial_ / "error_maps.nc", maps, scen, truth);
  figures.push_back("error_maps.nc");
  return figures;
}

nlohmann::json OcclusionStudy::StudyJson(const CleanSequence& clean, const nlohmann::json& rows,
                                         const nlohmann::json& non_overlap, const nlohmann::json& goals,
                                         const nlohmann::json& figures) const {
  const Truth& truth = clean.truth;
  const cv::Rect& region = scene_.region;
  nlohmann::json result;
  result["study"] = "occlusion";
  result["paper"] = "WHVS-Net Fig. 5";
  result["options"] = OptionsJson(o_, sv_ratios_, nn_ratios_, model_path_);
  result["settings"] = whvs::OptionsJson(OcclusionStudyOptionTable(), o_);
  result["image_size"] = {clean.size.width, clean.size.height};
  result["region_px"] = {region.x, region.y, region.width, region.height};
  result["grid"] = {{"nx", truth.nx}, {"ny", truth.ny}, {"dx_m", truth.x.size() > 1 ? truth.x[1] - truth.x[0] : 0.0}};
  result["realized_hm0_m"] = clean.synth.realized_hm0;
  result["reference"] = "SV (SGBM, plane prior) of the same sequence without occlusion";
  result["treatment"] = TreatmentJson(o_.nn_mask);
  result["rows"] = rows;
  result["non_overlap"] = non_overlap;
  result["goals"] = goals;
  result["figures"] = figures;
  return result;
}

nlohmann::json OcclusionStudy::Run(std::chrono::steady_clock::time_point t_start) const {
  fs::create_directories(work_);
  fs::create_directories(partial_ / "masks");
  fs::create_directories(partial_ / "runs");
  const CleanSequence clean = RenderClean();
  const std::vector<Condition> conditions = BuildConditions(o_, sv_ratios_, scene_.region, clean);
  const Runs runs = ReconstructAll(conditions, clean);
  const nlohmann::json rows = TableRows(o_, sv_ratios_, conditions, runs, clean.truth, scene_.region);
  const Condition* nov = NonOverlap(conditions);
  const nlohmann::json non_overlap =
      nov ? NonOverlapMetrics(*nov, o_.centre_fraction, runs, clean.truth, scene_.region) : nlohmann::json(nullptr);
  const nlohmann::json goals = Goals(o_, nn_ratios_, rows, non_overlap);
  const nlohmann::json figures = WriteFigures(rows, conditions, runs, clean.truth);
  nlohmann::json result = StudyJson(clean, rows, non_overlap, goals, figures);
  result["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  WriteJson(partial_ / "study.json", result);
  const std::string csv = TableCsv(rows, non_overlap);
  WriteAtomically(partial_ / "table.csv", [&](const fs::path& tmp) {
    std::ofstream os(tmp);
    os << csv;
    WHVS_CHECK(os.good(), tmp.string(), ": cannot write");
  });
  if (!o_.keep_work) fs::remove_all(work_);
  return result;
}

}  // namespace

nlohmann::json RunOcclusionStudy(const OcclusionStudyOptions& o) {
  o.Check();
  const auto t_start = std::chrono::steady_clock::now();
  const StudyScene scene = MakeStudyScene(o);
  const std::string model_path = o.nn ? NnModelPath(o.model) : std::string();
  const LogLevel saved_level = GetLogLevel();
  nlohmann::json result;
  WriteFolderAtomically(o.out, "study occlusion", [&](const fs::path& partial) {
    SetLogLevel(LogLevel::kWarning);  // the reconstructions' own messages
    struct LevelGuard {
      LogLevel level;
      ~LevelGuard() { SetLogLevel(level); }
    } guard{saved_level};
    result = OcclusionStudy(o, scene, model_path, partial).Run(t_start);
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
