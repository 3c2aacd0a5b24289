// Speed of each stage of `whvs reconstruct` at the paper's resolution (2456x2058, the default
// A1 scene), with Google Benchmark, timed through the same public functions RunReconstruct
// calls, one stage at a time on one stereo pair:
//   rectify      read both raw PNGs + RectifyPair (undistort + rectify, INTER_LINEAR)
//   disparity    DisparityEstimator "sgbm" (WASS defaults: window 13, ...) and "bm", over
//                the disparity range of the pair (ground truth 0.2/99.8 percentiles over the
//                region, widened as RunReconstruct widens its own estimate, multiples of 16):
//                the classical full search (--no-plane-prior); and the default path, SGBM
//                about the sea plane's disparity (focus match + sparse plane + warp + residual)
//   triangulate  TriangulateDisparity over the paper's region + RemoveOutliers
//   plane        FitPlane (RANSAC + IRLS, defaults)
//   grid         GridPoints (mean binning) at dx = 0.1 m onto the points' extent, sea frame
// plus a baseline measured in the same run: the OpenCV remap of both views (as in
// render_bench.cc), the cheapest full pass over a pair, so that numbers from a noisy shared
// machine compare as ratios. At the end the program prints each benchmark's time as a ratio
// to that baseline.
//
// Setup (once, not timed): `whvs synth`'s RunSynth renders one A1 pair into a temporary
// folder (about 5 s), removed at exit.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "whvs/camera/rectification.h"
#include "whvs/camera/wass_calibration.h"
#include "whvs/core/memory.h"
#include "whvs/geometry/gridding.h"
#include "whvs/geometry/plane.h"
#include "whvs/geometry/point_cloud.h"
#include "whvs/io/image.h"
#include "whvs/io/pfm.h"
#include "whvs/pipeline/synth_sequence.h"
#include "whvs/stereo/disparity_estimator.h"
#include "whvs/stereo/photometric.h"
#include "whvs/stereo/plane_prior.h"
#include "whvs/stereo/rectified_pair.h"
#include "whvs/synth/scene.h"

namespace {
namespace fs = std::filesystem;

struct Fixture {
  fs::path dir = fs::temp_directory_path() / ("whvs_bench_reconstruct_" + std::to_string(::getpid()));
  fs::path cam0, cam1;
  whvs::Rectification rect;
  whvs::DisparityOptions sgbm, bm;
  whvs::TriangulationOptions tri;
  cv::Mat inside, left, right, disparity;
  whvs::PointCloud cloud;
  std::vector<Eigen::Vector3f> sea_points;
  whvs::GridSpec grid;

