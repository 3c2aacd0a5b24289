// Tests of triangulation, outlier removal, the mean plane, the sea frame and gridding.
// Tolerances come from the geometry (float storage, the ground truth's own accuracy) or from
// the statistics of the estimators, as stated at each assertion.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <set>

#include "whvs/core/error.h"
#include "whvs/geometry/gridding.h"
#include "whvs/geometry/plane.h"
#include "whvs/geometry/point_cloud.h"
#include "whvs/synth/renderer.h"
#include "whvs/synth/sea_surface.h"
#include "whvs/synth/test_scenes.h"

namespace whvs {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// One synthetic A1 frame at quarter resolution with its exact ground-truth disparity
// (shared by the tests: rendering it is the slow part).
struct Frame {
  Scene scene;
  SceneGeometry geometry;
  Rectification rect;
  std::unique_ptr<SeaSurface> sea;
  cv::Mat disparity, valid;
  cv::Rect region;
};

const Frame& SyntheticFrame() {
  static const Frame* frame = [] {
    auto* f = new Frame;
    f->scene = testing::ScaledScene("A1", 0.25);
    f->geometry = BuildSceneGeometry(f->scene);
    f->rect = ComputeRectification(f->geometry.rig);
    f->sea = std::make_unique<SeaSurface>(f->scene.sea);
    f->sea->SetTime(3.7);
    StereoRenderer renderer(f->scene, f->geometry, f->rect);
    renderer.GroundTruthDisparity(f->sea.get(), &f->disparity, &f->valid);
    const auto& r = f->scene.region;
    f->region = cv::Rect(r.u0, r.v0, r.u1 - r.u0, r.v1 - r.v0);
    return f;
  }();
  return *frame;
}

// Reference ray angle (rad) at the point triangulated from (u, v, d), from the camera centres
// in cam0's frame (independent of the implementation's rectified-frame formula).
double ReferenceRayAngle(const Rectification& rect, const StereoRig& rig, int u, int v, double d) {
  const Eigen::Vector3d p = rect.Triangulate(u, v, d);
  const Eigen::Vector3d a = p, b = p - rig.Cam1CentreInCam0();
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

std::vector<cv::Point> ValidPixels(const Frame& f, int stride) {
  std::vector<cv::Point> out;
  for (int v = f.region.y; v < f.region.y + f.region.height; v += stride)
    for (int u = f.region.x; u < f.region.x + f.region.width; u += stride) {
      const float d = f.disparity.at<float>(v, u);
      if (std::isfinite(d) && d > 0) out.emplace_back(u, v);
    }
  return out;
}

bool SamePixels(const std::vector<cv::Point>& a, const std::vector<cv::Point>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i] != b[i]) return false;
  return true;
}

// A threshold half-way between two consecutive distinct sorted values near quantile q,
// so that no value lies within rounding of it.
double SplitAt(std::vector<double> values, double q) {
  std::sort(values.begin(), values.end());
  size_t k = size_t(q * (values.size() - 1));
  while (k + 1 < values.size() && !(values[k + 1] > values[k] * (1 + 1e-9))) ++k;
  return 0.5 * (values[k] + values[k + 1]);
}

// ---------------------------------------------------------------------------------------
// Triangulation

TEST(Triangulate, GroundTruthDisparityLandsOnTheSurface) {
  const Frame& f = SyntheticFrame();
  TriangulationOptions opt;
  opt.region = f.region;
  const PointCloud cloud = TriangulateDisparity(f.disparity, f.rect, cv::Mat(), cv::Mat(), opt);
  const std::vector<cv::Point> expected = ValidPixels(f, 1);
  // Every valid GT pixel of the region is kept: ray angles are >= B / 45 m ~ 2.6 deg there,
  // far above the default 0.05 deg.
  ASSERT_TRUE(SamePixels(cloud.pixels, expected)) << cloud.size() << " vs " << expected.size();
  EXPECT_GT(double(cloud.size()) / f.region.area(), 0.9);  // a few % hidden behind crests

  const Rigid3 sea_from_cam0 = f.geometry.cam0_from_sea.Inverse();
  double max_err = 0, sum2 = 0, max_closed_form = 0;
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d p = cloud.points[i].cast<double>();
    const Eigen::Vector3d ps = sea_from_cam0 * p;
    const double e = ps.z() - f.sea->Height(ps.x(), ps.y());
    max_err = std::max(max_err, std::fabs(e));
    sum2 += e * e;
    const cv::Point& px = cloud.pixels[i];
    const Eigen::Vector3d ref = f.rect.Triangulate(px.x, px.y, f.disparity.at<float>(px.y, px.x));
    max_closed_form = std::max(max_closed_form, (p - ref).norm() / ref.norm());
  }
  std::printf("triangulated %zu GT pixels: sea-frame Z - eta: max %.2e m, rms %.2e m\n", cloud.size(), max_err,
              std::sqrt(sum2 / cloud.size()));
  // The ground truth itself is exact to ~2e-4 m (renderer_test); float storage of points
  // (ulp 4e-6 m at 40 m) and of disparities (relative 6e-8) add micrometres. Requirement: 1 mm.
  EXPECT_LT(max_err, 1e-3);
  // Same point as Rectification::Triangulate up to float rounding (2^-24 relative, a few ulps).
  EXPECT_LT(max_closed_form, 1e-6);

  // Stride: every second pixel of the region in u and v, the same points.
  opt.stride = 2;
  const PointCloud strided = TriangulateDisparity(f.disparity, f.rect, cv::Mat(), cv::Mat(), opt);
  EXPECT_TRUE(SamePixels(strided.pixels, ValidPixels(f, 2)));
}

