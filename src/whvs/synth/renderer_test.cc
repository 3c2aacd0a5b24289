#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "whvs/core/error.h"
#include "whvs/synth/renderer.h"
#include "whvs/synth/test_scenes.h"

namespace whvs {
namespace {

TEST(Renderer, FlatSeaGivesTheDisparityOfAPlane) {
  Scene s = testing::ScaledScene("A1", 0.25);
  s.flat_sea = true;
  const SceneGeometry g = BuildSceneGeometry(s);
  const Rectification r = ComputeRectification(g.rig);
  StereoRenderer renderer(s, g, r);
  cv::Mat d, valid;
  renderer.GroundTruthDisparity(nullptr, &d, &valid);
  // Plane Z_sea = 0 seen from the rectified left camera: depth z = -H / (m . Kr^-1 [u v 1]),
  // m = third row of sea_from_rect0, and d = f B / z.
  const Eigen::Matrix3d sea_from_rect0 = g.cam0_from_sea.R.transpose() * r.rect0_from_cam0.transpose();
  const Eigen::Vector3d m = sea_from_rect0.row(2).transpose();
  const Eigen::Matrix3d Kinv = r.Kr.inverse();
  long n = 0, region_px = 0;
  double max_err = 0;
  for (int v = s.region.v0; v < s.region.v1; ++v)
    for (int u = s.region.u0; u < s.region.u1; ++u) {
      ++region_px;
      if (!valid.at<uint8_t>(v, u)) continue;
      const double z = -g.cam0_centre.z() / m.dot(Kinv * Eigen::Vector3d(u, v, 1));
      max_err = std::max(max_err, std::fabs(d.at<float>(v, u) - r.Kr(0, 0) * r.baseline / z));
      ++n;
    }
  EXPECT_GT(double(n) / region_px, 0.99);
  EXPECT_LT(max_err, 1e-3);
}

TEST(Renderer, GroundTruthDisparityTriangulatesToTheSurface) {
  const Scene s = testing::ScaledScene("A1", 0.25);
  const SceneGeometry g = BuildSceneGeometry(s);
  const Rectification r = ComputeRectification(g.rig);
  SeaSurface sea(s.sea);
  sea.SetTime(3.7);
  StereoRenderer renderer(s, g, r);
  cv::Mat d, valid;
  renderer.GroundTruthDisparity(&sea, &d, &valid);
  const Rigid3 sea_from_cam0 = g.cam0_from_sea.Inverse();
  long n = 0, region_px = 0;
  double max_err = 0;
  for (int v = s.region.v0; v < s.region.v1; v += 3)
    for (int u = s.region.u0; u < s.region.u1; u += 3) {
      ++region_px;
      if (!valid.at<uint8_t>(v, u)) continue;
      const Eigen::Vector3d p = sea_from_cam0 * r.Triangulate(u, v, d.at<float>(v, u));
      max_err = std::max(max_err, std::fabs(p.z() - sea.Height(p.x(), p.y())));
      ++n;
    }
  EXPECT_GT(double(n) / region_px, 0.9);  // a few percent are hidden from cam1 behind crests
  EXPECT_LT(max_err, 2e-4);               // metres (the requirement is 1 mm)

  // After rendering both views, the ground truth starts from their hit distances instead of
  // its own lattice: the same disparities and validity.
  StereoRenderer renderer2(s, g, r);
  renderer2.Render(&sea, 0, 0, 3.7);
  renderer2.Render(&sea, 1, 0, 3.7);
  cv::Mat d2, valid2;
  renderer2.GroundTruthDisparity(&sea, &d2, &valid2);
  long differ = 0, both = 0, far = 0;
  double max_dd = 0;
  for (int v = 0; v < d.rows; ++v)
    for (int u = 0; u < d.cols; ++u) {
      if (valid.at<uint8_t>(v, u) != valid2.at<uint8_t>(v, u)) ++differ;
      if (valid.at<uint8_t>(v, u) && valid2.at<uint8_t>(v, u)) {
        ++both;
        const double dd = std::fabs(d.at<float>(v, u) - d2.at<float>(v, u));
        if (dd > 5e-3) ++far;
        else max_dd = std::max(max_dd, dd);
      }
    }
  EXPECT_LT(double(differ) / (d.rows * d.cols), 1e-3);
  // Equal within the solver tolerance (a height residual < 0.1 mm is up to 2 mm along a
  // grazing ray, i.e. ~5e-3 px here), but for rare pixels where a ripple crosses the ray
  // twice within the tolerance and the two starts find different crossings.
  EXPECT_LT(max_dd, 5e-3);  // px
  EXPECT_LT(double(far) / both, 1e-4) << far << " of " << both;
}

TEST(Renderer, RaysHitTheSurfaceFirst) {
  const Scene s = testing::ScaledScene("A3", 0.25);
  const SceneGeometry g = BuildSceneGeometry(s);
  SeaSurface sea(s.sea);
  sea.SetTime(1.3);
  StereoRenderer renderer(s, g, ComputeRectification(g.rig));
  int hits = 0;
  for (int k = 0; k < 2000; ++k) {
    const double u = (k * 7919) % s.rig.width, v = s.region.v0 + (k * 104729) % (s.region.v1 - s.region.v0);
    const Eigen::Vector3d d = g.cam0_from_sea.R.transpose() * g.rig.cam0.PixelToRay(Eigen::Vector2d(u, v));
    const RayHit h = renderer.Cast(&sea, g.cam0_centre, d);
    ASSERT_TRUE(h.hit);
    ++hits;
    EXPECT_NEAR(h.point.z(), sea.Height(h.point.x(), h.point.y()), 1e-6);
    // No crossing before the hit: the ray stays above the surface (sampled every 2 cm).
    for (double t = 0.5 * h.t; t < h.t - 0.02; t += 0.02) {
      const Eigen::Vector3d p = g.cam0_centre + t * d;
      ASSERT_GT(p.z(), sea.Height(p.x(), p.y()) - 1e-4) << "ray crossed the surface before its hit";
    }
  }
  EXPECT_EQ(hits, 2000);
}

TEST(Renderer, CoherentTracingAgreesWithTheRobustCast) {
  // Render() traces most pixels by Newton from the lattice; each must be the first hit that
  // the robust cast finds (same distance), apart from rare ripple-scale ambiguities.
  const Scene s = testing::ScaledScene("B1", 0.5);  // the lattice is 3 px at this scale
  const SceneGeometry g = BuildSceneGeometry(s);
  SeaSurface sea(s.sea);
  sea.SetTime(2.1);
  StereoRenderer renderer(s, g, ComputeRectification(g.rig));
  renderer.Render(&sea, 0, 0, 2.1);
  const auto stats = renderer.last_trace_stats();
  EXPECT_GT(stats.refined, 4 * stats.robust);  // the lattice does most of the work
  const std::vector<float>& t = renderer.last_distances(0);
  // Distances agree to a tenth of the pixel footprint along the ray (the image tolerance),
  // and wrong sheets (a hidden trough taken for the visible crest: errors > 10 cm) are rare.
  long n = 0, bad = 0, wrong_sheet = 0;
  const double f = g.rig.cam0.K(0, 0);
  for (int v = 0; v < s.rig.height; v += 7)
    for (int u = 1; u < s.rig.width; u += 11) {
      const Eigen::Vector3d d = g.cam0_from_sea.R.transpose() * g.rig.cam0.PixelToRay(Eigen::Vector2d(u, v));
      const RayHit h = renderer.Cast(&sea, g.cam0_centre, d);
      const float tv = t[size_t(v) * s.rig.width + u];
      ++n;
      ASSERT_EQ(h.hit, std::isfinite(tv));
      if (!h.hit) continue;
      const double footprint = (h.t / f) / std::max(0.05, -d.z());
      if (std::fabs(h.t - tv) > 5e-3 + 0.1 * footprint) ++bad;
      if (std::fabs(h.t - tv) > 0.1) ++wrong_sheet;
    }
  EXPECT_LT(double(bad) / n, 2e-3) << bad << " of " << n;
  EXPECT_LT(double(wrong_sheet) / n, 1e-3) << wrong_sheet << " of " << n;
}

TEST(Renderer, ImagesLookLikeALitSea) {
  const Scene s = testing::ScaledScene("A1", 0.25);
  const SceneGeometry g = BuildSceneGeometry(s);
  SeaSurface sea(s.sea);
  sea.SetTime(0.0);
  StereoRenderer renderer(s, g, ComputeRectification(g.rig));
  const cv::Mat a = renderer.Render(&sea, 0, 0, 0.0);
  const cv::Mat b = renderer.Render(&sea, 1, 0, 0.0);
  const cv::Rect region(s.region.u0, s.region.v0, s.region.u1 - s.region.u0, s.region.v1 - s.region.v0);
  cv::Scalar ma, sa, mb, sb;
  cv::meanStdDev(a(region), ma, sa);
  cv::meanStdDev(b(region), mb, sb);
  // Auto exposure puts the median of the region at 95 DN; the waves give texture.
  EXPECT_NEAR(ma[0], 95, 25);
  EXPECT_GT(sa[0], 6);
  EXPECT_NEAR(mb[0], ma[0], 0.15 * ma[0]);  // same exposure, same scene, other viewpoint
  EXPECT_LT(cv::countNonZero(a(region) >= 255), 0.01 * region.area());
  // Deterministic: same frame, same image.
  EXPECT_EQ(cv::countNonZero(a != renderer.Render(&sea, 0, 0, 0.0)), 0);
  // The sensor noise differs between frames.
  EXPECT_GT(cv::countNonZero(a != renderer.Render(&sea, 0, 1, 0.0)), region.area() / 10);
}

// The test rig without lens distortion, so that the box's straight edges stay straight.
Scene UndistortedScene(double scale) {
  Scene s = testing::ScaledScene("A1", scale);
  s.rig.distortion0 = s.rig.distortion1 = {0, 0, 0, 0, 0};
  return s;
}

TEST(RendererObjects, BoxOnAFlatSeaCoversItsProjection) {
  Scene s = UndistortedScene(0.25);
  s.flat_sea = true;
  // A 3 x 2 x 2.5 m box turned by 25 degrees, standing in the sea with 1.5 m above the water.
  const Eigen::Vector3d centre(22, 1.5, 0.25), size(3, 2, 2.5);
  const double yaw = 25;
  s.objects = {MakeBox(centre, size, yaw, 0.4, 5)};
  const SceneGeometry g = BuildSceneGeometry(s);
  const Rectification r = ComputeRectification(g.rig);
  StereoRenderer renderer(s, g, r);
  renderer.Render(nullptr, 0, 0, 0.0);
  const cv::Mat mask = renderer.last_sea_mask(0);
  // The part above the water is the box from Z = 0 to its top, convex: its image is the
  // convex hull of its 8 corners' projections.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  std::vector<cv::Point2f> corners, hull;
  for (int k = 0; k < 8; ++k) {
    Eigen::Vector3d p = centre + R * Eigen::Vector3d((k & 1 ? 0.5 : -0.5) * size.x(), (k & 2 ? 0.5 : -0.5) * size.y(), 0);
    p.z() = k & 4 ? centre.z() + 0.5 * size.z() : 0.0;
    const Eigen::Vector2d px = g.rig.cam0.Project(g.cam0_from_sea * p);
    corners.emplace_back(float(px.x()), float(px.y()));
  }
  cv::convexHull(corners, hull);
  const double area = cv::contourArea(hull);
  long inside = 0, masked = 0, wrong = 0;
  for (int v = 0; v < mask.rows; ++v)
    for (int u = 0; u < mask.cols; ++u) {
      const double dist = cv::pointPolygonTest(hull, cv::Point2f(float(u), float(v)), true);  // > 0 inside
      const bool object = mask.at<uint8_t>(v, u) == 0;
      inside += dist > 0;
      masked += object;
      if (std::fabs(dist) > 0.01 && object != (dist > 0)) ++wrong;  // off the outline: must agree
    }
  EXPECT_GT(area, 2000);  // px: the box is well resolved
  EXPECT_NEAR(double(masked), area, 0.01 * area);
  EXPECT_NEAR(double(masked), double(inside), 0.002 * area);
  EXPECT_EQ(wrong, 0);

  // Ground truth: NaN where the rectified ray meets the box, and where cam1's view of the sea
  // point is blocked by it; valid elsewhere in both views.
  renderer.Render(nullptr, 1, 0, 0.0);
  cv::Mat d, valid;
  renderer.GroundTruthDisparity(nullptr, &d, &valid);
  const Eigen::Matrix3d sea_from_rect0 = g.cam0_from_sea.R.transpose() * r.rect0_from_cam0.transpose();
  const Eigen::Matrix3d Kinv = r.Kr.inverse();
  long on_box = 0, hidden = 0, errors = 0;
  for (int v = s.region.v0; v < s.region.v1; ++v)
    for (int u = s.region.u0; u < s.region.u1; ++u) {
      const Eigen::Vector3d ray = (sea_from_rect0 * (Kinv * Eigen::Vector3d(u, v, 1))).normalized();
      const RayHit h = renderer.CastFirst(nullptr, g.cam0_centre, ray);
      ASSERT_TRUE(h.hit);
      bool expect_valid = h.object < 0;
      on_box += h.object >= 0;
      if (expect_valid) {
        const Eigen::Vector3d to = h.point - g.cam1_centre;
        ObjectHit oh;
        if (renderer.objects().Intersect(g.cam1_centre, to.normalized(), to.norm() - 1e-3, &oh)) {
          expect_valid = false;
          ++hidden;
        }
      }
      errors += expect_valid != (valid.at<uint8_t>(v, u) != 0);
      if (!valid.at<uint8_t>(v, u)) EXPECT_TRUE(std::isnan(d.at<float>(v, u)));
    }
  EXPECT_GT(on_box, 2000);
  EXPECT_GT(hidden, 100);  // the 2 m baseline: cam1 sees behind the box differently
  EXPECT_LT(errors, 0.002 * (on_box + hidden)) << errors;
}

TEST(RendererObjects, RockHidesTheWavesBehindIt) {
  Scene s = testing::ScaledScene("A1", 0.25);
  s.objects = {MakeRock({17, -1, 0.3}, {1.6, 1.3, 1.4}, 30, 0.3, 0.25, 8)};
  const SceneGeometry g = BuildSceneGeometry(s);
  const Rectification r = ComputeRectification(g.rig);
  SeaSurface sea(s.sea);
  sea.SetTime(1.0);
  StereoRenderer renderer(s, g, r);
  const cv::Mat img = renderer.Render(&sea, 0, 0, 1.0);
  renderer.Render(&sea, 1, 0, 1.0);
  const cv::Mat mask = renderer.last_sea_mask(0);
  // The mask is the first hit of each raw pixel's ray.
  long rock = 0, wrong = 0, n = 0;
  for (int v = 0; v < mask.rows; v += 2)
    for (int u = 0; u < mask.cols; u += 2) {
      const Eigen::Vector3d ray = g.cam0_from_sea.R.transpose() * g.rig.cam0.PixelToRay(Eigen::Vector2d(u, v));
      const RayHit h = renderer.CastFirst(&sea, g.cam0_centre, ray);
      ++n;
      rock += h.object >= 0;
      wrong += (h.hit && h.object < 0) != (mask.at<uint8_t>(v, u) != 0);
    }
  EXPECT_GT(rock, 500);
  EXPECT_LT(wrong, 0.01 * rock) << wrong;  // waterline pixels where the crossing differs
  // The rock is textured: its pixels vary well beyond the sensor noise.
  cv::Scalar mean, sd;
  cv::meanStdDev(img, mean, sd, mask == 0);
  EXPECT_GT(sd[0], 8);
  EXPECT_GT(mean[0], 40);
  EXPECT_LT(mean[0], 230);

  // Ground truth: NaN on the rock and on the sea behind it as cam1 sees it.
  cv::Mat d, valid;
  renderer.GroundTruthDisparity(&sea, &d, &valid);
  const Eigen::Matrix3d sea_from_rect0 = g.cam0_from_sea.R.transpose() * r.rect0_from_cam0.transpose();
  const Eigen::Matrix3d Kinv = r.Kr.inverse();
  long on_rock = 0, hidden = 0, errors = 0;
  for (int v = s.region.v0; v < s.region.v1; v += 2)
    for (int u = s.region.u0; u < s.region.u1; u += 2) {
      const Eigen::Vector3d ray = (sea_from_rect0 * (Kinv * Eigen::Vector3d(u, v, 1))).normalized();
      const RayHit h = renderer.CastFirst(&sea, g.cam0_centre, ray);
      const bool is_valid = valid.at<uint8_t>(v, u) != 0;
      if (h.object >= 0) {
        ++on_rock;
        errors += is_valid;
        EXPECT_TRUE(std::isnan(d.at<float>(v, u)));
        continue;
      }
      const Eigen::Vector3d to = h.point - g.cam1_centre;
      ObjectHit oh;
      if (renderer.objects().Intersect(g.cam1_centre, to.normalized(), to.norm() - 1e-3, &oh)) {
        ++hidden;
        errors += is_valid;
      }
    }
  EXPECT_GT(on_rock, 300);
  EXPECT_GT(hidden, 30);
  EXPECT_LT(errors, 0.01 * (on_rock + hidden)) << errors;
}

// The presets with objects at a fifth of their resolution: the horizon and objects in view,
// and most of the region seeing the sea within 60 m.
TEST(RendererObjects, PresetsLeaveMostOfTheRegionToTheNearSea) {
  for (const std::string name : {"shore", "ship", "pier"}) {
    Scene s = ScenePreset(name);
    const double k = 0.2;
    s.rig.width = int(s.rig.width * k), s.rig.height = int(s.rig.height * k);
    s.rig.focal_px *= k, s.rig.principal_offset_px *= k;
    s.region = {int(s.region.u0 * k), int(s.region.u1 * k), int(s.region.v0 * k), int(s.region.v1 * k)};
    const SceneGeometry g = BuildSceneGeometry(s);
    SeaSurface sea(s.sea);
    sea.SetTime(0.0);
    StereoRenderer renderer(s, g, ComputeRectification(g.rig));
    const cv::Mat img = renderer.Render(&sea, 0, 0, 0.0);
    const cv::Mat mask = renderer.last_sea_mask(0);
    const std::vector<float>& t = renderer.last_distances(0);
    long region = 0, sea_px = 0, near_sea = 0, object = 0, sky = 0;
    for (int v = 0; v < s.rig.height; ++v)
      for (int u = 0; u < s.rig.width; ++u) {
        const size_t i = size_t(v) * s.rig.width + u;
        sky += !std::isfinite(t[i]);
        if (u < s.region.u0 || u >= s.region.u1 || v < s.region.v0 || v >= s.region.v1) continue;
        ++region;
        if (!mask.at<uint8_t>(v, u)) {
          object += std::isfinite(t[i]);
          continue;
        }
        ++sea_px;
        const Eigen::Vector3d ray = g.cam0_from_sea.R.transpose() * g.rig.cam0.PixelToRay(Eigen::Vector2d(u, v));
        const Eigen::Vector3d p = g.cam0_centre + double(t[i]) * ray;
        near_sea += std::hypot(p.x(), p.y()) < 60;
      }
    const double f_sea = double(sea_px) / region, f_near = double(near_sea) / region;
    const double f_object = double(object) / region, f_sky = double(sky) / (s.rig.width * s.rig.height);
    std::printf("%s: region sea %.3f, sea within 60 m %.3f, objects %.3f; image sky %.3f\n", name.c_str(), f_sea,
                f_near, f_object, f_sky);
    EXPECT_GE(f_near, 0.4) << name;
    EXPECT_LE(f_sea, 0.95) << name;
    EXPECT_GE(f_object, 0.04) << name;
    EXPECT_GE(f_sky, 0.05) << name;  // the horizon is in view
    // The objects are lit and textured, neither black nor saturated.
    cv::Scalar mean, sd;
    cv::meanStdDev(img, mean, sd, mask == 0 & img > 0);
    EXPECT_GT(sd[0], 8) << name;
    EXPECT_GT(mean[0], 40) << name;
    EXPECT_LT(mean[0], 230) << name;
  }
}

// ShadeLanes shades up to kShadeLanes pixels at once; each lane must be exactly the pixel
// shaded alone (ShadeAt), whatever its neighbours in the batch, its position and the lane
// count: hits with and without foam, filtered and unfiltered slopes, in every sky model.
TEST(Renderer, ShadingLanesAreIndependentPixels) {
  for (const char* sky : {"clear", "overcast", "uniform"}) {
    Scene s = testing::ScaledScene("A1", 0.25);
    s.light.sky = sky;
    s.light.foam_coverage = 0.3;
    s.light.turbidity = 0.3;
    const SceneGeometry g = BuildSceneGeometry(s);
    const Rectification r = ComputeRectification(g.rig);
    SeaSurface sea(s.sea);
    const double time = 2.3;
    sea.SetTime(time);
    StereoRenderer renderer(s, g, r);
    const double pixel_angle = 1.0 / g.rig.cam0.K(0, 0);
    const Eigen::Vector3d o = g.cam0_centre;
    std::vector<RayHit> hits;
    std::vector<Eigen::Vector3d> dirs;
    int foamy = 0;
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 5; ++i) {
        const Eigen::Vector3d d = (Eigen::Vector3d(12.0 + 3.1 * i, -6.0 + 3.7 * j, 0.0) - o).normalized();
        RayHit h = renderer.Cast(&sea, o, d);
        ASSERT_TRUE(h.hit && !h.far);
        h.filtered = (i + j) % 3 == 0;  // these keep their point-sampled slopes
        foamy += h.eta_coarse > 0.0;
        hits.push_back(h);
        dirs.push_back(d);
      }
    EXPECT_GT(foamy, 0);
    std::vector<double> alone(hits.size());
    for (size_t k = 0; k < hits.size(); ++k) alone[k] = renderer.ShadeAt(&sea, hits[k], dirs[k], time, pixel_angle);
    // Batches of 1-4 lanes over a permuted order of the hits.
    const size_t order[] = {7, 0, 19, 3, 12, 5, 16, 1, 9, 14, 2, 18, 6, 11, 4, 17, 8, 13, 10, 15};
    for (int lanes = 1; lanes <= StereoRenderer::kShadeLanes; ++lanes)
      for (size_t first = 0; first + lanes <= hits.size(); first += lanes) {
        const RayHit* h[StereoRenderer::kShadeLanes];
        const Eigen::Vector3d* d[StereoRenderer::kShadeLanes];
        double out[StereoRenderer::kShadeLanes];
        for (int k = 0; k < lanes; ++k) h[k] = &hits[order[first + k]], d[k] = &dirs[order[first + k]];
        renderer.ShadeLanes(&sea, h, d, lanes, time, pixel_angle, out);
        for (int k = 0; k < lanes; ++k) EXPECT_EQ(out[k], alone[order[first + k]]) << sky << ", lane " << k << " of " << lanes;
      }
    const RayHit* h[StereoRenderer::kShadeLanes + 1] = {};
    const Eigen::Vector3d* d[StereoRenderer::kShadeLanes + 1] = {};
    double out[StereoRenderer::kShadeLanes + 1];
    EXPECT_THROW(renderer.ShadeLanes(&sea, h, d, 0, time, pixel_angle, out), Error);
    EXPECT_THROW(renderer.ShadeLanes(&sea, h, d, StereoRenderer::kShadeLanes + 1, time, pixel_angle, out), Error);
  }
}

}  // namespace
}  // namespace whvs