  Fixture() {
    whvs::SynthOptions so;
    so.scene = whvs::ScenePreset("A1");
    so.frames = 1;
    so.out = dir / "run";
    so.preview = false;
    so.velocity = false;
    whvs::RunSynth(so);
    cam0 = so.out / "cam0" / "000000.png";
    cam1 = so.out / "cam1" / "000000.png";
    const cv::Mat first = whvs::ReadGrayImage(cam0);
    const int W = first.cols, H = first.rows;
    const whvs::StereoRig rig = whvs::ReadWassCalibration(so.out / "config", W, H);
    rect = whvs::ComputeRectification(rig, 0.0);
    // As RunReconstruct: pixels of the rectified left image from inside the raw image; the
    // paper's region.
    cv::Mat ones(H, W, CV_8UC1, cv::Scalar(255));
    const bool swap = !rect.cam0_is_left;
    cv::remap(ones, inside, swap ? rect.map1x : rect.map0x, swap ? rect.map1y : rect.map0y, cv::INTER_NEAREST,
              cv::BORDER_CONSTANT, 0);
    cv::erode(inside, inside, cv::Mat(), cv::Point(-1, -1), 2);
    const double sx = W / 2456.0, sy = H / 2058.0;
    tri.region = cv::Rect(int(412 * sx), int(389 * sy), int(1632 * sx), int(1280 * sy)) & cv::Rect(0, 0, W, H);
    // Disparity range from the ground truth over the region.
    const cv::Mat gt = whvs::ReadPfm(so.out / "gt" / "disparity" / "000000.pfm");
    std::vector<float> v;
    for (int y = tri.region.y; y < tri.region.br().y; y += 2)
      for (int x = tri.region.x; x < tri.region.br().x; x += 2)
        if (std::isfinite(gt.at<float>(y, x))) v.push_back(gt.at<float>(y, x));
    std::sort(v.begin(), v.end());
    const double lo = v[size_t(0.002 * v.size())], hi = v[size_t(0.998 * v.size())], pad = 0.15 * (hi - lo) + 4;
    sgbm.method = "sgbm";
    sgbm.min_disparity = std::max(0, int(std::floor((lo - pad) / 16)) * 16);
    sgbm.num_disparities = int(std::ceil((hi + pad) / 16)) * 16 - sgbm.min_disparity;
    bm = sgbm;
    bm.method = "bm";
    std::printf("A1 pair %dx%d, disparity range [%d, %d) px\n", W, H, sgbm.min_disparity,
                sgbm.min_disparity + sgbm.num_disparities);
    // Inputs of the later stages, computed once.
    whvs::RectifyPair(rect, first, whvs::ReadGrayImage(cam1), &left, &right);
    disparity = whvs::DisparityEstimator::Create(sgbm)->Compute(left, right);
    cloud = whvs::TriangulateDisparity(disparity, rect, left, inside, tri);
    whvs::RemoveOutliers(&cloud, tri.stride, whvs::OutlierOptions());
    const whvs::Rigid3 sea_from_cam0 = whvs::SeaFromCam0(whvs::FitPlane(cloud.points, whvs::PlaneFitOptions()).plane);
    for (const auto& p : cloud.points) sea_points.push_back((sea_from_cam0 * p.cast<double>()).cast<float>());
    grid = whvs::GridAround(sea_points, 0.1);
    std::printf("%zu points, grid %d x %d at 0.1 m\n", cloud.points.size(), grid.nx, grid.ny);
  }
  ~Fixture() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  static Fixture& Get() {
    static Fixture f;
    return f;
  }
};

void BM_BaselineRemapPair(benchmark::State& state) {
  auto& f = Fixture::Get();
  cv::Mat a(f.left.size(), CV_8UC1), b(f.left.size(), CV_8UC1), ra, rb;
  cv::randu(a, 0, 255);
  cv::randu(b, 0, 255);
  for (auto _ : state) {
    cv::remap(a, ra, f.rect.map0x, f.rect.map0y, cv::INTER_LINEAR);
    cv::remap(b, rb, f.rect.map1x, f.rect.map1y, cv::INTER_LINEAR);
  }
}

void BM_RectifyReadPair(benchmark::State& state) {
  auto& f = Fixture::Get();
  cv::Mat l, r;
  for (auto _ : state) whvs::RectifyPair(f.rect, whvs::ReadGrayImage(f.cam0), whvs::ReadGrayImage(f.cam1), &l, &r);
}

void BM_DisparitySGBM(benchmark::State& state) {
  auto& f = Fixture::Get();
  auto est = whvs::DisparityEstimator::Create(f.sgbm);
  for (auto _ : state) benchmark::DoNotOptimize(est->Compute(f.left, f.right));
}

// The default path of RunReconstruct: focus matching, sparse matches -> sea-plane disparity
// (stereo/plane_prior.h), warp of the right view, SGBM over the residual range [-32, 32)
// (what RunReconstruct derives for A1), back to disparity.
void BM_DisparitySGBMPlanePrior(benchmark::State& state) {
  auto& f = Fixture::Get();
  whvs::DisparityOptions o = f.sgbm;
  o.min_disparity = -32;
  o.num_disparities = 64;
  auto est = whvs::DisparityEstimator::Create(o);
  const cv::Rect band(0, f.tri.region.y, f.left.cols, f.tri.region.height);
  for (auto _ : state) {
    cv::Mat l = f.left.clone(), r = f.right.clone();
    whvs::MatchFocus(&l, &r, f.tri.region);
    const whvs::DisparityPlaneFit fit = whvs::EstimateDisparityPlane(l, r, band);
    benchmark::DoNotOptimize(whvs::AddPlaneDisparity(est->Compute(l, whvs::WarpRightByPlane(r, fit.plane)), fit.plane));
  }
}

void BM_DisparityBM(benchmark::State& state) {
  auto& f = Fixture::Get();
  auto est = whvs::DisparityEstimator::Create(f.bm);
  for (auto _ : state) benchmark::DoNotOptimize(est->Compute(f.left, f.right));
}

void BM_TriangulateAndOutliers(benchmark::State& state) {
  auto& f = Fixture::Get();
  for (auto _ : state) {
    whvs::PointCloud c = whvs::TriangulateDisparity(f.disparity, f.rect, f.left, f.inside, f.tri);
    whvs::RemoveOutliers(&c, f.tri.stride, whvs::OutlierOptions());
    benchmark::DoNotOptimize(c.points.data());
  }
}

void BM_FitPlane(benchmark::State& state) {
  auto& f = Fixture::Get();
  for (auto _ : state) benchmark::DoNotOptimize(whvs::FitPlane(f.cloud.points, whvs::PlaneFitOptions()));
}

void BM_GridPoints(benchmark::State& state) {
  auto& f = Fixture::Get();
  for (auto _ : state) benchmark::DoNotOptimize(whvs::GridPoints(f.sea_points, f.grid, whvs::GriddingOptions()));
}

// Console output as usual, then every benchmark's time as a ratio to the baseline's.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  // Colours only on a terminal (the table is meant to be pasted).
  RatioReporter() : ConsoleReporter(::isatty(1) ? OO_ColorTabular : OO_Tabular) {}
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const auto& r : runs)
      if (r.run_type == Run::RT_Iteration || r.aggregate_name == "mean")
        times_.emplace_back(r.benchmark_name(), r.GetAdjustedRealTime() * (r.time_unit == benchmark::kMillisecond ? 1e-3 : 1.0));
  }
  void Finalize() override {
    ConsoleReporter::Finalize();
    double base = 0;
    for (const auto& [name, t] : times_)
      if (name.rfind("BM_BaselineRemapPair", 0) == 0) base = t;
    if (base <= 0) return;
    std::printf("\n%-40s %12s %10s\n", "benchmark", "time (ms)", "ratio");
    for (const auto& [name, t] : times_) std::printf("%-40s %12.1f %10.1f\n", name.c_str(), t * 1e3, t / base);
  }

 private:
  std::vector<std::pair<std::string, double>> times_;  // seconds
};

}  // namespace

BENCHMARK(BM_BaselineRemapPair)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_RectifyReadPair)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_DisparitySGBM)->Unit(benchmark::kMillisecond)->MinTime(4.0);
BENCHMARK(BM_DisparitySGBMPlanePrior)->Unit(benchmark::kMillisecond)->MinTime(4.0);
BENCHMARK(BM_DisparityBM)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_TriangulateAndOutliers)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_FitPlane)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_GridPoints)->Unit(benchmark::kMillisecond)->MinTime(1.0);

int main(int argc, char** argv) {
  whvs::TuneAllocatorForLargeBuffers();  // as the whvs CLI does
  benchmark::Initialize(&argc, argv);
  Fixture::Get();  // render the pair before any timing
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  return 0;
}