TEST(Triangulate, FiltersDropExactlyThePixelsTheyShould) {
  const Frame& f = SyntheticFrame();
  const std::vector<cv::Point> all = ValidPixels(f, 2);
  std::vector<double> angles, ranges;
  for (const cv::Point& p : all) {
    const double d = f.disparity.at<float>(p.y, p.x);
    angles.push_back(ReferenceRayAngle(f.rect, f.geometry.rig, p.x, p.y, d));
    ranges.push_back(f.rect.Triangulate(p.x, p.y, d).norm());
  }
  // Thresholds splitting the region near its median (far half has the small ray angles).
  const double angle_min = SplitAt(angles, 0.5), range_max = SplitAt(ranges, 0.4);
  // A left image with a pattern of intensities and a mask with holes.
  cv::Mat left(f.disparity.size(), CV_8UC1), mask(f.disparity.size(), CV_8UC1);
  for (int v = 0; v < left.rows; ++v)
    for (int u = 0; u < left.cols; ++u) {
      left.at<uint8_t>(v, u) = uint8_t((u * 37 + v * 11) % 256);
      const bool hole = (u + 2 * v) % 7 == 0 || (u > 200 && u < 260 && v > 150 && v < 220);
      mask.at<uint8_t>(v, u) = hole ? 0 : 255;
    }
  const int saturation = 200;

  struct Case {
    const char* name;
    bool angle, range, sat, mask;
  };
  const Case cases[] = {{"none", false, false, false, false}, {"ray angle", true, false, false, false},
                        {"range", false, true, false, false}, {"saturation", false, false, true, false},
                        {"mask", false, false, false, true},  {"all", true, true, true, true}};
  for (const Case& c : cases) {
    TriangulationOptions opt;
    opt.region = f.region;
    opt.stride = 2;
    opt.min_ray_angle_deg = c.angle ? angle_min / kDeg : 0.0;
    opt.max_range = c.range ? range_max : 0.0;
    opt.saturation_dn = c.sat ? saturation : 256;
    std::vector<cv::Point> expected;
    for (size_t i = 0; i < all.size(); ++i) {
      const cv::Point& p = all[i];
      if (c.angle && angles[i] < angle_min) continue;
      if (c.range && ranges[i] > range_max) continue;
      if (c.sat && left.at<uint8_t>(p.y, p.x) >= saturation) continue;
      if (c.mask && mask.at<uint8_t>(p.y, p.x) == 0) continue;
      expected.push_back(p);
    }
    const PointCloud cloud = TriangulateDisparity(f.disparity, f.rect, left, c.mask ? mask : cv::Mat(), opt);
    EXPECT_TRUE(SamePixels(cloud.pixels, expected))
        << c.name << ": kept " << cloud.size() << ", expected " << expected.size() << " of " << all.size();
    if (c.angle || c.range) {  // they really split the region
      EXPECT_GT(expected.size(), all.size() / 4) << c.name;
      EXPECT_LT(expected.size(), 3 * all.size() / 4) << c.name;
    }
  }
}

TEST(Triangulate, Cam1AsTheLeftCamera) {
  // Swapping the cameras of the synthetic rig makes cam1 the rectified left camera.
  const Frame& f = SyntheticFrame();
  StereoRig swapped;
  swapped.cam0 = f.geometry.rig.cam1;
  swapped.cam1 = f.geometry.rig.cam0;
  swapped.cam1_from_cam0 = f.geometry.rig.cam1_from_cam0.Inverse();
  const Rectification rect = ComputeRectification(swapped);
  ASSERT_FALSE(rect.cam0_is_left);
  cv::Mat d(rect.height, rect.width, CV_32FC1);
  for (int v = 0; v < d.rows; ++v)
    for (int u = 0; u < d.cols; ++u) d.at<float>(v, u) = float(12.0 + 60.0 * v / d.rows + 0.01 * u);
  TriangulationOptions opt;
  opt.stride = 3;
  opt.min_ray_angle_deg = 0;
  const PointCloud cloud = TriangulateDisparity(d, rect, cv::Mat(), cv::Mat(), opt);
  ASSERT_EQ(cloud.size(), size_t((d.rows + 2) / 3) * ((d.cols + 2) / 3));
  std::vector<double> angles;
  double max_rel = 0;
  for (size_t i = 0; i < cloud.size(); ++i) {
    const cv::Point& p = cloud.pixels[i];
    const Eigen::Vector3d ref = rect.Triangulate(p.x, p.y, d.at<float>(p.y, p.x));
    max_rel = std::max(max_rel, (cloud.points[i].cast<double>() - ref).norm() / ref.norm());
    angles.push_back(ReferenceRayAngle(rect, swapped, p.x, p.y, d.at<float>(p.y, p.x)));
  }
  EXPECT_LT(max_rel, 1e-6);  // float rounding of the stored points
  // The ray-angle filter with the cameras swapped.
  opt.min_ray_angle_deg = SplitAt(angles, 0.3) / kDeg;
  const PointCloud filtered = TriangulateDisparity(d, rect, cv::Mat(), cv::Mat(), opt);
  std::vector<cv::Point> expected;
  for (size_t i = 0; i < cloud.size(); ++i)
    if (angles[i] >= opt.min_ray_angle_deg * kDeg) expected.push_back(cloud.pixels[i]);
  EXPECT_TRUE(SamePixels(filtered.pixels, expected)) << filtered.size() << " vs " << expected.size();
}

TEST(Triangulate, BadInputIsAnError) {
  const Frame& f = SyntheticFrame();
  TriangulationOptions opt;
  EXPECT_THROW(TriangulateDisparity(cv::Mat(), f.rect, cv::Mat(), cv::Mat(), opt), Error);
  EXPECT_THROW(TriangulateDisparity(cv::Mat(10, 10, CV_32FC1, cv::Scalar(5)), f.rect, cv::Mat(), cv::Mat(), opt),
               Error);  // wrong size
  cv::Mat d8;
  f.disparity.convertTo(d8, CV_8U);
  EXPECT_THROW(TriangulateDisparity(d8, f.rect, cv::Mat(), cv::Mat(), opt), Error);
  EXPECT_THROW(TriangulateDisparity(f.disparity, f.rect, cv::Mat(5, 5, CV_8UC1), cv::Mat(), opt), Error);
  EXPECT_THROW(TriangulateDisparity(f.disparity, f.rect, cv::Mat(), cv::Mat(f.disparity.size(), CV_32FC1), opt),
               Error);
  TriangulationOptions bad = opt;
  bad.region = cv::Rect(f.disparity.cols - 10, 0, 20, 20);
  EXPECT_THROW(TriangulateDisparity(f.disparity, f.rect, cv::Mat(), cv::Mat(), bad), Error);
  bad = opt;
  bad.stride = 0;
  EXPECT_THROW(TriangulateDisparity(f.disparity, f.rect, cv::Mat(), cv::Mat(), bad), Error);
  bad = opt;
  bad.min_ray_angle_deg = -1;
  EXPECT_THROW(bad.Check(), Error);
  bad = opt;
  bad.max_range = -5;
  EXPECT_THROW(bad.Check(), Error);
}

// ---------------------------------------------------------------------------------------
// Outlier removal

