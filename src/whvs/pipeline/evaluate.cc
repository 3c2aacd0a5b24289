#include "whvs/pipeline/evaluate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include <opencv2/core.hpp>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/eval/metrics.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/io/pfm.h"

namespace whvs {
namespace fs = std::filesystem;

void EvaluateOptions::Check() const {
  WHVS_CHECK(fs::is_directory(run), run.string(), ": reconstruction folder not found");
  WHVS_CHECK(fs::exists(run / "eta.nc"), run.string(), ": no eta.nc (run `whvs reconstruct` first)");
  WHVS_CHECK(!truth.empty(), "--truth: give the synthetic run folder (without it, `whvs eval` writes the quality "
             "report instead)");
  WHVS_CHECK(fs::exists(truth / "gt" / "eta.nc") && fs::exists(truth / "scene.json"), truth.string(),
             ": not a `whvs synth` folder (expected scene.json and gt/eta.nc)");
  WHVS_CHECK(ring_width > 0, "--ring-width: must be > 0 m");
}

namespace {

std::string SizeOf(const cv::Mat& m) { return std::to_string(m.cols) + "x" + std::to_string(m.rows); }

std::string ShapeOf(const std::vector<size_t>& shape) {
  std::string s = "(";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + ")";
}

// The reconstruction region of scene.json (pixels of cam0: [u0, u1) x [v0, v1)).
cv::Rect ReadRegion(const fs::path& scene_file) {
  const nlohmann::json scene = ReadJson(scene_file);
  int u0 = 0, v0 = 0, u1 = 0, v1 = 0;
  try {
    const nlohmann::json& r = scene.at("region");
    u0 = r.at("u0").get<int>(), v0 = r.at("v0").get<int>();
    u1 = r.at("u1").get<int>(), v1 = r.at("v1").get<int>();
  } catch (const nlohmann::json::exception& e) {
    WHVS_THROW(scene_file.string(), ": region: expected integers u0, v0, u1, v1 (", e.what(), ")");
  }
  WHVS_CHECK(u1 > u0 && v1 > v0, scene_file.string(), ": region [", u0, ", ", u1, ") x [", v0, ", ", v1,
             ") is empty");
  return cv::Rect(u0, v0, u1 - u0, v1 - v0);
}

// The coordinates of eta.nc's axis `name`, which must hold at least one value.
std::vector<double> ReadAxis(const NetcdfReader& r, const char* name) {
  std::vector<double> v = r.ReadDouble(name);
  WHVS_CHECK(!v.empty(), r.path().string(), ": variable ", name, " is empty");
  return v;
}

// Throws unless the two axes hold the same coordinates (to 1e-6 m).
void CheckSameAxis(const char* name, const std::vector<double>& pred, const fs::path& pred_file,
                   const std::vector<double>& gt, const fs::path& gt_file) {
  const std::string hint = " (reconstruct with --grid-like " + gt_file.string() + ")";
  WHVS_CHECK(pred.size() == gt.size(), pred_file.string(), ": ", name, " has ", pred.size(), " points but ",
             gt_file.string(), "'s ", name, " has ", gt.size(), hint);
  for (size_t i = 0; i < pred.size(); ++i) {
    WHVS_CHECK(std::fabs(pred[i] - gt[i]) < 1e-6, pred_file.string(), ": ", name, "[", i, "] = ", pred[i],
               " m but ", gt_file.string(), "'s ", name, "[", i, "] = ", gt[i], " m: the grids differ", hint);
  }
}

// Throws unless eta(time, y, x) of `r` is over the `ny` x `nx` grid of `grid_file`; returns
// its number of frames.
size_t EtaFrames(const NetcdfReader& r, size_t ny, size_t nx, const fs::path& grid_file) {
  const std::vector<size_t> shape = r.Shape("eta");
  WHVS_CHECK(shape.size() == 3 && shape[1] == ny && shape[2] == nx, r.path().string(), ": eta is ",
             ShapeOf(shape), ", expected (time, y, x) = (nt, ", ny, ", ", nx, ") over the grid of ",
             grid_file.string());
  return shape[0];
}

// The run's sea masks (--write-masks: masks/camK/, 255 sea, 0 not sea, 128 not judged)
// against the truth's (gt/sea/camK/, 255 = the pixel's first hit is the sea), over the judged
// pixels: precision, recall and IoU of "sea", per frame and over all frames. Null when the run
// wrote no masks or the truth has none.
nlohmann::json EvaluateSeaMasks(const fs::path& run, const fs::path& truth) {
  int cam = -1;
  for (int k : {0, 1})
    if (fs::is_directory(run / "masks" / ("cam" + std::to_string(k)))) cam = k;
  if (cam < 0 || !fs::is_directory(truth / "gt" / "sea" / ("cam" + std::to_string(cam)))) return nullptr;
  const std::string sub = "cam" + std::to_string(cam);
  nlohmann::json per_frame = nlohmann::json::array();
  double tp = 0, fp = 0, fn = 0;
  for (int i = 0;; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "%06d.png", i);
    const fs::path m = run / "masks" / sub / name, g = truth / "gt" / "sea" / sub / name;
    if (!fs::exists(m) || !fs::exists(g)) break;
    const cv::Mat mm = ReadGrayImage(m), gm = ReadGrayImage(g);
    WHVS_CHECK(mm.size() == gm.size() && mm.type() == CV_8UC1 && gm.type() == CV_8UC1, m.string(), " (",
               SizeOf(mm), ") and ", g.string(), " (", SizeOf(gm), "): expected 8-bit masks of one size");
    const cv::Mat judged = mm != 128, sea = mm == 255, truth_sea = gm == 255;
    const double t = cv::countNonZero(judged & sea & truth_sea), f = cv::countNonZero(judged & sea & ~truth_sea);
    const double n = cv::countNonZero(judged & ~sea & truth_sea);
    per_frame.push_back({{"frame", i}, {"precision", t / std::max(1.0, t + f)}, {"recall", t / std::max(1.0, t + n)},
                         {"iou", t / std::max(1.0, t + f + n)}, {"judged_pixels", cv::countNonZero(judged)}});
    tp += t, fp += f, fn += n;
  }
  if (per_frame.empty()) return nullptr;
  return {{"camera", cam},
          {"frames", per_frame.size()},
          {"precision", tp / std::max(1.0, tp + fp)},
          {"recall", tp / std::max(1.0, tp + fn)},
          {"iou", tp / std::max(1.0, tp + fp + fn)},
          {"per_frame", per_frame}};
}

// How well eta.nc's eta_std describes the error (eval/metrics.h CompareEtaStd).
nlohmann::json UncertaintyJson(const UncertaintyMetrics& u) {
  return {{"samples", u.samples},        {"within_1sigma", u.within_1sigma},     {"within_2sigma", u.within_2sigma},
          {"rms_z", u.rms_z},            {"median_eta_std_m", u.median_std},     {"rmse_plane_removed_m", u.rmse},
          {"bin_x_max_m", u.bin_x_max},  {"bin_within_1sigma", u.bin_within_1sigma},
          {"bin_within_2sigma", u.bin_within_2sigma}, {"bin_median_eta_std_m", u.bin_median_std},
          {"bin_rmse_m", u.bin_rmse}};
}

}  // namespace

