#include "whvs/synth/objects.h"

#include <gtest/gtest.h>

#include <cmath>

namespace whvs {
namespace {

TEST(IntersectBox, KnownRays) {
  double tn = 0, tf = 0;
  const Eigen::Vector3d o(0, 0, 1);
  // Along +X through a 2 x 4 x 2 box centred 10 m ahead: faces at x = 9 and 11.
  ASSERT_TRUE(IntersectBox({10, 0, 1}, {2, 4, 2}, 0, o, Eigen::Vector3d::UnitX(), &tn, &tf));
  EXPECT_NEAR(tn, 9, 1e-12);
  EXPECT_NEAR(tf, 11, 1e-12);
  // Turned by 90 degrees its 4 m side lies along X: faces at x = 8 and 12.
  ASSERT_TRUE(IntersectBox({10, 0, 1}, {2, 4, 2}, M_PI / 2, o, Eigen::Vector3d::UnitX(), &tn, &tf));
  EXPECT_NEAR(tn, 8, 1e-12);
  EXPECT_NEAR(tf, 12, 1e-12);
  // Turned by 45 degrees a 2 x 2 box shows its edge: x = 10 - sqrt(2) to 10 + sqrt(2).
  ASSERT_TRUE(IntersectBox({10, 0, 1}, {2, 2, 2}, M_PI / 4, o, Eigen::Vector3d::UnitX(), &tn, &tf));
  EXPECT_NEAR(tn, 10 - std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(tf, 10 + std::sqrt(2.0), 1e-12);
  // Diagonally down onto the top face of a box whose top is at z = 0: 45 degrees from 3 m up.
  const Eigen::Vector3d down = Eigen::Vector3d(1, 0, -1).normalized();
  ASSERT_TRUE(IntersectBox({3, 0, -1}, {2, 2, 2}, 0, Eigen::Vector3d(0, 0, 3), down, &tn, &tf));
  EXPECT_NEAR(tn, 3 * std::sqrt(2.0), 1e-12);  // enters the top face at (3, 0, 0)
  EXPECT_NEAR(tf, 4 * std::sqrt(2.0), 1e-12);  // leaves through the far face x = 4 at z = -1
  // Misses: passing beside, and a box behind the origin.
  EXPECT_FALSE(IntersectBox({10, 0, 1}, {2, 4, 2}, 0, o, Eigen::Vector3d::UnitY(), &tn, &tf));
  EXPECT_FALSE(IntersectBox({-10, 0, 1}, {2, 4, 2}, 0, o, Eigen::Vector3d::UnitX(), &tn, &tf));
  // From inside: t_near < 0 < t_far.
  ASSERT_TRUE(IntersectBox({0, 0, 1}, {2, 2, 2}, 0, o, Eigen::Vector3d::UnitX(), &tn, &tf));
  EXPECT_NEAR(tn, -1, 1e-12);
  EXPECT_NEAR(tf, 1, 1e-12);
}

TEST(SceneObjects, NearestObjectAndFaceNormals) {
  const SceneObjects objects({MakeBox({20, 0, 1}, {2, 2, 2}, 0, 0.3, 1), MakeBox({10, 0, 1}, {2, 2, 2}, 30, 0.3, 2)},
                             -5);
  ObjectHit h;
  ASSERT_TRUE(objects.Intersect({0, 0, 1}, Eigen::Vector3d::UnitX(), 1e9, &h));
  EXPECT_EQ(h.index, 1);
  // The 30-degree box: the ray meets the face whose normal is (-cos 30, -sin 30) at distance
  // 1 / cos 30 from the centre along the ray.
  EXPECT_NEAR(h.t, 10 - 1 / std::cos(M_PI / 6), 1e-12);
  const Eigen::Vector3d n = objects.Normal(h.index, Eigen::Vector3d(h.t, 0, 1));
  EXPECT_NEAR((n - Eigen::Vector3d(-std::cos(M_PI / 6), -std::sin(M_PI / 6), 0)).norm(), 0, 1e-9);
  // t_max excludes the farther hits; below z_floor nothing is reported.
  EXPECT_FALSE(objects.Intersect({0, 0, 1}, Eigen::Vector3d::UnitX(), 5, &h));
  const SceneObjects sunk({MakeBox({10, 0, -8}, {2, 2, 2}, 0, 0.3, 1)}, -5);
  EXPECT_FALSE(sunk.Intersect({0, 0, -8}, Eigen::Vector3d::UnitX(), 1e9, &h));
}

TEST(SceneObjects, SmoothRockIsItsEllipsoid) {
  const SceneObjects objects({MakeRock({10, 0, 0}, {2, 1, 1}, 0, 0.0, 0.3, 1),
                              MakeRock({0, 10, 0}, {2, 1, 1.5}, 90, 0.0, 0.3, 1)},
                             -5);
  ObjectHit h;
  ASSERT_TRUE(objects.Intersect({0, 0, 0}, Eigen::Vector3d::UnitX(), 1e9, &h));
  EXPECT_EQ(h.index, 0);
  EXPECT_NEAR(h.t, 8, 1e-5);
  EXPECT_NEAR((objects.Normal(0, {8, 0, 0}) - Eigen::Vector3d(-1, 0, 0)).norm(), 0, 1e-5);
  // Turned by 90 degrees: the 2 m semi-axis lies along Y, so the ray along +Y meets it at 8 m,
  // and a ray along +X at y = 10 meets the 1 m semi-axis at x = -1.
  ASSERT_TRUE(objects.Intersect({0, 0, 0}, Eigen::Vector3d::UnitY(), 1e9, &h));
  EXPECT_EQ(h.index, 1);
  EXPECT_NEAR(h.t, 8, 1e-5);
  ASSERT_TRUE(objects.Intersect({-5, 10, 0}, Eigen::Vector3d::UnitX(), 1e9, &h));
  EXPECT_NEAR(h.t, 4, 1e-5);
  // From above: the 1.5 m semi-axis along Z.
  ASSERT_TRUE(objects.Intersect({0, 10, 5}, -Eigen::Vector3d::UnitZ(), 1e9, &h));
  EXPECT_NEAR(h.t, 3.5, 1e-5);
  EXPECT_NEAR((objects.Normal(1, {0, 10, 1.5}) - Eigen::Vector3d::UnitZ()).norm(), 0, 1e-5);
}

TEST(SceneObjects, BumpyRockHitsAreItsFirstCrossing) {
  const double roughness = 0.35;
  const SceneObjects objects({MakeRock({12, 0, 0.5}, {1.5, 1.2, 1.4}, 25, roughness, 0.3, 9)}, -5);
  const Eigen::Vector3d o(0, 0, 5);
  int hits = 0;
  for (int k = 0; k < 400; ++k) {
    // Rays aimed over the rock's bounding box, many grazing its silhouette.
    const Eigen::Vector3d target(12, -2.2 + 4.4 * ((k * 37) % 400) / 400.0, 0.5 - 2 + 4.0 * ((k * 91) % 400) / 400.0);
    const Eigen::Vector3d d = (target - o).normalized();
    ObjectHit h;
    if (!objects.Intersect(o, d, 1e9, &h)) {
      for (double t = 5; t < 20; t += 0.005) ASSERT_GT(objects.RockFunction(0, o + t * d), -1e-4) << k;
      continue;
    }
    ++hits;
    EXPECT_NEAR(objects.RockFunction(0, o + h.t * d), 0, 1e-5);
    for (double t = 5; t < h.t - 1e-3; t += 0.005) ASSERT_GT(objects.RockFunction(0, o + t * d), -1e-4) << k;
  }
  EXPECT_GT(hits, 100);
  EXPECT_LT(hits, 390);
}

TEST(SceneObjects, LandRisesToItsPlateau) {
  // Shore at x = 100 rising along +X at 0.1 per metre to a 5 m plateau, no noise.
  const SceneObjects land({MakeLand({100, 0}, 0, 0.1, 5, 0.0, 0.3, 1)}, -3);
  ObjectHit h;
  // z = 10 - 0.05 x meets h = 0.1 (x - 100) at x = 133.33 (h = 3.33 < 5).
  Eigen::Vector3d d = Eigen::Vector3d(1, 0, -0.05).normalized();
  ASSERT_TRUE(land.Intersect({0, 0, 10}, d, 1e9, &h));
  EXPECT_NEAR(h.t * d.x(), 400.0 / 3, 1e-4);
  // z = 10 - 0.02 x would meet the slope at h = 6.67 > 5: it meets the plateau at x = 250.
  d = Eigen::Vector3d(1, 0, -0.02).normalized();
  ASSERT_TRUE(land.Intersect({0, 0, 10}, d, 1e9, &h));
  EXPECT_NEAR(h.t * d.x(), 250, 1e-3);
  EXPECT_NEAR((land.Normal(0, {250, 0, 5}) - Eigen::Vector3d::UnitZ()).norm(), 0, 1e-9);
  // Towards the sea (away from the land) and over the plateau: no hit.
  EXPECT_FALSE(land.Intersect({0, 0, 10}, Eigen::Vector3d(-1, 0, -0.05).normalized(), 1e9, &h));
  EXPECT_FALSE(land.Intersect({0, 0, 10}, Eigen::Vector3d(1, 0, 0.001).normalized(), 1e9, &h));
  // Rough land: the hit lies on the height field and the ray stays above it before.
  const SceneObjects rough({MakeLand({30, -10}, -100, 0.15, 6, 0.5, 0.3, 4)}, -3);
  int hits = 0;
  for (int k = 0; k < 200; ++k) {
    const double a = -0.2 - 1.0 * k / 200, e = -0.02 - 0.2 * ((k * 13) % 200) / 200.0;
    d = Eigen::Vector3d(std::cos(a), std::sin(a), e).normalized();
    if (!rough.Intersect({0, 0, 5}, d, 1e9, &h)) continue;
    ++hits;
    const Eigen::Vector3d p = Eigen::Vector3d(0, 0, 5) + h.t * d;
    EXPECT_NEAR(p.z(), rough.LandHeight(0, p.x(), p.y()), 1e-4);
    for (double t = 0.5; t < h.t - 0.01; t += 0.05) {
      const Eigen::Vector3d q = Eigen::Vector3d(0, 0, 5) + t * d;
      ASSERT_GT(q.z(), rough.LandHeight(0, q.x(), q.y())) << k;
    }
  }
  EXPECT_GT(hits, 50);
}

TEST(SceneObjects, TextureIsFixedToTheSurfaceAndFades) {
  const SceneObjects objects({MakeBox({10, 0, 1}, {2, 2, 2}, 0, 0.3, 1), MakeBox({10, 5, 1}, {2, 2, 2}, 0, 0.3, 2)},
                             -5);
  double sum = 0, sum2 = 0, far_sum = 0, far_max = 0;
  const int n = 4000;  // over 30 x 30 m, so that the 1.5 m octave averages out too
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d p(9, -15 + 30.0 * (k % 80) / 80, 30.0 * (k / 80) / 50);
    const double t = objects.Texture(0, p, 0.005);
    ASSERT_GE(t, 0.4);
    ASSERT_LE(t, 1.6);
    EXPECT_EQ(t, objects.Texture(0, p, 0.005));  // a function of the point alone
    sum += t, sum2 += t * t;
    const double f = objects.Texture(0, p, 10.0);  // a pixel far larger than every feature
    far_sum += f, far_max = std::max(far_max, std::fabs(f - 1));
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 1, 0.1);
  EXPECT_GT(sd, 0.08);  // texture for stereo matching
  EXPECT_LT(far_max, 1e-12);
  EXPECT_NE(objects.Texture(0, {9, 0, 1}, 0.005), objects.Texture(1, {9, 0, 1}, 0.005));  // seeds differ
}

}  // namespace
}  // namespace whvs