TEST(RemoveOutliers, RemovesInjectedClustersAndKeepsTheSea) {
  const Frame& f = SyntheticFrame();
  TriangulationOptions opt;
  opt.region = f.region;
  const PointCloud sea = TriangulateDisparity(f.disparity, f.rect, cv::Mat(), cv::Mat(), opt);
  const size_t n_sea = sea.size();

  // The clean sea: only small islands cut off by crest occlusions can go.
  PointCloud clean = sea;
  const size_t removed_clean = RemoveOutliers(&clean, 1, OutlierOptions());
  std::printf("clean sea: %zu of %zu points removed\n", removed_clean, n_sea);
  EXPECT_LT(double(removed_clean) / n_sea, 0.005);

  // Inject 5% of outliers: a near cluster (x0.6 range, e.g. a structure) and a far one
  // (x1.5, a mismatch patch), 2.5% of the points each, and 300 isolated near/far points.
  PointCloud cloud = sea;
  std::set<std::pair<int, int>> injected;
  const int pw = int(std::sqrt(0.025 * n_sea)), ph = pw;  // patches of ~2.5% of the points
  auto inject_patch = [&](int u0, int v0, float scale) {
    for (size_t i = 0; i < cloud.size(); ++i) {
      const cv::Point& p = cloud.pixels[i];
      if (p.x >= u0 && p.x < u0 + pw && p.y >= v0 && p.y < v0 + ph) {
        cloud.points[i] *= scale;
        injected.insert({p.x, p.y});
      }
    }
  };
  inject_patch(f.region.x + f.region.width / 5, f.region.y + f.region.height / 4, 0.6f);
  inject_patch(f.region.x + 3 * f.region.width / 5, f.region.y + f.region.height / 2, 1.5f);
  std::mt19937_64 gen(5);
  for (int k = 0; k < 300; ++k) {
    const size_t i = gen() % cloud.size();
    if (injected.count({cloud.pixels[i].x, cloud.pixels[i].y})) continue;
    cloud.points[i] *= (k % 2) ? 0.5f : 2.0f;
    injected.insert({cloud.pixels[i].x, cloud.pixels[i].y});
  }
  const double injected_fraction = double(injected.size()) / n_sea;
  EXPECT_GT(injected_fraction, 0.045);
  EXPECT_LT(injected_fraction, 0.055);

  PointCloud kept_loose = cloud;  // with a 1% component floor, the 2.5% patches stay
  OutlierOptions loose;
  loose.min_component_fraction = 0.01;
  RemoveOutliers(&kept_loose, 1, loose);

  const size_t removed = RemoveOutliers(&cloud, 1, OutlierOptions());
  size_t injected_left = 0;
  for (const cv::Point& p : cloud.pixels) injected_left += injected.count({p.x, p.y});
  const size_t sea_left = cloud.size() - injected_left;
  std::printf("injected %zu outliers (%.2f%%): removed %zu, outliers left %zu, sea kept %zu of %zu\n",
              injected.size(), 100 * injected_fraction, removed, injected_left, sea_left,
              n_sea - injected.size());
  EXPECT_EQ(injected_left, 0u);
  // The sea loses at most what the clean run lost plus the pixels isolated by the injected
  // points (300 single points can each cut off at most a few neighbours).
  EXPECT_GE(double(sea_left), double(n_sea - injected.size() - removed_clean) - 300.0);
  EXPECT_GT(double(sea_left) / (n_sea - injected.size()), 0.99);
  // Order preserved: still row-major.
  for (size_t i = 1; i < cloud.size(); ++i)
    ASSERT_TRUE(cloud.pixels[i - 1].y < cloud.pixels[i].y ||
                (cloud.pixels[i - 1].y == cloud.pixels[i].y && cloud.pixels[i - 1].x < cloud.pixels[i].x));
  EXPECT_GT(kept_loose.size(), cloud.size() + 2 * size_t(0.02 * n_sea));

  // Two points at one pixel, or pixels off the stated stride grid (a stride-1 cloud with
  // stride 2 given), are errors; so are bad options.
  PointCloud odd = sea;
  odd.pixels[1] = odd.pixels[0];
  EXPECT_THROW(RemoveOutliers(&odd, 1, OutlierOptions()), Error);
  PointCloud off = sea;
  EXPECT_THROW(RemoveOutliers(&off, 2, OutlierOptions()), Error);
  OutlierOptions bad;
  bad.max_depth_gap = 0;
  EXPECT_THROW(RemoveOutliers(&off, 1, bad), Error);
}

// ---------------------------------------------------------------------------------------
// Plane fit

