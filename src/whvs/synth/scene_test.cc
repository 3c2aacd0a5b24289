#include <gtest/gtest.h>

#include <cmath>

#include "whvs/camera/rectification.h"
#include "whvs/core/error.h"
#include "whvs/synth/scene.h"

namespace whvs {
namespace {

std::string ErrorOf(const nlohmann::json& j) {
  try {
    SceneFromJson(j, Scene(), "bad.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Scene, PresetsFollowTable1) {
  const Scene a1 = ScenePreset("A1"), b1 = ScenePreset("B1"), b3 = ScenePreset("B3");
  EXPECT_DOUBLE_EQ(a1.sea.spectrum.hs, 0.45);
  EXPECT_NEAR(1.0 / a1.sea.spectrum.tp, 0.35, 1e-12);
  EXPECT_DOUBLE_EQ(a1.rig.baseline, 2.03);
  EXPECT_DOUBLE_EQ(b1.sea.spectrum.hs, 0.65);
  EXPECT_NEAR(1.0 / b1.sea.spectrum.tp, 0.19, 1e-12);
  EXPECT_DOUBLE_EQ(b1.rig.baseline, 1.872);
  EXPECT_DOUBLE_EQ(b3.sea.spectrum.hs, 0.66);
  EXPECT_THROW(ScenePreset("C1"), Error);
}

TEST(Scene, JsonRoundTripIsExact) {
  Scene s = ScenePreset("B2");
  s.sea.seed = 42;
  s.light.foam_coverage = 0.02;
  s.occlusion.pattern = "distributed";
  s.occlusion.ratio = 0.1;
  const nlohmann::json j = SceneToJson(s);
  const Scene back = SceneFromJson(j);
  EXPECT_EQ(SceneToJson(back).dump(), j.dump());
}

TEST(Scene, BadInputIsNamed) {
  EXPECT_NE(ErrorOf({{"sea", {{"hss", 1.0}}}}).find("unknown key 'hss'"), std::string::npos);
  EXPECT_NE(ErrorOf({{"sea", {{"hs", -1.0}}}}).find("hs"), std::string::npos);
  EXPECT_NE(ErrorOf({{"rig", {{"height_above_sea", 0.2}}}}).find("under water"), std::string::npos);
  EXPECT_NE(ErrorOf({{"region", {{"u1", 5000}}}}).find("region"), std::string::npos);
  EXPECT_NE(ErrorOf({{"rig", {{"distortion0", {0.1, 0.2}}}}}).find("distortion0"), std::string::npos);
  EXPECT_NE(ErrorOf({{"sea", {{"hs", "big"}}}}).find("wrong type"), std::string::npos);
  EXPECT_NE(ErrorOf({{"occlusion", {{"pattern", "fog"}}}}).find("occlusion.pattern"), std::string::npos);
  EXPECT_NE(ErrorOf({{"colour", 1}}).find("unknown key 'colour'"), std::string::npos);
  EXPECT_NE(ErrorOf({{"sea", {{"hs", -1.0}}}}).find("bad.json"), std::string::npos);
}

TEST(Scene, GeometryFollowsTheSeaFrameConvention) {
  const Scene s = ScenePreset("A1");
  const SceneGeometry g = BuildSceneGeometry(s);
  // cam0 above the origin; its optical axis projects onto +X and points down by the pitch.
  EXPECT_NEAR((g.cam0_centre - Eigen::Vector3d(0, 0, 12)).norm(), 0, 1e-12);
  const Eigen::Vector3d axis = g.cam0_from_sea.R.transpose() * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(axis.y(), 0, 1e-12);
  EXPECT_GT(axis.x(), 0);
  EXPECT_NEAR(std::asin(-axis.z()) * 180 / M_PI, 35.0, 1e-9);
  // Baseline exact, cam1 to the right of cam0 (cam0 is the left camera after rectification).
  EXPECT_NEAR((g.cam1_centre - g.cam0_centre).norm(), 2.03, 1e-12);
  EXPECT_NEAR(g.rig.Baseline(), 2.03, 1e-12);
  EXPECT_GT(g.rig.Cam1CentreInCam0().x(), 2.0);
  const Rectification r = ComputeRectification(g.rig);
  EXPECT_TRUE(r.cam0_is_left);
  // The reconstruction region's centre looks at tens of metres of sea.
  const Eigen::Vector3d d = g.cam0_from_sea.R.transpose() *
                            g.rig.cam0.PixelToRay(Eigen::Vector2d(0.5 * (412 + 2044), 0.5 * (389 + 1669)));
  const double range = -12.0 / d.z() * std::hypot(d.x(), d.y());
  EXPECT_GT(range, 12);
  EXPECT_LT(range, 30);
}

// A scaled scene's pixel sees along the ray of the matching position of the original image
// (both cameras, lens distortion included), and its region covers the same sea.
TEST(Scene, ImageScaleKeepsTheRays) {
  for (const char* preset : {"A1", "B2", "shore"}) {
    const Scene s = ScenePreset(preset);
    const Scene h = ScaleImageResolution(s, 0.5);
    EXPECT_EQ(h.rig.width, int(std::lround(0.5 * s.rig.width))) << preset;
    EXPECT_NEAR(h.rig.focal_px, 0.5 * s.rig.focal_px, 1e-12);
    const SceneGeometry g = BuildSceneGeometry(s), gh = BuildSceneGeometry(h);
    for (const Eigen::Vector2d px : {Eigen::Vector2d(10, 20), Eigen::Vector2d(600, 500), Eigen::Vector2d(900.5, 30.25)}) {
      const Eigen::Vector2d orig = (px.array() + 0.5) / 0.5 - 0.5;
      EXPECT_NEAR((gh.rig.cam0.PixelToRay(px) - g.rig.cam0.PixelToRay(orig)).norm(), 0, 1e-9) << preset;
      EXPECT_NEAR((gh.rig.cam1.PixelToRay(px) - g.rig.cam1.PixelToRay(orig)).norm(), 0, 1e-9) << preset;
    }
    EXPECT_NEAR(h.region.u0, 0.5 * s.region.u0, 0.5);
    EXPECT_NEAR(h.region.v1, 0.5 * s.region.v1, 0.5);
  }
  const Scene a = ScaleImageResolution(ScenePreset("A1"), 2.0);
  EXPECT_EQ(a.rig.width, 4912);
  for (double bad : {0.0, -1.0, 4.5, std::nan("")}) EXPECT_THROW(ScaleImageResolution(ScenePreset("A1"), bad), Error);
  try {
    ScaleImageResolution(ScenePreset("A1"), 0.02);
    ADD_FAILURE() << "no error for a tiny image";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("at least 64 x 64 px"), std::string::npos) << e.what();
  }
}

TEST(Scene, ObjectsRoundTripThroughJson) {
  Scene s = ScenePreset("A1");
  s.objects = {MakeBox({20, 2, 0.5}, {1, 2, 3}, 30, 0.4, 5), MakeRock({15, -3, 0.2}, {1.5, 1.2, 1.0}, -20, 0.3, 0.2, 6),
               MakeLand({60, -20}, -90, 0.1, 8, 0.5, 0.35, 7)};
  const nlohmann::json j = SceneToJson(s);
  ASSERT_EQ(j.at("objects").size(), 3u);
  EXPECT_NEAR(j.at("objects")[0].at("yaw_deg").get<double>(), 30.0, 1e-12);
  EXPECT_FALSE(j.at("objects")[0].contains("radii"));  // only the keys of its type
  EXPECT_FALSE(j.at("objects")[2].contains("centre"));
  const Scene back = SceneFromJson(j);
  ASSERT_EQ(back.objects.size(), 3u);
  EXPECT_EQ(back.objects[1].type, "rock");
  EXPECT_NEAR(back.objects[1].yaw, -20 * M_PI / 180, 1e-15);
  EXPECT_DOUBLE_EQ(back.objects[2].height_max, 8);
  EXPECT_EQ(SceneToJson(back).dump(), j.dump());
  // Without objects scene.json has no "objects" key (its text is that of a sea-only scene).
  EXPECT_FALSE(SceneToJson(ScenePreset("A1")).contains("objects"));
  EXPECT_TRUE(ScenePreset("A1").objects.empty());
}

TEST(Scene, BadObjectsAreNamed) {
  const nlohmann::json box = {{"type", "box"}, {"centre", {20, 0, 1}}, {"size", {1, 1, 1}}};
  auto with = [](nlohmann::json o, const char* key, const nlohmann::json& value) {
    o[key] = value;
    return nlohmann::json{{"objects", {{{"type", "rock"}}, o}}};
  };
  EXPECT_EQ(ErrorOf({{"objects", {box}}}), "");
  EXPECT_NE(ErrorOf(with(box, "type", "cone")).find("objects[1].type: expected box, rock or land, got 'cone'"),
            std::string::npos)
      << ErrorOf(with(box, "type", "cone"));
  EXPECT_NE(ErrorOf(with(box, "size", {1, -2, 1})).find("scene.objects[1].size: must be 3 values > 0 m"),
            std::string::npos)
      << ErrorOf(with(box, "size", {1, -2, 1}));
  EXPECT_NE(ErrorOf(with(box, "size", {1, 2})).find("objects[1].size"), std::string::npos);
  EXPECT_NE(ErrorOf(with(box, "radius", 2)).find("objects[1]: unknown key 'radius'"), std::string::npos);
  EXPECT_NE(ErrorOf(with(box, "roughness", 0.1)).find("objects[1]: unknown key 'roughness'"), std::string::npos);
  EXPECT_NE(ErrorOf(with(box, "albedo", 1.5)).find("objects[1].albedo"), std::string::npos);
  EXPECT_NE(ErrorOf(with(box, "centre", {0, 0, 12})).find("cam0 (at 0, 0, 12 m) is inside the box"),
            std::string::npos);
  EXPECT_NE(ErrorOf({{"objects", {{{"type", "rock"}, {"roughness", 0.7}}}}}).find("objects[0].roughness"),
            std::string::npos);
  EXPECT_NE(ErrorOf({{"objects", {{{"type", "land"}, {"slope", 0.0}}}}}).find("objects[0].slope"), std::string::npos);
  EXPECT_NE(ErrorOf({{"objects", {{{"type", "land"}, {"shore_point", {-50, 0}}, {"slope", 1.0}, {"height_max", 20}}}}}).find("above the land"),
            std::string::npos);
  EXPECT_NE(ErrorOf({{"objects", {{{"size", {1, 1, 1}}}}}}).find("objects[0]: expected an object with a \"type\""),
            std::string::npos);
  EXPECT_NE(ErrorOf({{"objects", box}}).find("objects: expected a list"), std::string::npos);
  EXPECT_NE(ErrorOf({{"objects", {box}}, {"sea", {{"hs", -1.0}}}}).find("bad.json"), std::string::npos);
}

TEST(Scene, PresetsWithObjectsHaveTheHorizonInView) {
  for (const char* name : {"shore", "ship", "pier"}) {
    const Scene s = ScenePreset(name);
    EXPECT_EQ(s.name, name);
    EXPECT_FALSE(s.objects.empty()) << name;
    EXPECT_NO_THROW(s.Check()) << name;
    EXPECT_GT(s.grid.x_max, s.grid.x_min) << name;  // explicit grid (the region sees the horizon)
    // The top row of the image looks above the horizon.
    const SceneGeometry g = BuildSceneGeometry(s);
    const Eigen::Vector3d top = g.cam0_from_sea.R.transpose() * g.rig.cam0.PixelToRay({0.5 * s.rig.width, 0});
    EXPECT_GT(top.z(), 0) << name;
    // JSON round trip of the whole preset.
    EXPECT_EQ(SceneToJson(SceneFromJson(SceneToJson(s))).dump(), SceneToJson(s).dump()) << name;
  }
  const Scene shore = ScenePreset("shore");
  EXPECT_EQ(shore.rig.width, 1920);
  EXPECT_DOUBLE_EQ(shore.rig.baseline, 1.0);
  EXPECT_DOUBLE_EQ(shore.rig.height_above_sea, 5.2);
}

}  // namespace
}  // namespace whvs
