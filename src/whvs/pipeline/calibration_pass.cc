// The setup stages of `whvs reconstruct` that reconstruct frames (reconstruct_setup.h): the
// disparity search range, the calibration pass, the sea plane and the grid.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "whvs/core/error.h"
#include "whvs/core/logging.h"
#include "whvs/io/netcdf.h"
#include "whvs/pipeline/frame_reconstructor.h"
#include "whvs/pipeline/reconstruct_setup.h"
#include "whvs/stereo/plane_prior.h"

namespace whvs {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / M_PI;
}

// The 0.2 and 99.8 percentiles of a dense disparity (or residual) over the region (every
// second pixel); false when it has too few values.
bool DensePercentiles(const cv::Mat& d, const cv::Rect& region, double* lo, double* hi) {
  std::vector<float> v;
  for (int y = region.y; y < region.br().y; y += 2)
    for (int x = region.x; x < region.br().x; x += 2)
      if (std::isfinite(d.at<float>(y, x))) v.push_back(d.at<float>(y, x));
  if (v.size() <= 1000) return false;
  std::sort(v.begin(), v.end());
  *lo = v[size_t(0.002 * v.size())], *hi = v[size_t(0.998 * v.size())];
  return true;
}

// The plane prior: the sea plane's disparity from sparse matches, and the residual range about
// it: the sparse residuals widened (the waves change it between frames, and the near field has
// few sparse matches), then checked against a dense residual.
void PlanePriorRange(const cv::Mat& l, const cv::Mat& r, const cv::Rect& band, const cv::Rect& region,
                     DisparityOptions* d) {
  const DisparityPlaneFit fit = EstimateDisparityPlane(l, r, band);
  const double pad = std::max(8.0, 0.5 * (fit.residual_high - fit.residual_low));
  d->min_disparity = int(std::floor((fit.residual_low - pad) / 16)) * 16;
  d->num_disparities = int(std::ceil((fit.residual_high + pad) / 16)) * 16 - d->min_disparity;
  const cv::Mat res0 = DisparityEstimator::Create(*d)->Compute(l, WarpRightByPlane(r, fit.plane));
  double lo = 0, hi = 0;
  if (DensePercentiles(res0, region, &lo, &hi)) {
    const double dpad = 0.25 * (hi - lo) + 4;
    d->min_disparity = std::min(d->min_disparity, int(std::floor((lo - dpad) / 16)) * 16);
    const int end = std::max(d->min_disparity + d->num_disparities, int(std::ceil((hi + dpad) / 16)) * 16);
    d->num_disparities = end - d->min_disparity;
  }
  WHVS_LOG_INFO("disparity: plane prior d = ", fit.plane.a, " u + ", fit.plane.b, " v + ", fit.plane.c, " (",
                fit.inliers, " of ", fit.matches, " sparse matches, rms ", fit.residual_rms,
                " px); residual search [", d->min_disparity, ", ", d->min_disparity + d->num_disparities,
                ") px about it, per frame");
}

// A full search: 1. a generous range from sparse matches (they are fewer in the low-contrast
// near field, so the percentiles underestimate the largest disparities)... 2. ...refined by the
// dense disparity of the first frame over the region: its 0.2 and 99.8 percentiles widened by
// 15% of the span (waves change the range between frames).
void FullSearchRange(const cv::Mat& l, const cv::Mat& r, const cv::Rect& band, const cv::Rect& region,
                     DisparityOptions* d) {
  const DisparityRange sparse = EstimateDisparityRange(l(band), r(band), 0.6);
  d->min_disparity = sparse.min_disparity;
  d->num_disparities = sparse.num_disparities;
  const cv::Mat d0 = DisparityEstimator::Create(*d)->Compute(l, r);
  double lo = 0, hi = 0;
  if (DensePercentiles(d0, region, &lo, &hi)) {
    const double pad = 0.15 * (hi - lo) + 4;
    int dmin = std::max(0, int(std::floor((lo - pad) / 16)) * 16);
    int dmax = int(std::ceil((hi + pad) / 16)) * 16;
    // Where the dense result reaches the edge of the sparse range, keep that edge open.
    if (lo - d->min_disparity < 2) dmin = std::max(0, std::min(dmin, d->min_disparity - 16));
    if (d->min_disparity + d->num_disparities - hi < 2) dmax = std::max(dmax, d->min_disparity + d->num_disparities + 32);
    d->min_disparity = dmin;
    d->num_disparities = dmax - dmin;
  }
  WHVS_LOG_INFO("disparity range: sparse matches (", sparse.matches, ") [", sparse.min_disparity, ", ",
                sparse.min_disparity + sparse.num_disparities, "), refined on frame 0: [", d->min_disparity, ", ",
                d->min_disparity + d->num_disparities, ") px");
}