// Points on the plane n.x + d = 0 (patch of 20 x 20 m in-plane coordinates), with Gaussian
// noise sigma along n, and a fraction of uniform junk in the bounding box (+2 m).
std::vector<Eigen::Vector3f> NoisyPlane(const Eigen::Vector3d& n, double d, int count, double sigma,
                                        double outlier_fraction, uint64_t seed) {
  std::mt19937_64 gen(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const Eigen::Vector3d e1 = n.unitOrthogonal(), e2 = n.cross(e1);
  const Eigen::Vector3d foot = -d * n;
  const int n_out = int(outlier_fraction * count), n_in = count - n_out;
  std::vector<Eigen::Vector3f> pts;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;
  for (int i = 0; i < n_in; ++i) {
    const Eigen::Vector3d p = foot + (uni(gen) * 20 - 5) * e1 + (uni(gen) * 20 - 10) * e2 + noise(gen) * n;
    pts.push_back(p.cast<float>());
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  lo.array() -= 2;
  hi.array() += 2;
  for (int i = 0; i < n_out; ++i) {
    const Eigen::Vector3d u(uni(gen), uni(gen), uni(gen));
    pts.push_back((lo + u.cwiseProduct(hi - lo)).cast<float>());
  }
  std::shuffle(pts.begin(), pts.end(), gen);
  return pts;
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) / kDeg;
}

TEST(FitPlane, RecoversAPlaneWithThirtyPercentOutliers) {
  // A sea-like plane 20 m from cam0 (normal towards the camera, up and back in cam0 axes).
  const Eigen::Vector3d n = Eigen::Vector3d(0.05, -0.8, -0.6).normalized();
  const double d = 20.0, sigma = 0.02;
  const auto pts = NoisyPlane(n, d, 100000, sigma, 0.3, 42);
  const PlaneFit fit = FitPlane(pts, PlaneFitOptions());
  const double angle = AngleDeg(fit.plane.n, n);
  std::printf("30%% junk: normal error %.2e deg, offset error %.2e m, inliers %.4f, rms %.4f m, threshold %.4f m\n",
              angle, fit.plane.d - d, fit.inlier_fraction, fit.rms, fit.threshold);
  // Statistical errors of a 70,000-point fit with 2 cm noise over 20 m: ~1e-3 deg and
  // ~1e-4 m; the requirements (0.05 deg, 1 mm) leave a margin for the junk near the plane.
  EXPECT_LT(angle, 0.05);
  EXPECT_LT(std::fabs(fit.plane.d - d), 1e-3);
  EXPECT_GT(fit.plane.d, 0);
  // Inliers: 70% minus the 0.27% beyond 3 sigma, plus the junk within +-3 sigma of the plane
  // (< 1%); rms of a Gaussian truncated at 3 sigma is 0.986 sigma; threshold 3 sigma.
  EXPECT_NEAR(fit.inlier_fraction, 0.70, 0.012);
  EXPECT_NEAR(fit.rms, 0.986 * sigma, 0.05 * sigma);
  EXPECT_NEAR(fit.threshold, 3 * sigma, 0.3 * sigma);
  EXPECT_EQ(fit.points, pts.size());
  EXPECT_EQ(fit.used, pts.size());

  // Deterministic for a seed; another seed gives (almost) the same plane.
  const PlaneFit again = FitPlane(pts, PlaneFitOptions());
  EXPECT_EQ(again.plane.n, fit.plane.n);
  EXPECT_EQ(again.plane.d, fit.plane.d);
  PlaneFitOptions other;
  other.seed = 99;
  other.max_points = 20000;  // a subsample
  const PlaneFit sub = FitPlane(pts, other);
  EXPECT_EQ(sub.used, 20000u);
  EXPECT_LT(AngleDeg(sub.plane.n, n), 0.05);
  EXPECT_LT(std::fabs(sub.plane.d - d), 1e-3);
}

TEST(FitPlane, SixtyPercentOutliersAndAGivenThreshold) {
  const Eigen::Vector3d n = Eigen::Vector3d(-0.1, -0.7, -0.7).normalized();
  const auto pts = NoisyPlane(n, 15.0, 50000, 0.02, 0.6, 7);
  const PlaneFit fit = FitPlane(pts, PlaneFitOptions());
  EXPECT_LT(AngleDeg(fit.plane.n, n), 0.05);
  EXPECT_LT(std::fabs(fit.plane.d - 15.0), 1e-3);
  PlaneFitOptions given;
  given.inlier_threshold = 0.06;
  const PlaneFit fit2 = FitPlane(pts, given);
  EXPECT_LT(AngleDeg(fit2.plane.n, n), 0.05);
  EXPECT_LT(std::fabs(fit2.plane.d - 15.0), 1e-3);
  EXPECT_EQ(fit2.threshold, 0.06);
  EXPECT_NEAR(fit2.inlier_fraction, 0.4, 0.01);
}

TEST(FitPlane, BadInputIsAnError) {
  const auto pts = NoisyPlane(Eigen::Vector3d::UnitZ(), 10, 99, 0.01, 0, 1);
  EXPECT_THROW(FitPlane(pts, PlaneFitOptions()), Error);  // < 100 points
  EXPECT_THROW(FitPlane({}, PlaneFitOptions()), Error);
  // Pure junk in a 10 m cube: no plane holds 20% within 2 cm.
  std::mt19937_64 gen(3);
  std::uniform_real_distribution<float> uni(-5, 5);
  std::vector<Eigen::Vector3f> junk;
  for (int i = 0; i < 5000; ++i) junk.emplace_back(uni(gen), uni(gen), 20 + uni(gen));
  PlaneFitOptions opt;
  opt.inlier_threshold = 0.02;
  EXPECT_THROW(FitPlane(junk, opt), Error);
  // Collinear points.
  std::vector<Eigen::Vector3f> line;
  for (int i = 0; i < 200; ++i) line.emplace_back(i * 0.1f, 2 * i * 0.1f, 5.0f);
  EXPECT_THROW(FitPlane(line, PlaneFitOptions()), Error);
  PlaneFitOptions bad;
  bad.ransac_iterations = 0;
  EXPECT_THROW(FitPlane(NoisyPlane(Eigen::Vector3d::UnitZ(), 10, 1000, 0.01, 0, 1), bad), Error);
}

TEST(FitPlane, SyntheticFlatSeaEndToEnd) {
  // The whole chain on a mirror-flat sea, whose mean plane is exactly Z_sea = 0: renderer
  // ground truth -> triangulation over the region -> FitPlane -> SeaFromCam0.
  Scene s = testing::ScaledScene("A1", 0.25);
  s.flat_sea = true;
  const SceneGeometry g = BuildSceneGeometry(s);
  const Rectification r = ComputeRectification(g.rig);
  StereoRenderer renderer(s, g, r);
  cv::Mat d, valid;
  renderer.GroundTruthDisparity(nullptr, &d, &valid);
  TriangulationOptions opt;
  opt.region = cv::Rect(s.region.u0, s.region.v0, s.region.u1 - s.region.u0, s.region.v1 - s.region.v0);
  const PointCloud cloud = TriangulateDisparity(d, r, cv::Mat(), cv::Mat(), opt);
  ASSERT_GT(cloud.size(), size_t(0.99 * opt.region.area()));
  const PlaneFit fit = FitPlane(cloud.points, PlaneFitOptions());
  const Eigen::Vector3d n_true = g.cam0_from_sea.R * Eigen::Vector3d::UnitZ();
  const double angle = AngleDeg(fit.plane.n, n_true);
  std::printf("flat sea: %zu points, normal error %.2e deg, offset error %.2e m, rms %.2e m\n", cloud.size(), angle,
              fit.plane.d - s.rig.height_above_sea, fit.rms);
  // The ground truth puts the points on the plane to ~1e-5 m (the disparity is exact to 1e-3
  // px, renderer_test): the fit is exact far beyond the required 0.05 deg and 1 mm.
  EXPECT_LT(angle, 0.05);
  EXPECT_LT(angle, 1e-3);
  EXPECT_NEAR(fit.plane.d, s.rig.height_above_sea, 1e-3);
  const Rigid3 sea_from_cam0 = SeaFromCam0(fit.plane);
  const Rigid3 truth = g.cam0_from_sea.Inverse();
  EXPECT_LT((sea_from_cam0.R - truth.R).cwiseAbs().maxCoeff(), 1e-4);  // ~ the normal error, rad
  EXPECT_LT((sea_from_cam0.t - truth.t).norm(), 1e-3);
}

TEST(FitPlane, SyntheticFrameGivesTheMeanPlaneOfTheFootprint) {
  // One A1 frame (Hs 0.45 m, peak wavelength 12.7 m) over a ~22 x 20 m footprint: the waves
  // in the footprint have a net tilt, so the mean plane of this frame's surface is not the
  // mean sea level (measured: 0.41 deg, 0.16 m at cam0's foot). FitPlane must find the mean
  // plane of the surface it sees: compare with the total-least-squares plane of the true
  // surface at the same (X, Y) (points (X, Y, eta(X, Y)), independent of the triangulation).
  const Frame& f = SyntheticFrame();
  TriangulationOptions opt;
  opt.region = f.region;
  const PointCloud cloud = TriangulateDisparity(f.disparity, f.rect, cv::Mat(), cv::Mat(), opt);
  const PlaneFit fit = FitPlane(cloud.points, PlaneFitOptions());
  const Rigid3 sea_from_cam0 = f.geometry.cam0_from_sea.Inverse();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> truth;
  for (const auto& p : cloud.points) {
    const Eigen::Vector3d ps = sea_from_cam0 * p.cast<double>();
    truth.push_back(f.geometry.cam0_from_sea * Eigen::Vector3d(ps.x(), ps.y(), f.sea->Height(ps.x(), ps.y())));
    mean += truth.back();
  }
  mean /= double(truth.size());
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const auto& q : truth) C += (q - mean) * (q - mean).transpose();
  Eigen::Vector3d n_ls = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(C).eigenvectors().col(0);
  if (n_ls.dot(mean) > 0) n_ls = -n_ls;  // towards cam0
  const double d_ls = -n_ls.dot(mean);
  const Eigen::Vector3d n_true = f.geometry.cam0_from_sea.R * Eigen::Vector3d::UnitZ();
  const double angle = AngleDeg(fit.plane.n, n_ls);
  std::printf("synthetic A1 frame: %zu points, normal vs the footprint's LS plane %.4f deg (LS plane vs mean sea "
              "level %.4f deg), offset %.4f m (LS %.4f m, true height 12 m), rms %.3f m\n",
              cloud.size(), angle, AngleDeg(n_ls, n_true), fit.plane.d, d_ls, fit.rms);
  // The Tukey weights treat the crests and troughs slightly differently from least squares
  // (measured 0.011 deg); the required 0.05 deg holds with a margin.
  EXPECT_LT(angle, 0.05);
  // Offset: 0.05 deg over the ~20 m lever arm to the footprint is 2 cm.
  EXPECT_NEAR(fit.plane.d, d_ls, 0.02);
  // Surface rms ~ Hs / 4 = 0.11 m: all the sea is inlier.
  EXPECT_NEAR(fit.rms, f.scene.sea.spectrum.hs / 4, 0.03);
  EXPECT_GT(fit.inlier_fraction, 0.99);
}

