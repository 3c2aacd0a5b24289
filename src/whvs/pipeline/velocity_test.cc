// `whvs velocity` end to end on a short synthetic record (whvs synth ground truth only): the
// outputs exist and are complete, the comparison with the truth is written, and bad input is
// an error that leaves nothing behind.
#include <gtest/gtest.h>

#include <cmath>

#include "whvs/core/test_support.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/pipeline/synth_sequence.h"
#include "whvs/pipeline/velocity.h"

namespace whvs {
namespace {
namespace fs = std::filesystem;

// A1, only waves a 0.5 m grid and 4 Hz resolve (k <= 4 rad/m), 40 frames (10 s), 24 m x 16 m.
fs::path SynthRun() {
  static const fs::path dir = [] {
    SynthOptions so;
    so.scene = ScenePreset("A1");
    so.scene.sea.k_cutoff = 4.0;
    so.scene.grid.dx = 0.5;
    so.scene.grid.x_min = 12, so.scene.grid.x_max = 36, so.scene.grid.y_min = -8, so.scene.grid.y_max = 8;
    so.scene.velocity_depths = {0.0, -1.0};
    so.frames = 40;
    so.fps = 4;
    so.images = false;
    so.preview = false;
    so.out = testing::TestRoot() / "synth_a1";
    RunSynth(so);
    return so.out;
  }();
  return dir;
}

TEST(Velocity, EndToEndAgainstTruth) {
  const fs::path run = SynthRun();
  VelocityOptions o;
  o.eta_file = run / "gt/eta.nc";
  o.out = testing::TestDir() / "vel";
  o.depths = {-1.0, -0.5};
  o.truth = run;
  o.linear = true;
  o.solver.fit_level = "mean";
  o.vtk = true;
  o.vtk_every = 10;
  o.figures = 2;
  const nlohmann::json s = RunVelocity(o);
  EXPECT_FALSE(fs::exists(fs::path(o.out.string() + ".partial")));
  NetcdfReader nc(o.out / "velocity.nc");
  EXPECT_EQ(nc.Shape("w"), (std::vector<size_t>{40, 2, 33, 49}));
  EXPECT_EQ(nc.Shape("w_s"), (std::vector<size_t>{40, 33, 49}));
  EXPECT_EQ(nc.AttributeString("u", "units"), "m s-1");
  EXPECT_EQ(nc.AttributeString("w", "standard_name"), "upward_sea_water_velocity");
  EXPECT_EQ(nc.AttributeString("z", "positive"), "up");
  EXPECT_EQ(nc.ReadDouble("z"), (std::vector<double>{-1.0, -0.5}));
  // The record is short (10 s, ~3.5 peak periods): the time integral's leakage (~sqrt(2 f_c T) /
  // (pi f_p T) = 16% for f_c = 2/T) dominates U_x, U_y; U_z (spectral d/dt) stays within 10%.
  const auto& lv = s["metrics"]["levels"];
  ASSERT_TRUE(lv.contains("surface") && lv.contains("z=-1"));
  EXPECT_FALSE(lv.contains("z=-0.5"));  // not in the truth
  EXPECT_LT(lv["surface"]["w"]["all"].get<double>(), 0.10);
  EXPECT_LT(lv["surface"]["u"]["all"].get<double>(), 0.30);
  EXPECT_LT(lv["z=-1"]["w"]["interior"].get<double>(), 0.20);
  for (int f : {0, 10, 20, 30}) {
    char name[64];
    std::snprintf(name, sizeof name, "vtk/frame_%06d.vts", f);
    EXPECT_TRUE(fs::exists(o.out / name)) << name;
  }
  EXPECT_TRUE(fs::exists(o.out / "vtk/velocity.pvd"));
  const cv::Mat fig = ReadGrayImage(o.out / "figures/uz_over_eta_000039.png");
  EXPECT_GT(fig.cols, 200);
  EXPECT_TRUE(fs::exists(o.out / "summary.json"));
}

TEST(Velocity, ZeroSurfaceGivesZeroVelocityFile) {
  const fs::path dir = testing::TestDir();
  {
    NetcdfWriter w(dir / "flat.nc");
    w.AddDimension("time", 8);
    w.AddDimension("y", 5);
    w.AddDimension("x", 6);
    w.AddVariable("time", NcType::kDouble, {"time"});
    w.AddVariable("y", NcType::kDouble, {"y"});
    w.AddVariable("x", NcType::kDouble, {"x"});
    w.AddVariable("eta", NcType::kFloat, {"time", "y", "x"});
    w.EndDefine();
    w.Write("time", std::vector<double>{0, 0.25, 0.5, 0.75, 1, 1.25, 1.5, 1.75});
    w.Write("y", std::vector<double>{0, 1, 2, 3, 4});
    w.Write("x", std::vector<double>{0, 1, 2, 3, 4, 5});
    w.Write("eta", std::vector<float>(8 * 30, 0.f));
    w.Close();
  }
  VelocityOptions o;
  o.eta_file = dir / "flat.nc";
  o.out = dir / "out";
  o.cutoff_hz = 0.5;
  RunVelocity(o);
  NetcdfReader nc(o.out / "velocity.nc");
  for (const char* v : {"u_s", "v_s", "w_s", "u", "v", "w"})
    for (float x : nc.ReadFloat(v)) ASSERT_EQ(x, 0.f) << v;
}

TEST(Velocity, BadInputIsAnErrorAndWritesNothing) {
  const fs::path run = SynthRun();
  const fs::path dir = testing::TestDir();
  VelocityOptions o;
  o.out = dir / "out";
  o.eta_file = dir / "missing.nc";
  testing::ExpectError([&] { RunVelocity(o); }, {"missing.nc", "no such file"});
  o.eta_file = run / "gt/eta.nc";
  o.depths = {0.5};
  testing::ExpectError([&] { RunVelocity(o); }, {"--depths", "<= 0"});
  o.depths = {-1};
  o.solver.solver = "magic";
  testing::ExpectError([&] { RunVelocity(o); }, {"--solver", "magic"});
  o.solver.solver = "direct";
  o.frames = "5:6";
  testing::ExpectError([&] { RunVelocity(o); }, {"--frames", "at least 3"});
  o.frames = "";
  o.eta_file = run / "gt/velocity.nc";  // a NetCDF without eta
  testing::ExpectError([&] { RunVelocity(o); }, {"velocity.nc", "no variable 'eta'"});
  EXPECT_FALSE(fs::exists(o.out));
  EXPECT_FALSE(fs::exists(fs::path(o.out.string() + ".partial")));
  fs::create_directories(o.out);
  o.eta_file = run / "gt/eta.nc";
  testing::ExpectError([&] { RunVelocity(o); }, {"output folder exists"});
}

}  // namespace
}  // namespace whvs