// A guided method (it searches whole rows itself; the sea-plane disparity of each frame only
// guides it, e.g. WHVS-Net's right-image shift per strip): the sparse range, for where no
// plane fits.
void GuidedSearchRange(const cv::Mat& l, const cv::Mat& r, const cv::Rect& band, DisparityOptions* d) {
  const DisparityRange sparse = EstimateDisparityRange(l(band), r(band), 0.6);
  d->min_disparity = sparse.min_disparity;
  d->num_disparities = sparse.num_disparities;
  WHVS_LOG_INFO("disparity: ", d->method, " searches the region's rows itself, guided by the sea-plane disparity "
                "per frame (sparse range [", d->min_disparity, ", ", d->min_disparity + d->num_disparities,
                ") px where no plane fits)");
}

}  // namespace

nlohmann::json ChooseSearchRange(ProcessGroup& group, const ReconstructInputs& in, const RunFolder& run,
                                 const RectifiedGeometry& geo, bool plane_prior, bool guided,
                                 FrameReconstructor& frames, DisparityOptions* disparity) {
  DisparityOptions& d = *disparity;
  const std::string text = OnRootThenBroadcast(group, [&]() -> std::string {
    if (!run.resumed_setup.is_null()) {
      WHVS_LOG_INFO("disparity search, sea plane and grid: from ", (run.partial / "setup.json").string(),
                    " (the earlier run's)");
      return run.resumed_setup.dump();
    }
    if (plane_prior || d.num_disparities <= 0) {
      cv::Mat l, r;
      frames.Rectify(in.sequence.frames[in.reference_frame], &l, &r);
      const cv::Rect& region = geo.triangulation.region;
      if (plane_prior) PlanePriorRange(l, r, geo.band, region, &d);
      else if (guided) GuidedSearchRange(l, r, geo.band, &d);
      else FullSearchRange(l, r, geo.band, region, &d);
    }
    return nlohmann::json{{"min_disparity", d.min_disparity}, {"num_disparities", d.num_disparities},
                          {"focus_sigma0", ExactDouble(frames.first_focus_sigma())}}
        .dump();
  });
  nlohmann::json range = nlohmann::json::parse(text);
  d.min_disparity = range.at("min_disparity").get<int>();
  d.num_disparities = range.at("num_disparities").get<int>();
  return range;
}

namespace {

fs::path PassRecordPath(const fs::path& partial, int position) {
  return partial / "pass" / FrameRecordPath(partial, position).filename();
}

// One pass frame: its plane and every 16th point (x, y, z in eta), for the grid.
FrameRecord PassRecord(const ReconstructOptions& o, int i, FrameReconstructor& frames, std::vector<FrameData>* cache) {
  FrameRecord pr;
  pr.position = i;
  StageSeconds& sec = frames.seconds();
  const StageSeconds before = sec;
  try {
    FrameData fd = frames.Process(i, !cache->empty());
    const auto t0 = Clock::now();
    pr.report.plane = FitPlane(fd.cloud.points, o.plane_fit).plane;
    sec.plane += Since(t0);
    pr.report.ok = true;
    // The grid's sample: every 16th point, without those standing off the sea (automatic mask).
    std::vector<uint8_t> keep(fd.cloud.points.size(), 1);
    if (o.auto_mask) {
      const Rigid3 sea_from_cam0 = SeaFromCam0(pr.report.plane);
      std::vector<Eigen::Vector3f> in_sea;
      in_sea.reserve(fd.cloud.points.size());
      for (const auto& p : fd.cloud.points) in_sea.push_back((sea_from_cam0 * p.cast<double>()).cast<float>());
      keep = frames.JudgeOffSea(in_sea, fd.cloud.pixels).keep;
    }
    for (size_t k = 0, n = 0; k < fd.cloud.points.size(); ++k)
      if (keep[k] && n++ % 16 == 0)
        for (int c = 0; c < 3; ++c) pr.eta.push_back(fd.cloud.points[k][c]);
    if (!cache->empty()) (*cache)[size_t(i)] = std::move(fd);
  } catch (const Error& e) {
    if (o.fail_on_bad_frame) throw;
    WHVS_LOG_WARN("frame ", i, ": ", e.what());
    pr.report.ok = false;
    pr.report.error = e.what();
  }
  pr.t_rectify = sec.rectify - before.rectify, pr.t_disparity = sec.disparity - before.disparity;
  pr.t_triangulate = sec.triangulate - before.triangulate;
  pr.t_plane = sec.plane - before.plane;
  return pr;
}

}  // namespace