TEST(AveragePlanes, SymmetricPerturbationsAverageToTheMiddle) {
  const Eigen::Vector3d n0 = Eigen::Vector3d(0.1, -0.8, -0.55).normalized();
  const double d0 = 12.3;
  const Eigen::Vector3d axis = n0.unitOrthogonal();
  std::vector<Plane> planes;
  for (double a : {0.3, 1.1}) {
    for (double s : {-1.0, 1.0}) {
      Plane p;
      p.n = Eigen::AngleAxisd(s * a * kDeg, axis) * n0;
      p.d = d0 + s * 0.05 * a;
      planes.push_back(p);
    }
  }
  Plane flipped = planes[0];  // the same plane with the opposite orientation and scale
  flipped.n *= -2;
  flipped.d *= -2;
  Plane twin = planes[1];
  planes.push_back(flipped);
  planes.push_back(twin);
  const Plane avg = AveragePlanes(planes);
  EXPECT_LT(AngleDeg(avg.n, n0), 1e-9);
  EXPECT_NEAR(avg.d, d0, 1e-12);
  EXPECT_NEAR(avg.n.norm(), 1.0, 1e-12);
  EXPECT_THROW(AveragePlanes({}), Error);
}

// ---------------------------------------------------------------------------------------
// Sea frame

TEST(MeanPlaneUncertainty, StandardErrorsOfHeightAndTilt) {
  // Parallel planes z = -d at heights 0.1 m apart: the sample std of the heights over sqrt(n).
  Plane mean;
  mean.n = Eigen::Vector3d(0, 0, 1);
  mean.d = 10;
  std::vector<Plane> planes;
  const std::vector<double> offsets = {-0.1, 0.0, 0.1, 0.2};
  for (double h : offsets) planes.push_back({Eigen::Vector3d(0, 0, 1), 10 - h});
  const Eigen::Vector3d point(3, -2, -10);  // on the mean plane
  PlaneUncertainty u = MeanPlaneUncertainty(planes, mean, point);
  double m = 0.05, var = 0;
  for (double h : offsets) var += (h - m) * (h - m) / 3;
  EXPECT_NEAR(u.height, std::sqrt(var / 4), 1e-12);
  EXPECT_NEAR(u.tilt_deg, 0, 1e-9);
  EXPECT_EQ(u.planes, 4);
  // Two planes tilted +-0.5 deg about X through the point, given with the other orientation:
  // heights 0 there, tilt rms 0.5 deg over sqrt(2).
  planes.clear();
  for (double deg : {0.5, -0.5}) {
    const double a = deg * M_PI / 180;
    const Eigen::Vector3d n(0, -std::sin(a), std::cos(a));
    planes.push_back({-n, n.dot(point)});
  }
  u = MeanPlaneUncertainty(planes, mean, point);
  EXPECT_NEAR(u.height, 0, 1e-12);
  EXPECT_NEAR(u.tilt_deg, 0.5 / std::sqrt(2.0), 1e-9);
  EXPECT_TRUE(std::isnan(MeanPlaneUncertainty({mean}, mean, point).height));  // one plane: unknown
}

TEST(SeaFromCam0, MatchesTheSyntheticSceneForAnyRollAndPitch) {
  for (double pitch : {35.0, 20.0, 70.0}) {
    for (double roll : {0.0, 0.4, -7.0, 30.0}) {
      Scene s = ScenePreset("A1");
      s.rig.pitch_deg = pitch;
      s.rig.roll_deg = roll;
      const SceneGeometry g = BuildSceneGeometry(s);
      const Rigid3 truth = g.cam0_from_sea.Inverse();
      // The plane Z_sea = 0 in cam0: n = third row of sea_from_cam0.R, d = its t_z.
      Plane plane;
      plane.n = truth.R.row(2).transpose();
      plane.d = truth.t.z();
      const Rigid3 est = SeaFromCam0(plane);
      EXPECT_LT((est.R - truth.R).cwiseAbs().maxCoeff(), 1e-9) << "pitch " << pitch << " roll " << roll;
      EXPECT_LT((est.t - truth.t).cwiseAbs().maxCoeff(), 1e-9) << "pitch " << pitch << " roll " << roll;
      // Unnormalized and flipped: the same frame.
      Plane scaled{-3.0 * plane.n, -3.0 * plane.d};
      const Rigid3 est2 = SeaFromCam0(scaled);
      EXPECT_LT((est2.R - truth.R).cwiseAbs().maxCoeff(), 1e-9);
      EXPECT_LT((est2.t - truth.t).cwiseAbs().maxCoeff(), 1e-9);
    }
  }
}

