#include "whvs/pipeline/synth_sequence.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <unistd.h>

#include "whvs/camera/rectification.h"
#include "whvs/camera/wass_calibration.h"
#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/io/pfm.h"
#include "whvs/synth/test_scenes.h"

namespace whvs {
namespace {
namespace fs = std::filesystem;

fs::path TempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("whvs_synth_test_" + std::to_string(::getpid())) / name;
  fs::remove_all(d);
  fs::create_directories(d.parent_path());
  return d;
}

TEST(SynthSequence, WritesAConsistentDataSet) {
  SynthOptions o;
  o.scene = testing::ScaledScene("A2", 0.2);
  o.scene.grid.dx = 0.25;
  o.scene.occlusion.pattern = "localized";
  o.scene.occlusion.ratio = 0.1;
  o.frames = 3;
  o.fps = 5;
  o.out = TempDir("run");
  const SynthSummary s = RunSynth(o);
  EXPECT_EQ(s.frames, 3);
  EXPECT_NEAR(s.realized_hm0, 0.36, 0.03 * 0.36);
  for (const char* f : {"scene.json", "config/intrinsics_00.xml", "config/ext_T.xml", "cam0/000002.png",
                        "cam1/000000.png", "rectified/cam1/000001.png", "gt/disparity/000002.pfm",
                        "gt/valid/000000.png", "gt/eta.nc", "gt/velocity.nc", "gt/spectrum.json",
                        "masks/cam0/000001.png", "preview/pair_000000.png"})
    EXPECT_TRUE(fs::exists(o.out / f)) << f;
  EXPECT_FALSE(fs::exists(fs::path(o.out.string() + ".partial")));

  // The calibration written is the rig rendered (T in metres).
  const StereoRig rig = ReadWassCalibration(o.out / "config", o.scene.rig.width, o.scene.rig.height);
  EXPECT_NEAR(rig.Baseline(), 2.03, 1e-9);
  const SceneGeometry g = BuildSceneGeometry(o.scene);
  EXPECT_NEAR((rig.cam1_from_cam0.R - g.rig.cam1_from_cam0.R).norm(), 0, 1e-12);

  // eta.nc holds the surface at the grid points: re-evaluate frame 2 and compare.
  NetcdfReader nc(o.out / "gt/eta.nc");
  const auto x = nc.ReadDouble("x"), y = nc.ReadDouble("y"), t = nc.ReadDouble("time");
  const auto eta = nc.ReadFloat("eta");
  ASSERT_EQ(t.size(), 3u);
  EXPECT_NEAR(t[2], 0.4, 1e-12);
  EXPECT_EQ(nc.AttributeString("eta", "units"), "m");
  SeaSurface sea(o.scene.sea);
  sea.SetTime(0.4);
  const size_t nx = x.size(), ny = y.size();
  double max_err = 0;
  for (size_t j = 0; j < ny; j += 3)
    for (size_t i = 0; i < nx; i += 3)
      max_err = std::max(max_err, std::fabs(eta[2 * nx * ny + j * nx + i] - sea.Height(x[i], y[j])));
  EXPECT_LT(max_err, 1e-6);

  // The stored disparity triangulates onto the stored surface (PFM float precision).
  const cv::Mat d = ReadPfm(o.out / "gt/disparity/000002.pfm");
  const cv::Mat valid = ReadGrayImage(o.out / "gt/valid/000002.png");
  const Rectification rect = ComputeRectification(g.rig);
  const Rigid3 sea_from_cam0 = g.cam0_from_sea.Inverse();
  long n = 0;
  double zerr = 0;
  const auto& r = o.scene.region;
  for (int v = r.v0; v < r.v1; v += 4)
    for (int u = r.u0; u < r.u1; u += 4) {
      if (!valid.at<uint8_t>(v, u)) continue;
      ASSERT_TRUE(std::isfinite(d.at<float>(v, u)));
      const Eigen::Vector3d p = sea_from_cam0 * rect.Triangulate(u, v, d.at<float>(v, u));
      zerr = std::max(zerr, std::fabs(p.z() - sea.Height(p.x(), p.y())));
      ++n;
    }
  EXPECT_GT(n, 1000);
  EXPECT_LT(zerr, 1e-3);

  // Occlusion masks cover the requested fraction of the region and are painted in.
  const cv::Mat mask = ReadGrayImage(o.out / "masks/cam0/000001.png");
  const cv::Rect region(r.u0, r.v0, r.u1 - r.u0, r.v1 - r.v0);
  EXPECT_NEAR(double(cv::countNonZero(mask(region))) / region.area(), 0.1, 0.005);
  const cv::Mat img = ReadGrayImage(o.out / "cam0/000001.png");
  EXPECT_EQ(cv::countNonZero((img != 235) & mask), 0);

  // An existing output folder is refused (no overwrite by accident).
  EXPECT_THROW(RunSynth(o), Error);
  fs::remove_all(o.out.parent_path());
}

// --no-images: the ground-truth surface alone (what long spectral/velocity records use) is the
// same surface the rendered run writes, with no image, disparity or mask folder.
TEST(SynthSequence, SurfaceOnlyRunWritesTheSameSurface) {
  SynthOptions o;
  o.scene = testing::ScaledScene("B1", 0.2);
  o.scene.grid.dx = 0.25;
  o.frames = 2;
  o.fps = 2;
  o.out = TempDir("full");
  RunSynth(o);
  SynthOptions s = o;
  s.images = false;
  s.frames = 3;
  s.out = TempDir("surface_only");
  RunSynth(s);
  for (const char* f : {"gt/eta.nc", "gt/velocity.nc", "gt/spectrum.json", "scene.json", "config/ext_T.xml"})
    EXPECT_TRUE(fs::exists(s.out / f)) << f;
  for (const char* f : {"cam0", "cam1", "rectified", "gt/disparity", "gt/valid", "masks"})
    EXPECT_FALSE(fs::exists(s.out / f)) << f;
  NetcdfReader a(o.out / "gt/eta.nc"), b(s.out / "gt/eta.nc");
  const auto ea = a.ReadFloat("eta"), eb = b.ReadFloat("eta");
  ASSERT_EQ(eb.size(), ea.size() / 2 * 3);
  for (size_t k = 0; k < ea.size(); ++k) ASSERT_EQ(ea[k], eb[k]) << k;
  NetcdfReader va(o.out / "gt/velocity.nc"), vb(s.out / "gt/velocity.nc");
  const auto wa = va.ReadFloat("w"), wb = vb.ReadFloat("w");
  for (size_t k = 0; k < wa.size(); ++k) ASSERT_EQ(wa[k], wb[k]) << k;
  s.ground_truth = false;
  s.out = TempDir("nothing");
  EXPECT_THROW(RunSynth(s), Error);
  fs::remove_all(o.out.parent_path());
}

// Objects: exact sea masks of both raw views for every frame, the sea fraction in the summary
// and run.json, the objects in scene.json, and eta.nc's valid points not behind them.
TEST(SynthSequence, WritesSeaMasksOfScenesWithObjects) {
  SynthOptions o;
  o.scene = testing::ScaledScene("A1", 0.2);
  o.scene.grid.dx = 0.25;
  o.scene.objects = {MakeRock({16, 0, 0.3}, {1.5, 1.2, 1.3}, 0, 0.25, 0.25, 3),
                     MakeBox({22, 4, 0.5}, {1, 1, 3}, 10, 0.4, 4)};
  o.frames = 2;
  o.fps = 4;
  o.velocity = false;
  o.out = TempDir("objects");
  const SynthSummary s = RunSynth(o);
  for (const char* f : {"gt/sea/cam0/000000.png", "gt/sea/cam0/000001.png", "gt/sea/cam1/000001.png",
                        "preview/sea_000000.png"})
    EXPECT_TRUE(fs::exists(o.out / f)) << f;
  const auto& r = o.scene.region;
  const cv::Rect region(r.u0, r.v0, r.u1 - r.u0, r.v1 - r.v0);
  double sea = 0;
  for (const char* f : {"gt/sea/cam0/000000.png", "gt/sea/cam0/000001.png"}) {
    const cv::Mat m = ReadGrayImage(o.out / f);
    EXPECT_EQ(cv::countNonZero((m != 0) & (m != 255)), 0);  // 0 or 255 only
    sea += 0.5 * cv::countNonZero(m(region)) / double(region.area());
  }
  EXPECT_NEAR(s.sea_fraction, sea, 1e-9);
  EXPECT_GT(s.sea_fraction, 0.8);
  EXPECT_LT(s.sea_fraction, 0.99);
  EXPECT_LT(s.valid_fraction, s.sea_fraction);  // and the sea hidden from cam1 is not valid either
  const nlohmann::json run = nlohmann::json::parse(ReadTextFile(o.out / "run.json"));
  EXPECT_NEAR(run.at("region_sea_fraction").get<double>(), s.sea_fraction, 1e-12);
  EXPECT_EQ(ReadScene(o.out / "scene.json").objects.size(), 2u);
  // eta.nc: the points that the rock and the box hide from cam0 are not valid.
  NetcdfReader nc(o.out / "gt/eta.nc");
  const auto valid = nc.ReadInt("valid");  // (ubyte read as int)
  Scene open_sea = o.scene;
  open_sea.objects.clear();
  const SeaGrid grid = MakeSeaGrid(open_sea, BuildSceneGeometry(open_sea));
  long with = 0, without = 0;
  for (size_t k = 0; k < valid.size(); ++k) with += valid[k] != 0, without += grid.valid[k] != 0;
  EXPECT_LT(with, without - 50);
  EXPECT_GT(with, 0.8 * without);
  fs::remove_all(o.out.parent_path());
}

TEST(SynthSequence, BadOptionsWriteNothing) {
  SynthOptions o;
  o.scene = testing::ScaledScene("A1", 0.2);
  o.out = TempDir("bad");
  o.frames = 0;
  EXPECT_THROW(RunSynth(o), Error);
  o.frames = 1;
  o.scene.region.u1 = 100000;  // outside the image
  EXPECT_THROW(RunSynth(o), Error);
  o.scene = testing::ScaledScene("A1", 0.2);
  o.scene.region.v0 = 0;  // the top of the image sees the horizon: not only sea
  o.scene.rig.pitch_deg = 10;
  EXPECT_THROW(RunSynth(o), Error);
  EXPECT_FALSE(fs::exists(o.out));
  EXPECT_FALSE(fs::exists(fs::path(o.out.string() + ".partial")));
  fs::remove_all(o.out.parent_path());
}

}  // namespace
}  // namespace whvs