void RunCalibrationPass(const ReconstructOptions& o, const RunFolder& run, const std::vector<int>& pass_frames,
                        int rank, int ranks, int nframes, FrameReconstructor& frames, std::vector<FrameData>* cache) {
  const FrameBlock mine = SplitFrames(nframes, rank, ranks, 0);
  for (int i : pass_frames) {
    if (i < mine.begin || i >= mine.end) continue;
    if (ReadFrameRecord(PassRecordPath(run.partial, i), i, kAnyCellCount)) continue;  // an interrupted run's
    WriteFrameRecord(PassRecordPath(run.partial, i), PassRecord(o, i, frames, cache));
  }
}

namespace {

// The calibration pass as recorded: the planes of the frames that gave one, their point
// samples, the summed stage seconds.
struct PassResults {
  std::vector<Plane> planes;
  std::vector<std::vector<Eigen::Vector3f>> samples;  // every 16th point, for the grid
  std::string last_error;
  double seconds[4] = {0, 0, 0, 0};                   // rectify, disparity, triangulate, plane
};

PassResults ReadPass(const fs::path& partial, const std::vector<int>& pass_frames) {
  PassResults p;
  for (int i : pass_frames) {
    std::string why;
    const std::optional<FrameRecord> pr = ReadFrameRecord(PassRecordPath(partial, i), i, kAnyCellCount, &why);
    WHVS_CHECK(pr.has_value(), "calibration pass, frame ", i, ": ", why);
    p.seconds[0] += pr->t_rectify, p.seconds[1] += pr->t_disparity, p.seconds[2] += pr->t_triangulate;
    p.seconds[3] += pr->t_plane;
    if (!pr->report.ok) {
      p.last_error = pr->report.error;
      continue;
    }
    p.planes.push_back(pr->report.plane);
    std::vector<Eigen::Vector3f> sample(pr->eta.size() / 3);
    for (size_t k = 0; k < sample.size(); ++k) sample[k] = {pr->eta[3 * k], pr->eta[3 * k + 1], pr->eta[3 * k + 2]};
    p.samples.push_back(std::move(sample));
  }
  return p;
}

struct SeaPlane {
  Plane mean;
  double spread_deg = 0;
  std::string mode;
  std::vector<uint8_t> good;  // per pass plane: used for the mean
};

// A robust mean plane: the planes within max_plane_tilt_deg of the component-wise median
// normal (a frame whose plane fit locked onto a ship deck or a bank of mismatches is out); or
// the given plane (a fixed rig's, calibrated once: no fit, every frame uses it).
SeaPlane ChooseSeaPlane(const ReconstructOptions& o, const PassResults& pass) {
  SeaPlane s;
  if (o.fixed_plane) {
    s.mean = *o.fixed_plane;
    s.mode = "sequence";
    s.good.assign(pass.planes.size(), 1);
    WHVS_LOG_INFO("sea plane: given (n = ", s.mean.n.transpose(), ", d = ", s.mean.d, ")");
    return s;
  }
  WHVS_CHECK(!pass.planes.empty(), o.input.string(), ": no frame gave a sea plane (last error: ", pass.last_error,
             ")");
  Eigen::Vector3d median_n;
  for (int c = 0; c < 3; ++c) {
    std::vector<double> v;
    for (const auto& p : pass.planes) v.push_back(p.n[c]);
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    median_n[c] = v[v.size() / 2];
  }
  std::vector<Plane> good;
  for (const auto& p : pass.planes) {
    s.good.push_back(AngleDeg(p.n, median_n) <= o.max_plane_tilt_deg);
    if (s.good.back()) good.push_back(p);
  }
  WHVS_CHECK(!good.empty(), o.input.string(), ": the per-frame sea planes disagree (none within ",
             o.max_plane_tilt_deg, " deg of their median)");
  s.mean = AveragePlanes(good);
  for (const auto& p : good) s.spread_deg = std::max(s.spread_deg, AngleDeg(p.n, s.mean.n));
  if (good.size() < pass.planes.size())
    WHVS_LOG_WARN(pass.planes.size() - good.size(), " of ", pass.planes.size(), " frames' planes are more than ",
                  o.max_plane_tilt_deg, " deg from the others and were left out of the mean plane");
  s.mode = o.plane_mode;
  if (s.mode == "auto") s.mode = s.spread_deg <= o.plane_agreement_deg ? "sequence" : "frame";
  WHVS_LOG_INFO("sea plane: ", pass.planes.size(), " frames, normals within ", s.spread_deg,
                " deg of their mean -> '", s.mode, "' plane");
  return s;
}

// The grid: a --grid-like file's, the given extents, or around the points of all calibration-
// pass frames, each in its own sea frame (the footprint moves with a ship's roll and pitch),
// its far end where the cells get fewer than grid_min_points points per frame (*x_cut: there).
GridSpec ChooseGrid(const ReconstructOptions& o, const PassResults& pass, const SeaPlane& sea, double* x_cut) {
  *x_cut = std::numeric_limits<double>::quiet_NaN();
  GridSpec grid;
  if (!o.grid_like.empty()) {
    NetcdfReader g(o.grid_like);
    const auto x = g.ReadDouble("x"), y = g.ReadDouble("y");
    WHVS_CHECK(x.size() >= 2 && y.size() >= 2, o.grid_like.string(), ": x and y need >= 2 points");
    grid.x0 = x.front(), grid.y0 = y.front(), grid.dx = x[1] - x[0];
    grid.nx = int(x.size()), grid.ny = int(y.size());
  } else if (o.grid_x_max > o.grid_x_min && o.grid_y_max > o.grid_y_min) {
    grid.x0 = o.grid_x_min, grid.y0 = o.grid_y_min, grid.dx = o.grid_dx;
    grid.nx = int(std::floor((o.grid_x_max - o.grid_x_min) / o.grid_dx + 1e-9)) + 1;
    grid.ny = int(std::floor((o.grid_y_max - o.grid_y_min) / o.grid_dx + 1e-9)) + 1;
  } else {
    std::vector<Eigen::Vector3f> pts;
    for (size_t f = 0; f < pass.samples.size(); ++f) {
      if (!sea.good[f]) continue;
      const Rigid3 s = SeaFromCam0(sea.mode == "sequence" ? sea.mean : pass.planes[f]);
      for (const auto& p : pass.samples[f]) pts.push_back((s * p.cast<double>()).cast<float>());
    }
    const double per_sample = 16.0 / std::max<size_t>(1, std::count(sea.good.begin(), sea.good.end(), 1));
    grid = GridAroundResolved(pts, o.grid_dx, per_sample, o.grid_min_points, x_cut);
  }
  return grid;
}

// How the grid's extent was chosen, for the log and setup.json.
std::string GridChoice(const ReconstructOptions& o, double x_cut) {
  if (!o.grid_like.empty()) return "from --grid-like " + o.grid_like.string();
  if (o.grid_x_max > o.grid_x_min && o.grid_y_max > o.grid_y_min) return "from --grid";
  std::ostringstream os;
  os << "around the points of the calibration frames";
  if (o.max_height_error > 0)
    os << " within the resolved range (sea-plane disparity >= " << 1 / o.max_height_error
       << " px: one pixel of disparity at most " << 100 * o.max_height_error << "% of the cameras' height)";
  if (o.triangulation.max_range > 0) os << ", at most " << o.triangulation.max_range << " from cam0 (--max-range)";
  if (std::isfinite(x_cut))
    os << ", up to X = " << x_cut << " where its cells get fewer than " << o.grid_min_points
       << " points per frame (--grid-min-points)";
  if (o.max_height_error <= 0 && o.triangulation.max_range <= 0) os << " (no range limit)";
  return os.str();
}

// The mean plane's own uncertainty at the grid's centre (geometry/plane.h MeanPlaneUncertainty
// over the trusted planes of the pass), for a record with one fitted plane; null for per-frame
// planes and for a given plane (its uncertainty is the user's).
nlohmann::json PlaneUncertaintyJson(const ReconstructOptions& o, const PassResults& pass, const SeaPlane& sea,
                                    const GridSpec& grid) {
  if (sea.mode != "sequence" || o.fixed_plane) return nullptr;
  std::vector<Plane> good;
  for (size_t k = 0; k < pass.planes.size(); ++k)
    if (sea.good[k]) good.push_back(pass.planes[k]);
  const Eigen::Vector3d centre_in_sea(grid.x(0) + 0.5 * (grid.nx - 1) * grid.dx, grid.y(0) + 0.5 * (grid.ny - 1) * grid.dx,
                                      0.0);
  const PlaneUncertainty u = MeanPlaneUncertainty(good, sea.mean, SeaFromCam0(sea.mean).Inverse() * centre_in_sea);
  auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  return {{"height_at_grid_centre", num(u.height)}, {"tilt_deg", num(u.tilt_deg)}, {"planes", u.planes},
          {"from", "the standard error of the mean of the calibration pass's planes: it assumes independent pass "
                   "frames; the mean level of waves as long as the footprint, common to frames close in time, is "
                   "not in it"}};
}

}  // namespace