nlohmann::json RunEvaluate(const EvaluateOptions& o) {
  o.Check();
  // Everything is read and compared first; the outputs are written at the end, into a
  // temporary folder that replaces RUN/eval only when complete, so an evaluation that fails
  // leaves RUN as it was.
  const fs::path eval_dir = o.run / "eval";
  WHVS_CHECK(!fs::exists(eval_dir) || IsWhvsOutputFolder(eval_dir), eval_dir.string(),
             ": exists and was not written by `whvs eval` (no ", kOutputMarker, " marker); not replaced: "
             "remove it yourself");
  nlohmann::json result;
  const fs::path scene_file = o.truth / "scene.json";
  const cv::Rect region = ReadRegion(scene_file);

  // ---- disparity ----
  std::vector<cv::Mat> ds, gts;
  cv::Mat disparity_error_image;
  nlohmann::json per_frame = nlohmann::json::array();
  for (int i = 0;; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "%06d", i);
    const fs::path d = o.run / "disparity" / (std::string(name) + ".pfm");
    const fs::path g = o.truth / "gt" / "disparity" / (std::string(name) + ".pfm");
    const fs::path v = o.truth / "gt" / "valid" / (std::string(name) + ".png");
    if (!fs::exists(d) || !fs::exists(g)) break;
    const cv::Mat dm = ReadPfm(d), gm = ReadPfm(g);
    const cv::Mat valid = ReadGrayImage(v);
    WHVS_CHECK(dm.size() == gm.size(), d.string(), ": disparity is ", SizeOf(dm), " px but the ground truth ",
               g.string(), " is ", SizeOf(gm), " px");
    WHVS_CHECK(valid.size() == gm.size(), v.string(), ": mask is ", SizeOf(valid), " px but the ground truth ",
               g.string(), " is ", SizeOf(gm), " px");
    WHVS_CHECK(valid.type() == CV_8UC1, v.string(), ": expected an 8-bit mask");
    WHVS_CHECK((region & cv::Rect(0, 0, gm.cols, gm.rows)) == region, scene_file.string(), ": region [",
               region.x, ", ", region.x + region.width, ") x [", region.y, ", ", region.y + region.height,
               ") does not fit the ", SizeOf(gm), " px ground truth ", g.string());
    const DisparityMetrics m = CompareDisparity(dm, gm, valid, region);
    per_frame.push_back({{"frame", i}, {"epe_px", m.epe}, {"far_epe_px", m.far_epe}, {"bad1_pct", m.bad1_pct},
                         {"d1_pct", m.d1_pct}, {"coverage", m.coverage}, {"pixels", m.pixels}});
    if (i == 0) {
      cv::Mat err = dm - gm;
      disparity_error_image = ErrorImage(err(region), 2.0);
    }
    WHVS_CHECK(ds.empty() || dm.size() == ds[0].size(), d.string(), ": disparity is ", SizeOf(dm), " px but ",
               (o.run / "disparity" / "000000.pfm").string(), " is ", SizeOf(ds[0]), " px");
    ds.push_back(dm);
    gts.push_back(gm);
  }
  if (!ds.empty()) {
    double epe = 0, far = 0, bad1 = 0, d1 = 0, cov = 0;
    for (const auto& f : per_frame) {
      epe += double(f["epe_px"]), far += double(f["far_epe_px"]), bad1 += double(f["bad1_pct"]);
      d1 += double(f["d1_pct"]), cov += double(f["coverage"]);
    }
    const double n = double(per_frame.size());
    result["disparity"] = {{"frames", per_frame.size()}, {"epe_px", epe / n},  {"far_epe_px", far / n},
                           {"bad1_pct", bad1 / n},       {"d1_pct", d1 / n},   {"coverage", cov / n},
                           {"sigma_t_px", ds.size() > 1 ? TemporalSigma(ds, gts, region) : NAN},
                           {"per_frame", per_frame}};
  }

  // ---- eta ----
  const fs::path pred_file = o.run / "eta.nc", gt_file = o.truth / "gt" / "eta.nc";
  NetcdfReader pr(pred_file), gr(gt_file);
  const auto px = ReadAxis(pr, "x"), py = ReadAxis(pr, "y"), gx = ReadAxis(gr, "x"), gy = ReadAxis(gr, "y");
  CheckSameAxis("x", px, pred_file, gx, gt_file);
  CheckSameAxis("y", py, pred_file, gy, gt_file);
  const size_t nx = gx.size(), ny = gy.size();
  const size_t pred_frames = EtaFrames(pr, ny, nx, gt_file), gt_frames = EtaFrames(gr, ny, nx, gt_file);
  const auto valid = gr.ReadDouble("valid");
  WHVS_CHECK(valid.size() == nx * ny, gt_file.string(), ": valid has ", valid.size(), " values, expected ny * nx = ",
             ny, " * ", nx, " = ", nx * ny);
  // The frames both files hold (a reconstruction may stop before the end of the truth).
  const size_t nt = std::min(pred_frames, gt_frames);
  WHVS_CHECK(nt >= 1, (pred_frames == 0 ? pred_file : gt_file).string(), ": eta has no frames");
  std::vector<float> pe = pr.ReadFloat("eta"), ge = gr.ReadFloat("eta");
  pe.resize(nt * nx * ny);
  ge.resize(nt * nx * ny);
  long footprint = 0, covered = 0;
  for (size_t k = 0; k < ge.size(); ++k) {
    if (valid[k % valid.size()] < 0.5) {
      ge[k] = NAN;
    } else {
      ++footprint;
      if (std::isfinite(pe[k])) ++covered;
    }
  }
  const double cx = 0.5 * (gx.front() + gx.back()), cy = 0.5 * (gy.front() + gy.back());
  const EtaMetrics m = CompareEta(pe, ge, int(nt), int(ny), int(nx), gx, gy, cx, cy, o.ring_width);
  result["eta"] = {{"frames", nt},         {"r2", m.r2},       {"rmse_m", m.rmse},
                   {"rmse_plane_removed_m", m.rmse_plane_removed},
                   {"error_plane", {{"height_at_grid_centre_mean_m", m.plane_height_mean},
                                    {"height_at_grid_centre_rms_m", m.plane_height_rms},
                                    {"tilt_rms_deg", m.plane_tilt_rms_deg}}},
                   {"nrmse", m.nrmse},     {"mae_m", m.mae},   {"bias_m", m.bias},
                   {"hs_pred_m", m.hs_pred}, {"hs_gt_m", m.hs_gt}, {"hs_error_pct", m.hs_error_pct},
                   {"gain", m.gain},       {"correlation", m.correlation},
                   {"coverage", footprint ? double(covered) / footprint : 0.0},
                   {"radial_r_m", m.radial_r}, {"radial_mae_m", m.radial_mae}};
  if (pr.HasVariable("eta_std")) {
    std::vector<float> ps = pr.ReadFloat("eta_std");
    WHVS_CHECK(ps.size() >= nt * nx * ny, pred_file.string(), ": eta_std has ", ps.size(), " values, expected at least ",
               nt * nx * ny);
    ps.resize(nt * nx * ny);
    result["eta"]["uncertainty"] = UncertaintyJson(CompareEtaStd(pe, ps, ge, int(nt), int(ny), int(nx), gx, gy));
  }
  cv::Mat mae(int(ny), int(nx), CV_32FC1, const_cast<float*>(m.mae_map.data()));
  cv::Mat mae_img = ErrorImage(mae.clone(), 0.0);
  cv::flip(mae_img.t(), mae_img, -1);  // as the camera sees it: X up, +Y left
  if (nlohmann::json masks = EvaluateSeaMasks(o.run, o.truth); !masks.is_null()) result["sea_mask"] = masks;
  result["truth"] = fs::absolute(o.truth).string();

  // ---- outputs ----
  WriteFolderAtomically(eval_dir, "eval", [&](const fs::path& partial) {
    if (!disparity_error_image.empty()) WriteImage(partial / "disparity_error_000000.png", disparity_error_image);
    WriteImage(partial / "eta_mae_map.png", mae_img);
    // eval.json last, once the images are written (it is itself written atomically).
    WriteJson(o.run / "eval.json", result);
  });
  return result;
}