namespace whvs {
namespace {

// The printed summary says what the run wrote: no realized Hm0 or "GT grid" for an
// images-only run (--no-ground-truth), no "rendered" for a surface-only one (--no-images).
TEST(SynthSummaryFormat, SaysWhatWasWritten) {
  SynthSummary s;
  s.frames = 4, s.seconds = 8, s.seconds_per_pair = 2, s.realized_hm0 = 0.45;
  s.disparity_min = 100, s.disparity_max = 300, s.valid_fraction = 0.9;
  s.images = true, s.ground_truth = false;
  std::string t = s.Format();
  EXPECT_NE(t.find("rendered      4 stereo pairs"), std::string::npos) << t;
  EXPECT_EQ(t.find("realized Hm0"), std::string::npos) << t;
  EXPECT_EQ(t.find("GT"), std::string::npos) << t;
  s.images = false, s.ground_truth = true;
  t = s.Format();
  EXPECT_NE(t.find("(surface)     4 surface frames"), std::string::npos) << t;
  EXPECT_NE(t.find("realized Hm0         0.450 m"), std::string::npos) << t;
  EXPECT_EQ(t.find("GT disparity"), std::string::npos) << t;
  s.images = true;
  EXPECT_NE(s.Format().find("GT disparity         100.0 .. 300.0 px"), std::string::npos);
  EXPECT_EQ(s.Format().find("resumed"), std::string::npos);
  // A resumed run counts the frames it rendered itself and those it found done.
  s.frames_resumed = 3, s.ranks = 2;
  t = s.Format();
  EXPECT_NE(t.find("rendered      1 stereo pairs in 8.0 s (2.00 s per frame, 0.50 frames/s) by 2 MPI ranks"),
            std::string::npos) << t;
  EXPECT_NE(t.find("frames resumed       3 of 4 (done by an earlier run)"), std::string::npos) << t;
}

}  // namespace
}  // namespace whvs
