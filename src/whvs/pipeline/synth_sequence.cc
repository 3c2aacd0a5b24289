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
#include "whvs/synth/occlusion.h"
#include "whvs/synth/renderer.h"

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
                 ") of cam0 looks at or above the horizon; the region must see only the sea");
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
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const Eigen::Vector3d pc = geometry.cam0_from_sea * Eigen::Vector3d(grid.x[i], grid.y[j], 0);
      if (pc.z() <= 0) continue;
      const Eigen::Vector2d px = c.Project(pc);
      grid.valid[size_t(j) * nx + i] = px.x() >= r.u0 && px.x() < r.u1 && px.y() >= r.v0 && px.y() < r.v1;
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
  std::snprintf(buf, sizeof(buf), "%s %d x %d points, X %.1f .. %.1f m, Y %.1f .. %.1f m\n",
                ground_truth ? "GT grid             " : "grid (not written)  ", grid_nx, grid_ny, grid_x_min,
                grid_x_max, grid_y_min, grid_y_max);
  os << buf;
  return os.str();
}

SynthSummary RunSynth(const SynthOptions& o) {
  o.Check();
  if (o.threads > 0) omp_set_num_threads(o.threads);
  const Scene& scene = o.scene;
  const SceneGeometry geometry = BuildSceneGeometry(scene);
  const Rectification rect = ComputeRectification(geometry.rig, 0.0);
  const SeaGrid grid = MakeSeaGrid(scene, geometry);  // also validates the region
  std::unique_ptr<SeaSurface> sea;
  if (!scene.flat_sea) sea = std::make_unique<SeaSurface>(scene.sea);
  StereoRenderer renderer(scene, geometry, rect);

  // Everything goes to <out>.partial, renamed to <out> when complete.
  const fs::path out = NormalizePath(o.out);
  const fs::path partial = MakePartialFolder(out, "synth");
  const char* dirs[] = {"config", "cam0", "cam1", "rectified/cam0", "rectified/cam1", "gt/disparity", "gt/valid",
                        "masks/cam0", "masks/cam1", "preview"};
  for (const char* d : dirs) fs::create_directories(partial / d);

  SynthSummary summary;
  std::future<void> pending;  // background writes of the previous frame
  const bool occlude = scene.occlusion.pattern != "none" && scene.occlusion.ratio > 0;
  const auto t_start = std::chrono::steady_clock::now();
  try {
    WriteWassCalibration(geometry.rig, partial / "config");
    nlohmann::json sj = SceneToJson(scene);
    WriteJson(partial / "scene.json", sj);

    const int nx = int(grid.x.size()), ny = int(grid.y.size());
    const std::vector<double>& depths = scene.velocity_depths;
    const int nz = int(depths.size());
    std::unique_ptr<NetcdfWriter> eta_nc, vel_nc;
    auto add_coords = [&](NetcdfWriter& w) {
      w.AddDimension("time", 0);
      w.AddDimension("y", ny);
      w.AddDimension("x", nx);
      w.AddVariable("time", NcType::kDouble, {"time"});
      w.SetAttribute("time", "units", "s");
      w.SetAttribute("time", "long_name", "time since the first frame");
      w.SetAttribute("time", "axis", "T");
      w.AddVariable("x", NcType::kDouble, {"x"});
      w.SetAttribute("x", "units", "m");
      w.SetAttribute("x", "long_name", "sea-frame X (horizontal projection of cam0's optical axis)");
      w.SetAttribute("x", "axis", "X");
      w.AddVariable("y", NcType::kDouble, {"y"});
      w.SetAttribute("y", "units", "m");
      w.SetAttribute("y", "long_name", "sea-frame Y (Z x X, to the left of the view)");
      w.SetAttribute("y", "axis", "Y");
      w.SetAttribute("", "Conventions", "CF-1.8");
      w.SetAttribute("", "source", std::string("whvs ") + WHVS_VERSION + " synth (ground truth)");
      w.SetAttribute("", "fps", o.fps);
      w.SetAttribute("", "baseline_m", geometry.rig.Baseline());
      w.SetAttribute("", "sea_frame",
                     "Z up, mean sea level Z = 0, origin below cam0's centre, X along cam0's view");
      w.SetAttribute("", "scene", sj.dump());
    };
    if (o.ground_truth) {
      eta_nc = std::make_unique<NetcdfWriter>(partial / "gt" / "eta.nc");
      add_coords(*eta_nc);
      eta_nc->AddVariable("eta", NcType::kFloat, {"time", "y", "x"});
      eta_nc->SetAttribute("eta", "units", "m");
      eta_nc->SetAttribute("eta", "long_name", "sea surface elevation above mean sea level");
      eta_nc->SetAttribute("eta", "standard_name", "sea_surface_height_above_mean_sea_level");
      eta_nc->AddVariable("valid", NcType::kUByte, {"y", "x"});
      eta_nc->SetAttribute("valid", "long_name", "1 where the point lies in the footprint of the reconstruction region");
      eta_nc->SetAttribute("valid", "units", "1");
      eta_nc->SetAttribute("", "title", "WHVS synthetic sea: exact surface elevation");
      eta_nc->EndDefine();
      eta_nc->Write("x", grid.x);
      eta_nc->Write("y", grid.y);
      eta_nc->Write("valid", grid.valid);
      if (o.velocity) {
        vel_nc = std::make_unique<NetcdfWriter>(partial / "gt" / "velocity.nc");
        add_coords(*vel_nc);
        vel_nc->AddDimension("z", nz);
        vel_nc->AddVariable("z", NcType::kDouble, {"z"});
        vel_nc->SetAttribute("z", "units", "m");
        vel_nc->SetAttribute("z", "positive", "up");
        vel_nc->SetAttribute("z", "long_name", "depth level (0 = mean sea level, linear theory)");
        vel_nc->SetAttribute("z", "axis", "Z");
        const char* names[] = {"u", "v", "w"};
        const char* longs[] = {"velocity along X", "velocity along Y", "vertical velocity (up)"};
        for (int k = 0; k < 3; ++k) {
          vel_nc->AddVariable(names[k], NcType::kFloat, {"time", "z", "y", "x"});
          vel_nc->SetAttribute(names[k], "units", "m s-1");
          vel_nc->SetAttribute(names[k], "long_name", std::string("linear-theory ") + longs[k]);
        }
        vel_nc->SetAttribute("", "title", "WHVS synthetic sea: exact linear-theory velocity field");
        vel_nc->EndDefine();
        vel_nc->Write("x", grid.x);
        vel_nc->Write("y", grid.y);
        vel_nc->Write("z", depths);
      }
    }

    const cv::Rect region(scene.region.u0, scene.region.v0, scene.region.u1 - scene.region.u0,
                          scene.region.v1 - scene.region.v0);
    double dmin = 1e300, dmax = -1e300, valid_sum = 0;
    Progress progress("synth", o.frames, "pairs");
    std::vector<float> field(size_t(nx) * ny);
    for (int i = 0; i < o.frames; ++i) {
      // The image files of frame i are encoded and written in the background while frame
      // i + 1 renders (one frame in flight; NetCDF stays on this thread).
      std::vector<std::function<void()>> jobs;
      const double t = o.t0 + i / o.fps;
      if (sea) sea->SetTime(t);
      cv::Mat img[2];
      for (int cam = 0; cam < 2 && o.images; ++cam) {
        img[cam] = renderer.Render(sea.get(), cam, i, t);
        if (occlude) {
          const cv::Mat mask = MakeOcclusionMask(img[cam].size(), region, scene.occlusion.pattern,
                                                 scene.occlusion.ratio,
                                                 scene.occlusion.seed * 1000003ull + uint64_t(i) * 2 + cam);
          ApplyOcclusion(&img[cam], mask, scene.occlusion.fill_dn);
          jobs.push_back([=] { WriteImage(partial / "masks" / (cam ? "cam1" : "cam0") / FrameName(i, "png"), mask); });
        }
        const cv::Mat raw = img[cam];
        jobs.push_back([=] { WriteImage(partial / (cam ? "cam1" : "cam0") / FrameName(i, "png"), raw); });
      }
      cv::Mat rect_img[2];
      if (o.images && (o.rectified || o.preview)) {
        cv::remap(img[0], rect_img[0], rect.map0x, rect.map0y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
        cv::remap(img[1], rect_img[1], rect.map1x, rect.map1y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
      }
      if (o.images && o.rectified) {
        const cv::Mat r0 = rect_img[0], r1 = rect_img[1];
        jobs.push_back([=] { WriteImage(partial / "rectified/cam0" / FrameName(i, "png"), r0); });
        jobs.push_back([=] { WriteImage(partial / "rectified/cam1" / FrameName(i, "png"), r1); });
      }
      if (o.ground_truth) {
        cv::Mat disparity, valid;
        if (o.images) {
          renderer.GroundTruthDisparity(sea.get(), &disparity, &valid);
          jobs.push_back([=] { WritePfm(partial / "gt/disparity" / FrameName(i, "pfm"), disparity); });
          jobs.push_back([=] { WriteImage(partial / "gt/valid" / FrameName(i, "png"), valid); });
        }
        long nvalid = 0;
        for (int v = region.y; v < region.y + region.height && o.images; ++v)
          for (int u = region.x; u < region.x + region.width; ++u) {
            const float d = disparity.at<float>(v, u);
            if (std::isfinite(d)) {
              ++nvalid;
              dmin = std::min(dmin, double(d));
              dmax = std::max(dmax, double(d));
            }
          }
        valid_sum += double(nvalid) / region.area();
        // eta on the grid
#pragma omp parallel for schedule(static)
        for (int j = 0; j < ny; ++j)
          for (int k = 0; k < nx; ++k) field[size_t(j) * nx + k] = sea ? float(sea->Height(grid.x[k], grid.y[j])) : 0.f;
        const std::vector<double> tv{t - o.t0};
        eta_nc->WriteSlab("time", {size_t(i)}, {1}, tv.data());
        eta_nc->WriteSlab("eta", {size_t(i), 0, 0}, {1, size_t(ny), size_t(nx)}, field.data());
        if (vel_nc) {
          if (sea) sea->PrepareVelocities(depths);
          vel_nc->WriteSlab("time", {size_t(i)}, {1}, tv.data());
          std::vector<float> uu(field.size()), vv(field.size()), ww(field.size());
          for (int z = 0; z < nz; ++z) {
#pragma omp parallel for schedule(static)
            for (int j = 0; j < ny; ++j)
              for (int k = 0; k < nx; ++k) {
                const Velocity vel = sea ? sea->EvaluateVelocity(grid.x[k], grid.y[j], depths[z]) : Velocity{};
                const size_t q = size_t(j) * nx + k;
                uu[q] = float(vel.u), vv[q] = float(vel.v), ww[q] = float(vel.w);
              }
            const std::vector<size_t> start{size_t(i), size_t(z), 0, 0}, count{1, 1, size_t(ny), size_t(nx)};
            vel_nc->WriteSlab("u", start, count, uu.data());
            vel_nc->WriteSlab("v", start, count, vv.data());
            vel_nc->WriteSlab("w", start, count, ww.data());
          }
        }
        if (i == 0 && o.preview) {
          if (o.images) {
            double lo = 0, hi = 0;
            cv::minMaxLoc(disparity, &lo, &hi, nullptr, nullptr, valid);
            cv::Mat small;
            cv::resize(ColourMap(disparity, lo, hi), small, cv::Size(), 0.25, 0.25, cv::INTER_AREA);
            WriteImage(partial / "preview/disparity_000000.png", small);
          }
          cv::Mat eta_img(ny, nx, CV_32FC1, field.data());
          cv::Mat eta_show = eta_img.clone();
          for (int j = 0; j < ny; ++j)
            for (int k = 0; k < nx; ++k)
              if (!grid.valid[size_t(j) * nx + k]) eta_show.at<float>(j, k) = NAN;
          const double a = 2.0 * scene.sea.spectrum.hs / 2;
          // As the camera sees it: X (away from the camera) up the page, +Y to the left.
          cv::Mat eta_col = ColourMap(eta_show.t(), -a, a);
          cv::flip(eta_col, eta_col, -1);
          cv::resize(eta_col, eta_col, cv::Size(), 3, 3, cv::INTER_NEAREST);
          WriteImage(partial / "preview/eta_000000.png", eta_col);
        }
      }
      if (i == 0 && o.preview && o.images) {
        cv::Mat a, b, pair;
        cv::resize(img[0], a, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
        cv::resize(img[1], b, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
        cv::hconcat(a, b, pair);
        WriteImage(partial / "preview/pair_000000.png", pair);
        cv::Mat r0, r1, rp;
        cv::resize(rect_img[0], r0, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
        cv::resize(rect_img[1], r1, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
        cv::hconcat(r0, r1, rp);
        cv::cvtColor(rp, rp, cv::COLOR_GRAY2BGR);
        for (int y = 0; y < rp.rows; y += rp.rows / 12) cv::line(rp, {0, y}, {rp.cols - 1, y}, {0, 200, 255}, 1);
        WriteImage(partial / "preview/rectified_000000.png", rp);
      }
      if (pending.valid()) pending.get();  // rethrows a failed write
      pending = std::async(std::launch::async, [jobs = std::move(jobs)] {
        for (const auto& job : jobs) job();
      });
      progress.Advance();
    }
    if (pending.valid()) pending.get();
    progress.Finish();

    // run.json: what, besides scene.json, reproduces this run.
    nlohmann::json run;
    run["software"] = std::string("whvs ") + WHVS_VERSION;
    run["frames"] = o.frames;
    run["fps"] = o.fps;
    run["t0_s"] = o.t0;
    run["exposure"] = renderer.exposure();
    run["reproduce"] = "whvs synth --scene scene.json --frames " + std::to_string(o.frames) + " --fps " +
                       std::to_string(o.fps) + " --t0 " + std::to_string(o.t0) + " --out OUT";
    WriteJson(partial / "run.json", run);
    if (eta_nc) eta_nc->Close();
    if (vel_nc) vel_nc->Close();
    if (o.ground_truth) {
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
      WriteJson(partial / "gt" / "spectrum.json", spec);
      summary.realized_hm0 = spec["realized_hm0_m"];
    }
    summary.disparity_min = dmin;
    summary.disparity_max = dmax;
    summary.valid_fraction = o.ground_truth ? valid_sum / o.frames : 0;
  } catch (...) {
    if (pending.valid()) pending.wait();  // let the background writes finish before cleaning up
    std::error_code ec;
    fs::remove_all(partial, ec);
    throw;
  }
  if (!occlude || !o.images) {
    fs::remove_all(partial / "masks");
  }
  if (!o.images) {
    for (const char* d : {"cam0", "cam1", "gt/disparity", "gt/valid"}) fs::remove_all(partial / d);
  }
  if (!o.rectified || !o.images) fs::remove_all(partial / "rectified");
  if (!o.preview) fs::remove_all(partial / "preview");
  if (!o.ground_truth) fs::remove_all(partial / "gt");
  ReplaceFolder(partial, out);
  summary.frames = o.frames;
  summary.images = o.images;
  summary.ground_truth = o.ground_truth;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  summary.seconds_per_pair = summary.seconds / o.frames;
  summary.grid_nx = int(grid.x.size());
  summary.grid_ny = int(grid.y.size());
  summary.grid_x_min = grid.x.front(), summary.grid_x_max = grid.x.back();
  summary.grid_y_min = grid.y.front(), summary.grid_y_max = grid.y.back();
  return summary;
}

}  // namespace whvs