std::string FormatEvaluation(const nlohmann::json& r) {
  std::ostringstream os;
  char buf[512];
  if (r.contains("disparity")) {
    const auto& d = r["disparity"];
    std::snprintf(buf, sizeof(buf),
                  "disparity            EPE %.3f px, far-field EPE %.3f px, Bad1 %.2f%%, D1 %.2f%%, coverage %.1f%%, "
                  "sigma_t %.3f px (%d frames)\n",
                  double(d["epe_px"]), double(d["far_epe_px"]), double(d["bad1_pct"]), double(d["d1_pct"]),
                  100 * double(d["coverage"]), d["sigma_t_px"].is_number() ? double(d["sigma_t_px"]) : NAN,
                  int(d["frames"]));
    os << buf;
  }
  const auto& e = r["eta"];
  // A number of eval.json, NaN where absent or null (JSON has no NaN; older files lack newer keys).
  auto NumberOr = [](const nlohmann::json& j, const char* key) {
    return j.contains(key) && j[key].is_number() ? double(j[key]) : NAN;
  };
  std::snprintf(buf, sizeof(buf),
                "eta                  R2 %.3f, RMSE %.4f m (%.4f m with each frame's error plane removed), NRMSE %.4f, "
                "MAE %.4f m, Hs %.3f vs %.3f m (%+.1f%%), wave-height gain %.3f (correlation %.3f), coverage %.1f%% "
                "(%d frames)\n",
                double(e["r2"]), double(e["rmse_m"]), NumberOr(e, "rmse_plane_removed_m"),
                double(e["nrmse"]), double(e["mae_m"]), double(e["hs_pred_m"]),
                double(e["hs_gt_m"]), double(e["hs_error_pct"]), NumberOr(e, "gain"), NumberOr(e, "correlation"),
                100 * double(e["coverage"]), int(e["frames"]));
  os << buf;
  if (r.contains("sea_mask")) {
    const auto& m = r["sea_mask"];
    std::snprintf(buf, sizeof(buf), "sea mask             precision %.3f, recall %.3f, IoU %.3f (cam%d, %d frames)\n",
                  double(m["precision"]), double(m["recall"]), double(m["iou"]), int(m["camera"]), int(m["frames"]));
    os << buf;
  }
  return os.str();
}

}  // namespace whvs
