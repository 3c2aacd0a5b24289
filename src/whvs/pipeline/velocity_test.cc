// `whvs velocity` end to end on a short synthetic record (whvs synth ground truth only): the
// outputs exist and are complete, the comparison with the truth is written, and bad input is
// an error that leaves nothing behind. On records written here: the anti-alias filter keeps the
// resolved band only, and the truth comparison uses the truth at z = eta, eta and the truth's
// band when the truth file has them (and the metrics of a truth without them are unchanged).
#include <gtest/gtest.h>

#include <cmath>

#include "whvs/core/test_support.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/pipeline/synth_sequence.h"
#include "whvs/pipeline/velocity.h"
#include "whvs/waves/resolved_band.h"

namespace whvs {
namespace {
namespace fs = std::filesystem;

// A1, only waves a 0.5 m grid and 4 Hz resolve (k <= 4 rad/m), 40 frames (10 s), 24 m x 16 m.
// eta.nc of a record (x, y from 0, time from 0).
void WriteEtaRecord(const fs::path& path, const GridRecord& eta) {
  NetcdfWriter w(path);
  w.AddDimension("time", eta.nt);
  w.AddDimension("y", eta.ny);
  w.AddDimension("x", eta.nx);
  w.AddVariable("time", NcType::kDouble, {"time"});
  w.AddVariable("y", NcType::kDouble, {"y"});
  w.AddVariable("x", NcType::kDouble, {"x"});
  w.AddVariable("eta", NcType::kFloat, {"time", "y", "x"});
  w.EndDefine();
  std::vector<double> t(eta.nt), y(eta.ny), x(eta.nx);
  for (int k = 0; k < eta.nt; ++k) t[k] = k * eta.dt;
  for (int j = 0; j < eta.ny; ++j) y[j] = j * eta.dy;
  for (int i = 0; i < eta.nx; ++i) x[i] = i * eta.dx;
  w.Write("time", t);
  w.Write("y", y);
  w.Write("x", x);
  w.Write("eta", eta.data);
  w.Close();
}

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
  // (pi f_p T) = 16% for f_c = 2/T) dominates U_x, U_y; U_z (spectral d/dt) stays within 10% of
  // the linear truth at z = 0 (level z=0: the truth has u_s, and no depth 0 is asked for).
  // Against the truth at z = eta (level surface) the linear estimate also misses the O(k eta)
  // change of the velocity between z = 0 and z = eta: k_p H_s / 2 = 0.11 at the peak, more for
  // the shorter waves that weigh most in U_z; with the 10% above, < 20%.
  const auto& lv = s["metrics"]["levels"];
  ASSERT_TRUE(lv.contains("surface") && lv.contains("z=0") && lv.contains("z=-1")) << s["metrics"].dump(1);
  EXPECT_FALSE(lv.contains("z=-0.5"));  // not in the truth
  EXPECT_LT(lv["z=0"]["w"]["all"].get<double>(), 0.10);
  EXPECT_LT(lv["z=0"]["u"]["all"].get<double>(), 0.30);
  EXPECT_LT(lv["surface"]["w"]["all"].get<double>(), 0.20);
  EXPECT_LT(lv["z=-1"]["w"]["interior"].get<double>(), 0.20);
  // The truth is limited to the band of its grid and frame rate, this run's band; the eta used
  // (after the anti-alias filter) differs from the truth's by the filter's ringing at the ends of
  // the 10 s record, (2 / pi) omega / (omega_max^2 t) = 0.6% on average at the peak: < 2%.
  EXPECT_FALSE(s["metrics"]["band_mismatch"].get<bool>());
  EXPECT_EQ(s["metrics"]["truth_band"], "resolved");
  ASSERT_TRUE(s["metrics"].contains("eta"));
  EXPECT_LT(s["metrics"]["eta"]["all"].get<double>(), 0.02);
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
  {
    NetcdfWriter w(dir / "no_eta.nc");
    w.AddDimension("x", 3);
    w.AddVariable("x", NcType::kDouble, {"x"});
    w.EndDefine();
    w.Write("x", std::vector<double>{0, 1, 2});
    w.Close();
  }
  o.eta_file = dir / "no_eta.nc";
  testing::ExpectError([&] { RunVelocity(o); }, {"no_eta.nc", "no variable 'eta'"});
  EXPECT_FALSE(fs::exists(o.out));
  EXPECT_FALSE(fs::exists(fs::path(o.out.string() + ".partial")));
  fs::create_directories(o.out);
  o.eta_file = run / "gt/eta.nc";
  testing::ExpectError([&] { RunVelocity(o); }, {"output folder exists"});
}

// A deep-water plane wave a cos(kx x + ky y - omega t + phase), omega^2 = g |k|.
struct PlaneWave {
  double a, kx, ky, phase;
  double omega() const { return std::sqrt(9.81 * std::hypot(kx, ky)); }
};

GridRecord PlaneWaves(const std::vector<PlaneWave>& waves, int nt, int ny, int nx, double dt, double dx) {
  GridRecord r(nt, ny, nx, dt, dx, dx);
  for (int t = 0; t < nt; ++t)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        for (const PlaneWave& w : waves)
          r.at(t, j, i) += float(w.a * std::cos(w.kx * i * dx + w.ky * j * dx - w.omega() * t * dt + w.phase));
  return r;
}

// Relative RMSE of velocity.nc's w_s against d eta / dt of the wave w (linear U_z) over the
// cells >= margin m from the grid edges and the frames >= margin_t s from the record ends.
double SurfaceUzError(const fs::path& velocity_nc, const PlaneWave& w, const GridRecord& shape, double margin,
                      double margin_t) {
  const std::vector<float> uz = NetcdfReader(velocity_nc).ReadFloat("w_s");
  const int mt = int(std::lround(margin_t / shape.dt)), mx = int(std::lround(margin / shape.dx));
  double e2 = 0, r2 = 0;
  for (int t = mt; t < shape.nt - mt; ++t)
    for (int j = mx; j < shape.ny - mx; ++j)
      for (int i = mx; i < shape.nx - mx; ++i) {
        const double th = w.kx * i * shape.dx + w.ky * j * shape.dx - w.omega() * t * shape.dt + w.phase;
        const double want = w.a * w.omega() * std::sin(th);
        e2 += std::pow(uz[shape.index(t, j, i)] - want, 2), r2 += want * want;
      }
  return std::sqrt(e2 / r2);
}

// A 0.5 m grid at 4 Hz resolves |k| <= k_max = 0.8 pi / 0.5 = 5.03 rad/m, f <= f_max = 0.8 * 2 Hz
// (k(f_max) = 10.3 rad/m is the larger limit). The record holds a wave in that band (|k| = 1.04
// rad/m, 0.51 Hz, U_z amplitude 0.064 m/s) and one the grid still samples but beyond k_max
// ((5.5, 5.5) rad/m, |k| = 7.8, 1.39 Hz < f_max: out of the band in k only; U_z amplitude 0.026
// m/s). With the anti-alias filter U_z (linear theory: d eta/dt) is the in-band wave's: the
// filter's ringing at >= 4 m and >= 2 s from the edges and ends (hydro/denoise.h) is 0.7% of the
// in-band eta in space, 1% in time, which d/dt weights by omega_max / omega = 3.1 (3%), plus
// 1 / (pi 2.75 rad/m 4 m) = 2.9% of the out-of-band wave (1.2% of the in-band U_z): < 5% on the
// border of the interior, less as an RMS over it. Without the filter the out-of-band wave's U_z
// stays: 0.026 / 0.064 = 0.41 of the in-band one. eta's variance removed is the out-of-band
// wave's share, 0.003^2 / (0.02^2 + 0.003^2) = 0.022, plus the in-band wave's leak across the
// band edge (about 1 / (pi^2 n) of it per axis, n = 31-40 bins inside in kx, ky and omega: < 1%).
TEST(Velocity, AntiAliasKeepsTheResolvedBandOnly) {
  const fs::path dir = testing::TestDir();
  const double dt = 0.25, dx = 0.5;
  const PlaneWave in_band{0.02, 1.0, 0.3, 0.4}, beyond{0.003, 5.5, 5.5, 1.3};
  const GridRecord eta = PlaneWaves({in_band, beyond}, 64, 40, 64, dt, dx);
  WriteEtaRecord(dir / "eta.nc", eta);
  VelocityOptions o;
  o.eta_file = dir / "eta.nc";
  o.out = dir / "on";
  o.depths = {-1};
  o.linear = true;
  o.cutoff_hz = 0.1;
  o.denoise = "off";
  o.figures = 0;
  const nlohmann::json on = RunVelocity(o);
  o.anti_alias = false;
  o.out = dir / "off";
  const nlohmann::json off = RunVelocity(o);
  const ResolvedBand band = ResolvedBandOf(dx, dx, dt);
  EXPECT_NEAR(band.k_max, 0.8 * M_PI / dx, 1e-12);
  EXPECT_NEAR(band.f_max_hz(), 1.6, 1e-12);
  for (const nlohmann::json* s : {&on, &off}) {
    EXPECT_DOUBLE_EQ((*s)["band"]["k_max_rad_m"].get<double>(), band.k_max);
    EXPECT_DOUBLE_EQ((*s)["band"]["f_max_hz"].get<double>(), band.f_max_hz());
    EXPECT_DOUBLE_EQ((*s)["band"]["fraction"].get<double>(), 0.8);
  }
  EXPECT_TRUE(on["band"]["applied"].get<bool>());
  EXPECT_EQ(on["settings"]["anti_alias"], true);
  EXPECT_FALSE(off["band"]["applied"].get<bool>());
  EXPECT_EQ(off["settings"]["anti_alias"], false);
  EXPECT_EQ(off["band"]["variance_removed"].get<double>(), 0.0);
  const double share = 0.003 * 0.003 / (0.02 * 0.02 + 0.003 * 0.003);
  EXPECT_GT(on["band"]["variance_removed"].get<double>(), share - 0.002);
  EXPECT_LT(on["band"]["variance_removed"].get<double>(), share + 0.01);
  const double e_on = SurfaceUzError(dir / "on/velocity.nc", in_band, eta, 4, 2),
               e_off = SurfaceUzError(dir / "off/velocity.nc", in_band, eta, 4, 2);
  std::printf("anti-alias: U_z error against the in-band wave %.4f (on), %.4f (off); variance removed %.4f\n", e_on,
              e_off, on["band"]["variance_removed"].get<double>());
  EXPECT_LT(e_on, 0.05);
  EXPECT_NEAR(e_off, 0.026 / 0.064, 0.05);
  NetcdfReader nc(dir / "on/velocity.nc");
  EXPECT_DOUBLE_EQ(nc.AttributeDouble("", "band_k_max_rad_m"), band.k_max);
  EXPECT_DOUBLE_EQ(nc.AttributeDouble("", "band_f_max_hz"), band.f_max_hz());
  EXPECT_NE(nc.AttributeString("", "band").find("low-passed to this band"), std::string::npos);
  EXPECT_NE(NetcdfReader(dir / "off/velocity.nc").AttributeString("", "band").find("anti-alias filter off"),
            std::string::npos);
  EXPECT_NE(FormatVelocitySummary(on).find("band: |k| <= 5.027 rad/m, f <= 1.6 Hz (anti-alias filter on"),
            std::string::npos)
      << FormatVelocitySummary(on);
  EXPECT_NE(FormatVelocitySummary(off).find("anti-alias filter off"), std::string::npos);
}

// A small record (one standing wave on the DCT grid, in the band, so the anti-alias filter
// keeps it: hydro_test) and the velocities it gives, from which the truth files below are made.
struct SmallRun {
  GridRecord eta;                            // the input (one NaN cell)
  GridRecord clean;                          // without the NaN
  std::vector<float> surface[3];             // u_s, v_s, w_s (time, y, x)
  std::vector<float> deep[3];                // u, v, w at z = -1 (time, 1, y, x)
};

const SmallRun& SmallRecord() {
  static const SmallRun run = [] {
    SmallRun r;
    r.clean = GridRecord(32, 16, 24, 0.25, 0.5, 0.5);
    for (int t = 0; t < 32; ++t)
      for (int j = 0; j < 16; ++j)
        for (int i = 0; i < 24; ++i)
          r.clean.at(t, j, i) = float(0.03 * std::cos(M_PI * 4 * (t + 0.5) / 32) * std::cos(M_PI * 2 * (j + 0.5) / 16) *
                                      std::cos(M_PI * 3 * (i + 0.5) / 24));
    r.eta = r.clean;
    r.eta.at(9, 7, 11) = NAN;
    const fs::path dir = testing::TestRoot() / "small_record";
    fs::create_directories(dir);
    WriteEtaRecord(dir / "eta.nc", r.eta);
    VelocityOptions o;
    o.eta_file = dir / "eta.nc";
    o.out = dir / "estimate";
    o.depths = {-1};
    o.cutoff_hz = 0.1;
    o.figures = 0;
    o.overwrite = true;
    RunVelocity(o);
    NetcdfReader nc(o.out / "velocity.nc");
    const char* surf[3] = {"u_s", "v_s", "w_s"};
    const char* vol[3] = {"u", "v", "w"};
    for (int c = 0; c < 3; ++c) r.surface[c] = nc.ReadFloat(surf[c]), r.deep[c] = nc.ReadFloat(vol[c]);
    return r;
  }();
  return run;
}

// What a truth file holds (truth_band "" = none of the band attributes: a file of an earlier
// version, as are surface = eta = false).
struct TruthSpec {
  bool surface = true, eta = true, only_u_s = false;
  std::string truth_band = "resolved";
  double k_max = 0, f_max = 0;
};

// A truth velocity.nc from the small run: z = {0, -1}; z = 0 is 1.1 times the estimated surface
// velocities, z = -1 the estimate there; u_s, v_s, w_s the estimated surface velocities; eta 0.9
// times the input eta.
void WriteTruth(const fs::path& path, const SmallRun& run, const TruthSpec& spec) {
  const GridRecord& e = run.clean;
  const size_t cells = e.frame_size();
  fs::create_directories(path.parent_path());
  NetcdfWriter w(path);
  w.AddDimension("time", e.nt);
  w.AddDimension("z", 2);
  w.AddDimension("y", e.ny);
  w.AddDimension("x", e.nx);
  w.AddVariable("z", NcType::kDouble, {"z"});
  const char* surf[3] = {"u_s", "v_s", "w_s"};
  const char* vol[3] = {"u", "v", "w"};
  for (int c = 0; c < 3; ++c) {
    w.AddVariable(vol[c], NcType::kFloat, {"time", "z", "y", "x"});
    if (spec.surface && (c == 0 || !spec.only_u_s)) w.AddVariable(surf[c], NcType::kFloat, {"time", "y", "x"});
  }
  if (spec.eta) w.AddVariable("eta", NcType::kFloat, {"time", "y", "x"});
  if (!spec.truth_band.empty()) {
    w.SetAttribute("", "truth_band", spec.truth_band);
    w.SetAttribute("", "band_k_max_rad_m", spec.k_max);
    w.SetAttribute("", "band_f_max_hz", spec.f_max);
    w.SetAttribute("", "band_fraction", 0.8);
    w.SetAttribute("", "unresolved_eta_variance_fraction", 0.01);
    w.SetAttribute("", "unresolved_velocity_variance_fraction", 0.05);
    w.SetAttribute("", "theory", "second order");
  }
  w.EndDefine();
  w.Write("z", std::vector<double>{0, -1});
  for (int c = 0; c < 3; ++c) {
    std::vector<float> v(size_t(e.nt) * 2 * cells);
    for (int t = 0; t < e.nt; ++t)
      for (size_t q = 0; q < cells; ++q) {
        v[(size_t(t) * 2) * cells + q] = 1.1f * run.surface[c][size_t(t) * cells + q];
        v[(size_t(t) * 2 + 1) * cells + q] = run.deep[c][size_t(t) * cells + q];
      }
    w.Write(vol[c], v);
    if (spec.surface && (c == 0 || !spec.only_u_s)) w.Write(surf[c], run.surface[c]);
  }
  if (spec.eta) {
    std::vector<float> v = e.data;
    for (float& x : v) x *= 0.9f;
    w.Write("eta", v);
  }
  w.Close();
}

// The metrics of a run of the small record against a truth written from `spec`.
nlohmann::json MetricsAgainst(const TruthSpec& spec, const std::string& name, bool anti_alias = true) {
  const SmallRun& run = SmallRecord();
  const fs::path dir = testing::TestDir();
  WriteTruth(dir / name / "velocity.nc", run, spec);
  VelocityOptions o;
  o.eta_file = testing::TestRoot() / "small_record" / "eta.nc";
  o.out = dir / (name + "_out");
  o.depths = {-1};
  o.cutoff_hz = 0.1;
  o.figures = 0;
  o.anti_alias = anti_alias;
  o.truth = dir / name;
  return RunVelocity(o)["metrics"];
}

// With u_s in the truth the surface level compares the surface velocities with it (here equal:
// 0) and the truth's z = 0 level becomes "z=0" (1.1 times them: relative RMSE 0.1 / 1.1); eta
// is compared with the truth's eta (0.9 times the input, which the anti-alias filter keeps to
// float precision, the one missing cell left out and its filled value's spread through the
// filter < 1e-4 of eta's rms: 0.1 / 0.9 to 1e-3); the truth's band attributes are copied, and a
// band within 1% of this run's is no mismatch.
TEST(Velocity, SurfaceMetricsUseTheTruthAtTheFreeSurface) {
  const ResolvedBand band = ResolvedBandOf(0.5, 0.5, 0.25);
  TruthSpec spec;
  spec.k_max = 1.005 * band.k_max, spec.f_max = 0.995 * band.f_max_hz();
  const nlohmann::json m = MetricsAgainst(spec, "new_truth");
  const nlohmann::json& lv = m["levels"];
  ASSERT_TRUE(lv.contains("surface") && lv.contains("z=0") && lv.contains("z=-1")) << m.dump(1);
  for (const char* c : {"u", "v", "w"}) {
    EXPECT_LT(lv["surface"][c]["all"].get<double>(), 1e-6) << c;
    EXPECT_NEAR(lv["z=0"][c]["all"].get<double>(), 0.1 / 1.1, 1e-5) << c;
    EXPECT_LT(lv["z=-1"][c]["all"].get<double>(), 1e-6) << c;
  }
  ASSERT_TRUE(m.contains("eta"));
  EXPECT_NEAR(m["eta"]["all"].get<double>(), 0.1 / 0.9, 1e-3);
  EXPECT_EQ(m["truth_band"], "resolved");
  EXPECT_EQ(m["theory"], "second order");
  EXPECT_DOUBLE_EQ(m["band_k_max_rad_m"].get<double>(), spec.k_max);
  EXPECT_DOUBLE_EQ(m["band_f_max_hz"].get<double>(), spec.f_max);
  EXPECT_DOUBLE_EQ(m["unresolved_eta_variance_fraction"].get<double>(), 0.01);
  EXPECT_DOUBLE_EQ(m["unresolved_velocity_variance_fraction"].get<double>(), 0.05);
  EXPECT_FALSE(m["band_mismatch"].get<bool>());
}

// A truth file without u_s, eta or band attributes (as written by earlier versions of whvs synth): the surface level is
// against its z = 0 level (0.1 / 1.1), and there is no z=0 level, no eta metric.
TEST(Velocity, TruthWithoutSurfaceFieldsIsComparedAtZ0) {
  TruthSpec spec;
  spec.surface = spec.eta = false;
  spec.truth_band = "";
  const nlohmann::json m = MetricsAgainst(spec, "old_truth");
  const nlohmann::json& lv = m["levels"];
  ASSERT_TRUE(lv.contains("surface") && lv.contains("z=-1")) << m.dump(1);
  EXPECT_FALSE(lv.contains("z=0"));
  for (const char* c : {"u", "v", "w"}) {
    EXPECT_NEAR(lv["surface"][c]["all"].get<double>(), 0.1 / 1.1, 1e-5) << c;
    EXPECT_LT(lv["z=-1"][c]["all"].get<double>(), 1e-6) << c;
  }
  EXPECT_FALSE(m.contains("eta"));
  EXPECT_FALSE(m.contains("truth_band"));
  EXPECT_FALSE(m["band_mismatch"].get<bool>());
}

// A band-limited truth whose band is 5% off this run's, or any band-limited truth against a run
// without the anti-alias filter, is a mismatch; a full-spectrum truth is not; a truth with
// only some of u_s, v_s, w_s is an error naming the file.
TEST(Velocity, TruthBandMismatchIsRecorded) {
  const ResolvedBand band = ResolvedBandOf(0.5, 0.5, 0.25);
  TruthSpec spec;
  spec.k_max = 1.05 * band.k_max, spec.f_max = band.f_max_hz();
  EXPECT_TRUE(MetricsAgainst(spec, "k_off")["band_mismatch"].get<bool>());
  spec.k_max = band.k_max, spec.f_max = 1.05 * band.f_max_hz();
  EXPECT_TRUE(MetricsAgainst(spec, "f_off")["band_mismatch"].get<bool>());
  spec.f_max = band.f_max_hz();
  EXPECT_TRUE(MetricsAgainst(spec, "no_filter", /*anti_alias=*/false)["band_mismatch"].get<bool>());
  spec.truth_band = "full";
  EXPECT_FALSE(MetricsAgainst(spec, "full", /*anti_alias=*/false)["band_mismatch"].get<bool>());
  spec.only_u_s = true;
  testing::ExpectError([&] { MetricsAgainst(spec, "partial"); }, {"velocity.nc", "only some of u_s, v_s, w_s"});
}

}  // namespace
}  // namespace whvs