TEST(SeaFromCam0, Conventions) {
  Plane plane;
  plane.n = Eigen::Vector3d(0.2, -0.75, -0.6).normalized();
  plane.d = 9.5;
  const Rigid3 T = SeaFromCam0(plane);
  // Right-handed rotation.
  EXPECT_LT((T.R * T.R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(T.R.determinant(), 1.0, 1e-12);
  EXPECT_LT((T.R.row(0).cross(T.R.row(1)) - T.R.row(2)).norm(), 1e-12);  // Z = X x Y, i.e. Y = Z x X
  // Z up along the normal: cam0 (origin of cam0) is at height d; the plane is Z = 0.
  EXPECT_LT((T * Eigen::Vector3d::Zero() - Eigen::Vector3d(0, 0, plane.d)).norm(), 1e-12);
  EXPECT_LT((T.R * plane.n - Eigen::Vector3d::UnitZ()).norm(), 1e-12);
  const Eigen::Vector3d e = plane.n.unitOrthogonal();
  EXPECT_NEAR((T * (-plane.d * plane.n + 3.0 * e + 2.0 * plane.n.cross(e))).z(), 0.0, 1e-12);
  // Origin below cam0: the foot of cam0's centre maps to 0.
  EXPECT_LT((T * (-plane.d * plane.n)).norm(), 1e-12);
  // X along the projected optical axis: the axis has Y = 0, X > 0 in the sea frame.
  const Eigen::Vector3d axis = T.R * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(axis.y(), 0.0, 1e-12);
  EXPECT_GT(axis.x(), 0.0);
  EXPECT_LT(axis.z(), 0.0);  // looking down at the sea

  // Nadir camera: X along the projection of the image's "up" direction.
  Plane nadir;
  nadir.n = Eigen::Vector3d(0, 0, -1);
  nadir.d = 10;
  const Rigid3 Tn = SeaFromCam0(nadir);
  EXPECT_LT((Tn.R * -Eigen::Vector3d::UnitY() - Eigen::Vector3d::UnitX()).norm(), 1e-12);
  EXPECT_NEAR(Tn.R.determinant(), 1.0, 1e-12);
  EXPECT_THROW(SeaFromCam0(Plane{Eigen::Vector3d::Zero(), 1.0}), Error);
}

// ---------------------------------------------------------------------------------------
// Gridding

struct Wave {
  double a = 0.2, lambda = 10, dir = 30 * kDeg;
  double k() const { return 2 * kPi / lambda; }
  double operator()(double x, double y) const {
    return a * std::cos(k() * (std::cos(dir) * x + std::sin(dir) * y) + 0.3);
  }
};

// Uniform random scatter over [x0, x1] x [y0, y1] with `density` points per m^2.
std::vector<Eigen::Vector3f> Scatter(const Wave& w, double x0, double x1, double y0, double y1, double density,
                                     double noise, uint64_t seed) {
  std::mt19937_64 gen(seed);
  std::uniform_real_distribution<double> ux(x0, x1), uy(y0, y1);
  std::normal_distribution<double> nz(0.0, noise > 0 ? noise : 1.0);
  const size_t n = size_t(density * (x1 - x0) * (y1 - y0));
  std::vector<Eigen::Vector3f> pts(n);
  for (auto& p : pts) {
    const double x = ux(gen), y = uy(gen);
    p = Eigen::Vector3f(float(x), float(y), float(w(x, y) + (noise > 0 ? nz(gen) : 0.0)));
  }
  return pts;
}

struct GridError {
  double rmse = 0, max = 0;
  size_t valid = 0;
};

GridError Compare(const GriddedSurface& s, const GridSpec& g, const Wave& w) {
  GridError e;
  double sum2 = 0;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const size_t q = size_t(j) * g.nx + i;
      if (!s.valid[q]) continue;
      const double err = s.eta[q] - w(g.x(i), g.y(j));
      sum2 += err * err;
      e.max = std::max(e.max, std::fabs(err));
      ++e.valid;
    }
  e.rmse = e.valid ? std::sqrt(sum2 / e.valid) : NAN;
  return e;
}

TEST(Gridding, MeanBinningReproducesAPlaneWave) {
  const Wave w;
  const double dx = 0.2, density = 400, noise = 0.01;  // 16 points per cell on average
  const auto pts = Scatter(w, -0.0999, 30.0999, -10.0999, 10.0999, density, noise, 1);
  GridSpec g;
  g.x0 = 0;
  g.y0 = -10;
  g.dx = dx;
  g.nx = 151;
  g.ny = 101;
  const GriddedSurface s = GridPoints(pts, g, GriddingOptions());
  const GridError e = Compare(s, g, w);
  // Error model of a cell mean of a smooth surface with uniform random points:
  //  bias: the cell average of a cos is sinc-damped, eta (k^2 dx^2 / 24): rms a k^2 dx^2 / 24 / sqrt 2;
  //  sampling: the points' positions in the cell, var |grad eta|^2 dx^2 / 12 = a^2 k^2 dx^2 / 24
  //  (mean over the wave), and the noise sigma^2, both divided by n (E[1/n] ~ 1 / (nbar - 1)).
  const double k = w.k(), nbar = density * dx * dx;
  const double bias = w.a * k * k * dx * dx / 24 / std::sqrt(2.0);
  const double var = (w.a * w.a * k * k * dx * dx / 24 + noise * noise) / (nbar - 1);
  const double expected = std::sqrt(bias * bias + var);
  std::printf("mean binning dx %.2f, %.0f pts/cell: RMSE %.2e m (model %.2e m), %zu cells\n", dx, nbar, e.rmse,
              expected, e.valid);
  EXPECT_EQ(e.valid, size_t(g.nx) * g.ny);  // dense scatter: every cell has points
  EXPECT_LT(e.rmse, 1.15 * expected);       // 15%: the rms over 15,000 cells is known to ~1%
  size_t total = 0;
  for (int c : s.count) total += c;
  EXPECT_EQ(total, pts.size());  // the scatter spans exactly the grid's cells
}

TEST(Gridding, NoiseFreeErrorsAreBoundedByTheFootprint) {
  // A cell mean (idw average) is a convex combination of the surface at points within
  // dx / sqrt 2 (the radius) of the grid point: |error| <= max |grad eta| r = a k r.
  const Wave w;
  const auto pts = Scatter(w, -1, 21, -6, 6, 300, 0, 2);
  GridSpec g;
  g.x0 = 0;
  g.y0 = -5;
  g.dx = 0.25;
  g.nx = 81;
  g.ny = 41;
  const GridError mean = Compare(GridPoints(pts, g, GriddingOptions()), g, w);
  EXPECT_LT(mean.max, w.a * w.k() * g.dx / std::sqrt(2.0));
  GriddingOptions idw;
  idw.interpolator = "idw";
  const GriddedSurface si = GridPoints(pts, g, idw);
  const GridError ei = Compare(si, g, w);
  EXPECT_EQ(ei.valid, size_t(g.nx) * g.ny);
  EXPECT_LT(ei.max, w.a * w.k() * 1.5 * g.dx);
  // And both are far better in rms (the first-order errors cancel on average).
  std::printf("noise-free: mean RMSE %.2e / max %.2e m, idw RMSE %.2e / max %.2e m\n", mean.rmse, mean.max,
              ei.rmse, ei.max);
  EXPECT_LT(mean.rmse, 0.2 * w.a * w.k() * g.dx / std::sqrt(2.0));
  EXPECT_LT(ei.rmse, 0.2 * w.a * w.k() * 1.5 * g.dx);
  // idw counts are the points within 1.5 dx: about density * pi r^2.
  double mean_count = 0;
  for (int c : si.count) mean_count += c;
  mean_count /= si.count.size();
  EXPECT_NEAR(mean_count, 300 * kPi * std::pow(1.5 * g.dx, 2), 2.0);
}

TEST(Gridding, NaNWhereNoPointsAndHoleFilling) {
  const Wave w;
  // Points over x in [0, 10], y in [0, 10], except a strip x in [4.9, 5.3) (the cells of
  // the grid points x = 5.0 and 5.2: a 2-cell gap) and a 2 m disk around (7, 7).
  auto all = Scatter(w, 0, 10, 0, 10, 2000, 0, 3);
  std::vector<Eigen::Vector3f> pts;
  for (const auto& p : all) {
    if (p.x() >= 4.9 && p.x() < 5.3) continue;  // cells with x in [4.9, 5.3): i = 25, 26
    if (std::hypot(p.x() - 7, p.y() - 7) < 1.0) continue;
    pts.push_back(p);
  }
  GridSpec g;
  g.x0 = -2;  // the grid extends beyond the points
  g.y0 = 0;
  g.dx = 0.2;
  g.nx = 71;
  g.ny = 51;
  auto idx = [&](double x, double y) { return size_t(std::lround((y - g.y0) / g.dx)) * g.nx + size_t(std::lround((x - g.x0) / g.dx)); };
  const GriddedSurface s = GridPoints(pts, g, GriddingOptions());
  for (size_t q = 0; q < s.eta.size(); ++q) {
    EXPECT_EQ(s.valid[q], std::isfinite(s.eta[q]) ? 1 : 0);
    if (s.count[q] == 0) EXPECT_TRUE(std::isnan(s.eta[q]));
  }
  EXPECT_TRUE(std::isnan(s.eta[idx(-1.0, 5.0)]));  // outside the scatter
  EXPECT_TRUE(std::isnan(s.eta[idx(5.0, 3.0)]));   // in the strip
  EXPECT_TRUE(std::isnan(s.eta[idx(5.2, 3.0)]));
  EXPECT_TRUE(std::isnan(s.eta[idx(7.0, 7.0)]));   // in the disk
  EXPECT_TRUE(std::isfinite(s.eta[idx(4.8, 3.0)]));
  EXPECT_TRUE(std::isfinite(s.eta[idx(5.4, 3.0)]));

  // min_points: with 80 points per cell on average, asking for 200 leaves nothing valid.
  GriddingOptions many;
  many.min_points = 200;
  const GriddedSurface sm = GridPoints(pts, g, many);
  EXPECT_EQ(std::count(sm.valid.begin(), sm.valid.end(), 1), 0);

  // Hole filling up to 2 cells: the strip (2 cells wide) is filled by linear interpolation
  // along the row and the diagonals (error <= a k^2 L^2 / 8 for the chord of a cos over
  // L <= 3 sqrt 2 dx, plus ~5 mm for the cell means' own sampling error at 80 points per
  // cell); the disk (10 cells) and the outside stay NaN.
  for (const char* interp : {"mean", "linear"}) {
    GriddingOptions fill;
    fill.interpolator = interp;
    fill.max_fill = std::string(interp) == "mean" ? 2 : 0;  // linear: 2 cells by default
    const GriddedSurface sf = GridPoints(pts, g, fill);
    for (double y = 0.4; y < 9.7; y += 0.2) {
      for (double x : {5.0, 5.2}) {
        if (std::hypot(x - 7, y - 7) < 2.2) continue;  // near the disk, see below
        const size_t q = idx(x, y);
        ASSERT_TRUE(std::isfinite(sf.eta[q])) << interp << " x " << x << " y " << y;
        EXPECT_EQ(sf.count[q], 0);
        EXPECT_NEAR(sf.eta[q], w(x, y), w.a * std::pow(w.k() * 3 * std::sqrt(2.0) * g.dx, 2) / 8 + 0.005) << interp;
      }
    }
    EXPECT_TRUE(std::isnan(sf.eta[idx(7.0, 7.0)])) << interp;
    EXPECT_TRUE(std::isnan(sf.eta[idx(-1.0, 5.0)])) << interp;
    EXPECT_TRUE(std::isnan(sf.eta[idx(-0.4, 5.0)])) << interp;  // no extrapolation at the edge
  }
  // One cell of filling does not close the 2-cell strip.
  GriddingOptions one;
  one.max_fill = 1;
  EXPECT_TRUE(std::isnan(GridPoints(pts, g, one).eta[idx(5.0, 3.0)]));
}

TEST(Gridding, GridAroundCoversThePercentiles) {
  const Wave w;
  const auto pts = Scatter(w, 3.05, 17.3, -4.2, 6.7, 50, 0, 4);
  const double dx = 0.25;
  const GridSpec g = GridAround(pts, dx);
  EXPECT_DOUBLE_EQ(g.dx, dx);
  // Aligned on multiples of dx, covering [p0.5, p99.5] (~[3.12, 17.23] x [-4.15, 6.65]),
  // at most one dx beyond.
  EXPECT_NEAR(std::remainder(g.x0, dx), 0.0, 1e-9);
  EXPECT_NEAR(std::remainder(g.y0, dx), 0.0, 1e-9);
  const double p_lo_x = 3.05 + 0.005 * 14.25, p_hi_x = 17.3 - 0.005 * 14.25;
  const double p_lo_y = -4.2 + 0.005 * 10.9, p_hi_y = 6.7 - 0.005 * 10.9;
  EXPECT_LE(g.x0, p_lo_x + 0.05);
  EXPECT_GT(g.x0, p_lo_x - dx - 0.05);
  EXPECT_GE(g.x(g.nx - 1), p_hi_x - 0.05);
  EXPECT_LT(g.x(g.nx - 1), p_hi_x + dx + 0.05);
  EXPECT_LE(g.y0, p_lo_y + 0.05);
  EXPECT_GT(g.y0, p_lo_y - dx - 0.05);
  EXPECT_GE(g.y(g.ny - 1), p_hi_y - 0.05);
  EXPECT_LT(g.y(g.ny - 1), p_hi_y + dx + 0.05);
  EXPECT_NO_THROW(g.Check());
  EXPECT_THROW(GridAround({}, dx), Error);
  EXPECT_THROW(GridAround(pts, 0.0), Error);
}

// Points whose density falls with X as a camera's footprint does (1 / X^2 per m^2): the grid
// ends where the cells get fewer than the asked points per frame, at the X the density gives.
TEST(Gridding, GridAroundResolvedEndsWhereCellsGoSparse) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0, 1);
  // Density n(X) = 4000 / X^2 points per m^2 over X in [5, 60], Y in [-5, 5]: sampled by
  // inverting the cumulative of 1 / X^2. Each sample stands for 2 points of a frame.
  std::vector<Eigen::Vector3f> pts;
  const double a = 5, b = 60, per_m2 = 4000, per_sample = 2;
  const double n = per_m2 * (1 / a - 1 / b) * 10 / per_sample;
  for (int k = 0; k < int(n); ++k) {
    const double x = 1 / (1 / a - u(rng) * (1 / a - 1 / b));
    pts.emplace_back(float(x), float(-5 + 10 * u(rng)), 0.f);
  }
  const double dx = 0.5, min_points = 2;
  double cut = 0;
  const GridSpec g = GridAroundResolved(pts, dx, per_sample, min_points, &cut);
  // 4000 / X^2 * dx^2 = 2 at X = sqrt(4000 * 0.25 / 2) = 22.4 m.
  EXPECT_NEAR(cut, 22.4, 1.5);
  EXPECT_NEAR(g.x(g.nx - 1), cut - dx, 1e-9);
  const GridSpec all = GridAroundResolved(pts, dx, per_sample, 0, &cut);
  EXPECT_TRUE(std::isnan(cut));
  EXPECT_GT(all.x(all.nx - 1), 55.0);  // the 99.5th percentile
  EXPECT_THROW(GridAroundResolved(pts, dx, 0, min_points), Error);
}

