// Tests of the quality report without ground truth (RunQualityReport, AssessQuality):
// known answers for the temporal noise of a linear wave plus white noise, the dispersion share
// of a linear sea and of pure noise, the footprint and std(eta) statistics of a hand-made run,
// and bad input named with its file, nothing written.
#include "whvs/pipeline/quality_report.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "whvs/core/error.h"
#include "whvs/core/test_support.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"

namespace whvs {
namespace {

namespace fs = std::filesystem;
using whvs::testing::ExpectError;
using whvs::testing::TestDir;

constexpr double kPi = 3.14159265358979323846;
constexpr double kG = 9.81;

// An empty record of nt frames at dt on an n x n grid of spacing dx (all frames reconstructed).
QualityInput Record(int nt, double dt, int n, double dx) {
  QualityInput in;
  in.source = "record";
  in.nt = nt, in.ny = n, in.nx = n;
  for (int it = 0; it < nt; ++it) in.t.push_back(it * dt);
  for (int i = 0; i < n; ++i) in.x.push_back(10 + i * dx), in.y.push_back(-5 + i * dx);
  in.eta.assign(size_t(nt) * n * n, 0.f);
  in.status.assign(nt, 1);
  return in;
}

// Adds a cos(kx x + ky y - w t + phase) to the record.
void AddWave(QualityInput& in, double a, double kx, double ky, double w, double phase) {
  for (int it = 0; it < in.nt; ++it)
    for (int iy = 0; iy < in.ny; ++iy)
      for (int ix = 0; ix < in.nx; ++ix)
        in.eta[(size_t(it) * in.ny + iy) * in.nx + ix] +=
            float(a * std::cos(kx * in.x[ix] + ky * in.y[iy] - w * in.t[it] + phase));
}

void AddNoise(QualityInput& in, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0, sigma);
  for (float& e : in.eta) e += float(normal(rng));
}

// A wave of amplitude a with w dt = x plus white noise sigma: the temporal noise is
// sqrt(sigma^2 + (a^2 / 2) (1 - cos x)^2 / 1.5) and the wave-corrected one
// sqrt(sigma^2 + (a^2 / 2) (16 (1 - cos x)^2 - (1 - cos 2x)^2) / 22.5) (quality_report.h), over
// a grid holding two whole wavelengths (so the mean of cos^2 over the cells is 1/2).
// Tolerance 2%: each frame has 48^2 cells, so its variance estimate has a relative standard
// deviation of sqrt(2 / 2304) = 3% (1.5% in sigma), and the median over 36 frames brings
// that to about 0.3%; 2% is several times that, and much less than the wave bias that the
// uncorrected estimate shows at w dt = 0.3 (+19%).
struct NoiseCase {
  double omega_dt;
};
class TemporalNoise : public ::testing::TestWithParam<NoiseCase> {};

TEST_P(TemporalNoise, LinearWavePlusWhiteNoiseGivesTheKnownEstimates) {
  const double sigma = 0.02, a = 0.5, dt = 0.25, x = GetParam().omega_dt;
  QualityInput in = Record(40, dt, 48, 0.5);
  AddWave(in, a, 2 * kPi / 12.0, 0, x / dt, 0.3);  // 24 m of grid = two 12 m wavelengths
  AddNoise(in, sigma, 5);
  const nlohmann::json q = AssessQuality(in, QualityReportOptions());
  const nlohmann::json& r = q["record"];
  const double c1 = 1 - std::cos(x), c2 = 1 - std::cos(2 * x);
  const double plain = std::sqrt(sigma * sigma + a * a / 2 * c1 * c1 / 1.5);
  const double corrected = std::sqrt(sigma * sigma + a * a / 2 * (16 * c1 * c1 - c2 * c2) / 22.5);
  EXPECT_NEAR(r["temporal_noise_median_m"].get<double>(), plain, 0.02 * plain);
  EXPECT_NEAR(r["temporal_residual_rms_median_m"].get<double>(), plain * std::sqrt(1.5), 0.02 * plain);
  EXPECT_NEAR(r["temporal_noise_wave_corrected_median_m"].get<double>(), corrected, 0.02 * corrected);
  if (x <= 0.1) EXPECT_NEAR(r["temporal_noise_median_m"].get<double>(), sigma, 0.02 * sigma);
  if (x <= 0.3) EXPECT_NEAR(r["temporal_noise_wave_corrected_median_m"].get<double>(), sigma, 0.02 * sigma);
  // The frame ends have no neighbours on one side; the temporal statistics skip them.
  EXPECT_TRUE(q["frames"][0]["temporal_noise_m"].is_null());
  EXPECT_TRUE(q["frames"][1]["temporal_noise_wave_corrected_m"].is_null());
  EXPECT_TRUE(q["frames"][1]["temporal_noise_m"].is_number());
  EXPECT_EQ(q["frames"][20]["temporal_cells"], 48 * 48);
  EXPECT_TRUE(r["dispersion"]["computed"] == false);
  EXPECT_NE(r["dispersion"]["reason"].get<std::string>().find("record 10.0 s (40 frames) < 60 s"), std::string::npos);
  EXPECT_NEAR(r["frame_spacing_s"].get<double>(), dt, 1e-12);
}

INSTANTIATE_TEST_SUITE_P(OmegaDt, TemporalNoise, ::testing::Values(NoiseCase{0.1}, NoiseCase{0.3}, NoiseCase{0.6}));

TEST(QualityReport, UnevenlySpacedNeighboursAreSkipped) {
  QualityInput in = Record(6, 0.25, 16, 0.5);
  AddNoise(in, 0.01, 3);
  in.t[3] += 0.1;  // frames 2, 3, 4 are no longer centred
  const nlohmann::json q = AssessQuality(in, QualityReportOptions());
  for (int it : {2, 3, 4}) EXPECT_TRUE(q["frames"][it]["temporal_noise_m"].is_null()) << it;
  EXPECT_TRUE(q["frames"][1]["temporal_noise_m"].is_number());
}

// A linear sea: eight waves of 0.4 to 0.8 Hz in deep water, k = w^2 / g, in several
// directions, 64 s at 4 Hz on a 24 m grid: at least 90% of the energy is on the shell (what
// is off it is the Hann taper's leakage beyond two bins). White noise spreads its energy
// evenly over (k, f), so its share is about the shell's share of the volume (a few %).
TEST(QualityReport, DispersionShareOfALinearSeaIsHighAndOfNoiseLow) {
  const double dt = 0.25;
  QualityInput sea = Record(256, dt, 48, 0.5);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  for (int k = 0; k < 8; ++k) {
    const double f = 0.4 + 0.4 * k / 7.0, w = 2 * kPi * f, kk = w * w / kG, dir = 0.3 + 0.8 * u(rng);
    AddWave(sea, 0.1 + 0.1 * u(rng), kk * std::cos(dir), kk * std::sin(dir), w, 2 * kPi * u(rng));
  }
  const nlohmann::json qs = AssessQuality(sea, QualityReportOptions());
  const nlohmann::json& ds = qs["record"]["dispersion"];
  ASSERT_TRUE(ds["computed"].get<bool>()) << ds.dump();
  EXPECT_GE(ds["shell_energy_fraction"].get<double>(), 0.9) << ds.dump();
  EXPECT_GE(ds["fp_shell_hz"].get<double>(), 0.39);
  EXPECT_LE(ds["fp_shell_hz"].get<double>(), 0.81);
  EXPECT_NEAR(qs["record"]["omega_p_dt"].get<double>(), 2 * kPi * ds["fp_shell_hz"].get<double>() * dt, 1e-12);

  QualityInput noise = Record(256, dt, 48, 0.5);
  AddNoise(noise, 0.05, 11);
  const nlohmann::json qn = AssessQuality(noise, QualityReportOptions());
  const nlohmann::json& dn = qn["record"]["dispersion"];
  ASSERT_TRUE(dn["computed"].get<bool>()) << dn.dump();
  EXPECT_LE(dn["shell_energy_fraction"].get<double>(), 0.2) << dn.dump();

  sea.length_unit = "1";  // baseline units: the shell needs metres
  const nlohmann::json qb = AssessQuality(sea, QualityReportOptions());
  const nlohmann::json& db = qb["record"]["dispersion"];
  EXPECT_FALSE(db["computed"].get<bool>());
  EXPECT_NE(db["reason"].get<std::string>().find("baseline units"), std::string::npos);
}

// ---- a run folder on disk ----

constexpr int kN = 8, kT = 4;

// eta.nc of kT frames on a kN x kN grid: the left half has data in every frame but frame 3,
// which lacks its column 0; the right half only in frame 0. eta is a checkerboard of +-a with
// a = 0.1 m (0.2 m in frame 3); eta_std = 0.01 (frame + 1) m.
void WriteRun(const fs::path& run, bool with_std) {
  fs::create_directories(run);
  NetcdfWriter w(run / "eta.nc");
  w.AddDimension("time", 0);
  w.AddDimension("y", kN);
  w.AddDimension("x", kN);
  w.AddVariable("time", NcType::kDouble, {"time"});
  w.AddVariable("x", NcType::kDouble, {"x"});
  w.AddVariable("y", NcType::kDouble, {"y"});
  w.AddVariable("eta", NcType::kFloat, {"time", "y", "x"});
  w.SetAttribute("eta", "units", "m");
  w.AddVariable("status", NcType::kUByte, {"time"});
  if (with_std) w.AddVariable("eta_std", NcType::kFloat, {"time", "y", "x"});
  w.EndDefine();
  std::vector<double> t, x;
  for (int i = 0; i < kT; ++i) t.push_back(0.5 * i);
  for (int i = 0; i < kN; ++i) x.push_back(double(i));
  w.Write("time", t);
  w.Write("x", x);
  w.Write("y", x);
  std::vector<float> eta(kT * kN * kN, NAN), sd(kT * kN * kN);
  for (int it = 0; it < kT; ++it)
    for (int iy = 0; iy < kN; ++iy)
      for (int ix = 0; ix < kN; ++ix) {
        const size_t c = (size_t(it) * kN + iy) * kN + ix;
        sd[c] = 0.01f * float(it + 1);
        if ((ix < kN / 2 && !(it == 3 && ix == 0)) || it == 0)
          eta[c] = ((ix + iy) % 2 ? 1.f : -1.f) * (it == 3 ? 0.2f : 0.1f);
      }
  w.Write("eta", eta);
  w.Write("status", std::vector<uint8_t>(kT, 1));
  if (with_std) w.Write("eta_std", sd);
  w.Close();
  nlohmann::json frames = nlohmann::json::array();
  for (int it = 0; it < kT; ++it) {
    nlohmann::json f = {{"index", it}, {"time", 0.5 * it}};
    if (with_std) f["photometric"] = {{"zncc_median", 0.8 + 0.05 * it}, {"zncc_low_fraction", 0.1}};
    if (with_std && it % 2 == 0)  // the left-right check on every 2nd frame
      f["left_right"] = {{"median_abs_px", 0.2 + 0.4 * it}, {"consistent_fraction", 0.9 - 0.1 * it}};
    else
      f["left_right"] = nullptr;
    frames.push_back(f);
  }
  WriteJson(run / "summary.json", {{"frames", frames}});
}

TEST(QualityReport, RunFolderGivesKnownFootprintStdPhotometryAndUncertainty) {
  const fs::path run = TestDir() / "run";
  WriteRun(run, true);
  QualityReportOptions o;
  o.run = run;
  const nlohmann::json q = RunQualityReport(o);
  ASSERT_TRUE(fs::exists(run / "quality.json"));
  EXPECT_EQ(ReadJson(run / "quality.json"), q);
  const nlohmann::json& r = q["record"];
  EXPECT_EQ(r["footprint_cells"], kN * kN / 2);  // the right half has data in 1 of 4 frames only
  EXPECT_NEAR(q["frames"][0]["footprint_coverage"].get<double>(), 1.0, 1e-12);
  EXPECT_NEAR(q["frames"][3]["footprint_coverage"].get<double>(), 24.0 / 32.0, 1e-12);
  EXPECT_EQ(q["frames"][0]["valid_cells"], kN * kN);
  EXPECT_NEAR(q["frames"][1]["std_m"].get<double>(), 0.1, 1e-6);
  EXPECT_NEAR(q["frames"][3]["std_m"].get<double>(), 0.2, 1e-6);
  EXPECT_NEAR(r["std_median_m"].get<double>(), 0.1, 1e-6);
  EXPECT_EQ(r["std_flagged_frames"], nlohmann::json::array({3}));
  EXPECT_NEAR(q["frames"][2]["uncertainty_median_m"].get<double>(), 0.03, 1e-6);
  EXPECT_NEAR(r["uncertainty_median_m"].get<double>(), 0.025, 1e-6);
  EXPECT_NEAR(q["frames"][2]["photometric"]["zncc_median"].get<double>(), 0.9, 1e-12);
  EXPECT_NEAR(r["photometric"]["zncc_median"].get<double>(), 0.875, 1e-12);
  EXPECT_EQ(r["photometric"]["frames"], kT);
  EXPECT_TRUE(q["frames"][1]["left_right"].is_null());
  EXPECT_NEAR(q["frames"][2]["left_right"]["median_abs_px"].get<double>(), 1.0, 1e-12);
  EXPECT_EQ(r["left_right"]["frames"], 2);  // frames 0 and 2: the medians are the means of two values
  EXPECT_NEAR(r["left_right"]["median_abs_px"].get<double>(), 0.6, 1e-12);
  EXPECT_NEAR(r["left_right"]["consistent_fraction"].get<double>(), 0.8, 1e-12);
  // Frame 1: r = 0.1 - (0.1 + 0.1) / 2 = 0 on the left half (the checkerboard does not move).
  EXPECT_NEAR(q["frames"][1]["temporal_noise_m"].get<double>(), 0.0, 1e-7);
  EXPECT_EQ(q["frames"][1]["temporal_cells"], 32);
  const std::string text = FormatQualityReport(q);
  EXPECT_NE(text.find("not computed: record 2.0 s (4 frames) < 60 s"), std::string::npos) << text;
  EXPECT_NE(text.find("left-right check     median |d_l - d_r| 0.600 px, within 1 px 80.0%"), std::string::npos) << text;
}

TEST(QualityReport, WithoutPhotometryOrEtaStdThoseAreNull) {
  const fs::path run = TestDir() / "run";
  WriteRun(run, false);
  QualityReportOptions o;
  o.run = run;
  const nlohmann::json q = RunQualityReport(o);
  EXPECT_TRUE(q["record"]["photometric"].is_null());
  EXPECT_TRUE(q["record"]["uncertainty_median_m"].is_null());
  EXPECT_TRUE(q["frames"][0]["photometric"].is_null());
  EXPECT_TRUE(q["record"]["left_right"].is_null());
  EXPECT_NE(FormatQualityReport(q).find("left-right check     n/a"), std::string::npos);
  EXPECT_TRUE(q["frames"][0]["uncertainty_median_m"].is_null());
}

TEST(QualityReport, BadInputIsNamedAndNothingIsWritten) {
  const fs::path dir = TestDir();
  QualityReportOptions o;
  o.run = dir / "run";
  fs::create_directories(o.run);
  ExpectError([&] { RunQualityReport(o); }, {(o.run / "eta.nc").string(), "not found"});
  WriteRun(o.run, true);
  fs::remove(o.run / "summary.json");
  ExpectError([&] { RunQualityReport(o); }, {(o.run / "summary.json").string(), "not found"});
  WriteRun(o.run, true);
  whvs::testing::WriteBytes(o.run / "eta.nc", whvs::testing::ReadBytes(o.run / "eta.nc").substr(0, 200));
  ExpectError([&] { RunQualityReport(o); }, {(o.run / "eta.nc").string()});
  WriteRun(o.run, true);
  o.require_dispersion = true;
  ExpectError([&] { RunQualityReport(o); }, {"--require-dispersion", "record 2.0 s (4 frames) < 60 s", "64 frames"});
  EXPECT_FALSE(fs::exists(o.run / "quality.json"));
  o.require_dispersion = false;
  o.footprint_fraction = 0;
  ExpectError([&] { RunQualityReport(o); }, {"footprint_fraction"});
  EXPECT_FALSE(fs::exists(o.run / "quality.json"));
}

}  // namespace
}  // namespace whvs
