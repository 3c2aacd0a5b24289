// `whvs spectrum` driver: outputs and numbers on a plane-wave record written as a NetCDF
// file like `whvs synth`'s gt/eta.nc, the comparison mode, and the bad-input errors (each
// names the file / field, and nothing is written).
#include "whvs/pipeline/spectrum.h"

#include <gtest/gtest.h>

#include <cmath>

#include "whvs/core/test_support.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"

namespace whvs {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;

struct Record {
  int nt = 512, ny = 32, nx = 48;
  double fs = 4, dx = 0.5;
  double a = 0.25;
  int mx = 6;           // wavenumber index along X: k = mx 2 pi / (nx dx); sign = direction
  bool mask_corner = true;
  bool eta_var = true;
  bool all_nan = false;
};

// eta = a cos(k x - w t) with deep-water w(k): a wave travelling along +X (mx > 0) or -X.
void WriteRecord(const fs::path& path, const Record& r) {
  NetcdfWriter w(path);
  w.AddDimension("time", 0);
  w.AddDimension("y", r.ny);
  w.AddDimension("x", r.nx);
  w.AddVariable("time", NcType::kDouble, {"time"});
  w.AddVariable("x", NcType::kDouble, {"x"});
  w.AddVariable("y", NcType::kDouble, {"y"});
  w.AddVariable(r.eta_var ? "eta" : "elevation", NcType::kFloat, {"time", "y", "x"});
  w.AddVariable("valid", NcType::kUByte, {"y", "x"});
  w.SetAttribute("", "fps", r.fs);
  w.EndDefine();
  std::vector<double> t(r.nt), x(r.nx), y(r.ny);
  for (int i = 0; i < r.nt; ++i) t[i] = i / r.fs;
  for (int i = 0; i < r.nx; ++i) x[i] = 10 + i * r.dx;
  for (int i = 0; i < r.ny; ++i) y[i] = -8 + i * r.dx;
  std::vector<uint8_t> valid(size_t(r.ny) * r.nx, 1);
  if (r.mask_corner) valid[0] = 0;  // (x, y) = (10, -8) is outside the footprint
  const double k = r.mx * 2 * kPi / (r.nx * r.dx), w0 = std::sqrt(9.81 * std::abs(k));
  std::vector<float> eta(size_t(r.nt) * r.ny * r.nx);
  for (int it = 0; it < r.nt; ++it)
    for (int iy = 0; iy < r.ny; ++iy)
      for (int ix = 0; ix < r.nx; ++ix)
        eta[(size_t(it) * r.ny + iy) * r.nx + ix] =
            r.all_nan ? NAN : float(r.a * std::cos(k * x[ix] - w0 * t[it] + 0.3));
  w.Write("time", t);
  w.Write("x", x);
  w.Write("y", y);
  w.Write(r.eta_var ? "eta" : "elevation", eta);
  w.Write("valid", valid);
  w.Close();
}

double F0(const Record& r) { return std::sqrt(9.81 * std::abs(r.mx) * 2 * kPi / (r.nx * r.dx)) / (2 * kPi); }

TEST(RunSpectrum, PlaneWaveOutputsAndNumbers) {
  const fs::path dir = testing::TestDir();
  for (int sign : {+1, -1}) {
    Record r;
    r.mx = 6 * sign;
    WriteRecord(dir / "eta.nc", r);
    SpectrumOptions o;
    o.eta = dir / "eta.nc";
    o.out = dir / ("out" + std::to_string(sign));
    o.segment = 128;
    const nlohmann::json j = RunSpectrum(o);
    for (const char* f : {"spectrum.json", "psd.csv", "spectrum.nc", "psd.png", "series.png", "directional.png"})
      EXPECT_TRUE(fs::exists(o.out / f)) << f;
    EXPECT_FALSE(fs::exists(dir / ("out" + std::to_string(sign) + ".partial")));
    // Amplitude: Hm0 = 4 sqrt(a^2 / 2) (Parseval of the Welch estimate, within 1%).
    EXPECT_NEAR(j["parameters"]["hm0_m"].get<double>(), 4 * r.a / std::sqrt(2.0), 0.01 * 4 * r.a / std::sqrt(2.0));
    // Frequency: the Hann-corrected parabolic peak is exact to ~1e-3 bins for a tone.
    const double df = r.fs / o.segment;
    EXPECT_NEAR(j["parameters"]["fp_hz"].get<double>(), F0(r), 0.01 * df);
    // Direction: +X -> 0 degrees, -X -> 180 degrees.
    const double dir_deg = j["spectrum_3d"]["all_frequencies"]["mean_direction_deg"];
    EXPECT_NEAR(std::remainder(dir_deg - (sign > 0 ? 0.0 : 180.0), 360.0), 0, 0.5);
    EXPECT_NEAR(j["spectrum_3d"]["integral_m2"].get<double>(), r.a * r.a / 2, 0.01 * r.a * r.a / 2);
    EXPECT_EQ(j["welch"]["segments"].get<int>(), (r.nt - 128) / 64 + 1);
    EXPECT_EQ(ReadGrayImage(o.out / "psd.png").cols, 960);
  }
}

// A record 1.2x the reference: Hs error +20%, fp error 0, R^2 of the PSD amplitudes
// 1 - sum((1.44 - 1) S)^2 / sum (S - mean S)^2 < 1, a non-zero S(theta, f) residual.
TEST(RunSpectrum, ComparisonWithReference) {
  const fs::path dir = testing::TestDir();
  Record r;
  WriteRecord(dir / "ref.nc", r);
  r.a *= 1.2;
  WriteRecord(dir / "eta.nc", r);
  SpectrumOptions o;
  o.eta = dir / "eta.nc";
  o.reference = dir / "ref.nc";
  o.out = dir / "out";
  o.segment = 128;
  const nlohmann::json j = RunSpectrum(o);
  const auto& c = j["comparison"];
  EXPECT_NEAR(c["hs_error_pct"].get<double>(), 20.0, 0.01);
  EXPECT_NEAR(c["fp_error_hz"].get<double>(), 0.0, 1e-9);
  EXPECT_LT(c["psd"]["r2"].get<double>(), 1.0);
  EXPECT_NEAR(c["series"]["rmse_m"].get<double>(), 0.2 * 0.25 / std::sqrt(2.0), 1e-4);
  EXPECT_GT(c["directional"]["residual_max_abs_m2_per_hz_rad"].get<double>(), 0.0);
  // The residual's maximum is where the energy is: at the wave's direction and frequency.
  EXPECT_NEAR(c["directional"]["residual_max_at"]["theta_deg"].get<double>(), 0.0, 1e-9);
  EXPECT_NEAR(c["directional"]["residual_max_at"]["f_hz"].get<double>(), F0(r), 2.0 / (r.nt / r.fs));
  EXPECT_TRUE(fs::exists(o.out / "directional_residual.png"));
}

TEST(RunSpectrum, BadInputNamesTheProblemAndWritesNothing) {
  const fs::path dir = testing::TestDir();
  Record good;
  WriteRecord(dir / "eta.nc", good);
  Record noeta;
  noeta.eta_var = false;
  WriteRecord(dir / "noeta.nc", noeta);
  Record nan;
  nan.all_nan = true;
  WriteRecord(dir / "nan.nc", nan);
  auto run = [&](SpectrumOptions o) {
    o.out = dir / "out";
    RunSpectrum(o);
  };
  SpectrumOptions o;
  o.eta = dir / "missing.nc";
  testing::ExpectError([&] { run(o); }, {"missing.nc", "not found"});
  o.eta = dir / "noeta.nc";
  testing::ExpectError([&] { run(o); }, {"noeta.nc", "'eta'"});
  o.eta = dir / "eta.nc";
  o.segment = 1024;
  testing::ExpectError([&] { run(o); }, {"eta.nc", "512 frames", "segment"});
  o.segment = 128;
  o.has_point = true;
  o.point_x = 100, o.point_y = 0;
  testing::ExpectError([&] { run(o); }, {"--point", "outside the grid"});
  o.point_x = 10, o.point_y = -8;
  testing::ExpectError([&] { run(o); }, {"--point", "footprint"});
  o.has_point = false;
  o.eta = dir / "nan.nc";
  testing::ExpectError([&] { run(o); }, {"nan.nc", "no data"});
  EXPECT_FALSE(fs::exists(dir / "out"));
  EXPECT_FALSE(fs::exists(dir / "out.partial"));
  // An existing output folder needs --overwrite.
  fs::create_directories(dir / "out");
  o.eta = dir / "eta.nc";
  testing::ExpectError([&] { run(o); }, {"out", "--overwrite"});
  o.overwrite = true;
  o.out = dir / "out";
  // --overwrite replaces only a folder that WHVS wrote, never one of the user's.
  testing::ExpectError([&] { RunSpectrum(o); }, {"out", "not written by WHVS"});
  fs::remove_all(dir / "out");
  EXPECT_NO_THROW(RunSpectrum(o));
  EXPECT_NO_THROW(RunSpectrum(o));  // the second time over its own output
  EXPECT_TRUE(fs::exists(dir / "out" / "spectrum.json"));
}

}  // namespace
}  // namespace whvs