nlohmann::json ChooseSeaPlaneAndGrid(const ReconstructOptions& o, const RunFolder& run, const nlohmann::json& range,
                                     const Extrinsics& extrinsics, const std::vector<int>& pass_frames,
                                     const DisparityOptions& d, bool cache_all) {
  const PassResults pass = ReadPass(run.partial, pass_frames);
  const SeaPlane sea = ChooseSeaPlane(o, pass);
  double x_cut = 0;
  const GridSpec grid = ChooseGrid(o, pass, sea, &x_cut);
  const std::string choice = GridChoice(o, x_cut);
  WHVS_LOG_INFO("grid: x [", grid.x0, ", ", grid.x0 + (grid.nx - 1) * grid.dx, "], y [", grid.y0, ", ",
                grid.y0 + (grid.ny - 1) * grid.dx, "], dx ", grid.dx, " (", grid.nx, " x ", grid.ny, " cells), ", choice);
  nlohmann::json s = extrinsics.record;
  s["min_disparity"] = d.min_disparity;
  s["num_disparities"] = d.num_disparities;
  s["focus_sigma0"] = range.at("focus_sigma0");
  s["pass_frames"] = pass_frames;
  for (const auto& p : pass.planes) s["pass_planes"].push_back(PlaneJson(p));
  s["pass_good"] = sea.good;
  s["mean_plane"] = PlaneJson(sea.mean);
  s["spread_deg"] = ExactDouble(sea.spread_deg);
  s["mode"] = sea.mode;
  s["grid"] = {ExactDouble(grid.x0), ExactDouble(grid.y0), ExactDouble(grid.dx), grid.nx, grid.ny};
  s["pass_seconds"] = {pass.seconds[0], pass.seconds[1], pass.seconds[2], pass.seconds[3]};
  s["cache_all"] = cache_all;
  const Plane& m = sea.mean;
  s["info"] = {{"plane_uncertainty", PlaneUncertaintyJson(o, pass, sea, grid)},
               {"mean_plane", {m.n.x(), m.n.y(), m.n.z(), m.d}},
               {"disparity_range", {d.min_disparity, d.min_disparity + d.num_disparities}},
               {"grid", {{"x0", grid.x0}, {"y0", grid.y0}, {"dx", grid.dx}, {"nx", grid.nx}, {"ny", grid.ny},
                         {"chosen", choice}}}};
  WriteSetupRecord(run.partial / "setup.json", s);
  return s;
}

}  // namespace whvs