// Points on a flat sea whose height errors are known: independent per point, or one error
// shared by the `group` points of each cell; eta_std must describe the cells' actual errors.
TEST(Gridding, EtaStdDescribesTheCellErrors) {
  const double dx = 0.5, sigma = 0.05;
  GridSpec g;
  g.dx = dx;
  g.nx = 60;
  g.ny = 40;
  std::mt19937 gen(3);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::normal_distribution<double> n(0.0, sigma);
  for (int shared : {0, 1}) {
    std::vector<Eigen::Vector3f> pts;
    PointErrors errors;
    errors.points_per_error = shared ? 16 : 1;
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const double cell_error = n(gen);
        for (int k = 0; k < 16; ++k) {
          const double z = shared ? cell_error : n(gen);
          pts.emplace_back(float(g.x(i) + u(gen) * dx * 0.99), float(g.y(j) + u(gen) * dx * 0.99), float(z));
          errors.sigma.push_back(float(sigma));
        }
      }
    const GriddedSurface s = GridPoints(pts, g, GriddingOptions(), &errors);
    ASSERT_EQ(s.eta_std.size(), s.eta.size());
    double se2 = 0, ss2 = 0;
    for (size_t q = 0; q < s.eta.size(); ++q) se2 += double(s.eta[q]) * s.eta[q], ss2 += double(s.eta_std[q]) * s.eta_std[q];
    const double actual = std::sqrt(se2 / s.eta.size()), claimed = std::sqrt(ss2 / s.eta.size());
    // independent: sigma / 4 (16 points); shared: sigma. 2400 cells: the rms is known to ~3%.
    EXPECT_NEAR(claimed, shared ? sigma : sigma / 4, 1e-6);
    EXPECT_NEAR(actual / claimed, 1.0, 0.06) << (shared ? "shared" : "independent");
  }
}

TEST(Gridding, EtaStdWithIdwAndFilledCells) {
  GridSpec g;
  g.dx = 1.0;
  g.nx = 5;
  g.ny = 1;
  // Cells 0 and 4 hold one point each (sigma 0.1 and 0.3), 1-3 are empty.
  std::vector<Eigen::Vector3f> pts = {{0, 0, 0}, {4, 0, 0}};
  PointErrors errors{{0.1f, 0.3f}, 1};
  GriddingOptions fill;
  fill.max_fill = 3;
  const GriddedSurface s = GridPoints(pts, g, fill, &errors);
  EXPECT_NEAR(s.eta_std[0], 0.1, 1e-6);
  EXPECT_NEAR(s.eta_std[2], 0.2, 1e-6);  // the same linear interpolation as the heights
  EXPECT_NEAR(s.eta_std[3], 0.25, 1e-6);
  // idw over both points with equal weights: N_eff = 2, mean sigma^2 = (0.01 + 0.09) / 2.
  GriddingOptions idw;
  idw.interpolator = "idw";
  idw.radius = 2.5;
  const GriddedSurface si = GridPoints(pts, g, idw, &errors);
  EXPECT_NEAR(si.eta_std[2], std::sqrt(0.05 / 2), 1e-6);
  errors.sigma.pop_back();
  EXPECT_THROW(GridPoints(pts, g, fill, &errors), Error);  // one sigma per point
}

TEST(Gridding, BadInputIsAnError) {
  const Wave w;
  const auto pts = Scatter(w, 0, 5, 0, 5, 100, 0, 5);
  GridSpec g;
  g.dx = 0.1;
  g.nx = 50;
  g.ny = 50;
  EXPECT_THROW(GridPoints({}, g, GriddingOptions()), Error);  // empty cloud
  GridSpec bad = g;
  bad.dx = 0;
  EXPECT_THROW(GridPoints(pts, bad, GriddingOptions()), Error);
  bad = g;
  bad.dx = NAN;
  EXPECT_THROW(GridPoints(pts, bad, GriddingOptions()), Error);
  bad = g;
  bad.nx = 0;
  EXPECT_THROW(GridPoints(pts, bad, GriddingOptions()), Error);
  bad = g;
  bad.x0 = INFINITY;
  EXPECT_THROW(GridPoints(pts, bad, GriddingOptions()), Error);
  GriddingOptions opt;
  opt.interpolator = "kriging";
  try {
    GridPoints(pts, g, opt);
    ADD_FAILURE() << "unknown interpolator accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("kriging"), std::string::npos) << e.what();
  }
  opt = GriddingOptions();
  opt.min_points = 0;
  EXPECT_THROW(GridPoints(pts, g, opt), Error);
  opt = GriddingOptions();
  opt.max_fill = -1;
  EXPECT_THROW(GridPoints(pts, g, opt), Error);
}

}  // namespace
}  // namespace whvs
