// 3D wavenumber-frequency spectrum: normalization (integral = variance), plane-wave
// frequency / amplitude / direction for both signs of propagation, gaps, the automatic box.
#include "whvs/waves/spectrum3d.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "whvs/core/error.h"
#include "whvs/waves/psd.h"
#include "whvs/waves/wave_parameters.h"

namespace whvs {
namespace {

constexpr double kPi = 3.14159265358979323846;

EtaVolume EmptyVolume(int nt, int ny, int nx, double dt, double dx) {
  EtaVolume v;
  v.source = "test.nc";
  v.nt = nt, v.ny = ny, v.nx = nx, v.dt = dt, v.dx = v.dy = dx;
  for (int i = 0; i < nt; ++i) v.t.push_back(i * dt);
  for (int i = 0; i < ny; ++i) v.y.push_back(-10 + i * dx);
  for (int i = 0; i < nx; ++i) v.x.push_back(5 + i * dx);
  v.eta.assign(size_t(nt) * ny * nx, 0.f);
  return v;
}

// eta = a cos(kx x + ky y - w t + phase) with deep-water w = sqrt(g |k|) (on the shell).
void AddPlaneWave(EtaVolume* v, double a, double kx, double ky, double phase = 0.4) {
  const double w = std::sqrt(9.81 * std::hypot(kx, ky));
  for (int it = 0; it < v->nt; ++it)
    for (int iy = 0; iy < v->ny; ++iy)
      for (int ix = 0; ix < v->nx; ++ix)
        v->eta[(size_t(it) * v->ny + iy) * v->nx + ix] +=
            float(a * std::cos(kx * v->x[ix] + ky * v->y[iy] - w * v->t[it] + phase));
}

double AngleDiff(double a, double b) { return std::remainder(a - b, 2 * kPi); }

// A 64 x 64 grid at 0.5 m (box 32 m: dk = 0.196 rad/m), 256 frames at 4 Hz (df = 1/64 Hz).
// The wavenumber (8 dk, 0) = 1.571 rad/m has f = 0.624 Hz (off the f grid: the Hann window
// spreads it over ~4 f bins, which the shell covers).
TEST(Spectrum3d, PlaneWaveDirectionAmplitudeFrequency) {
  const double dk = 2 * kPi / 32.0, a = 0.3;
  struct Case { int mx, my; double theta; };
  // +X, -X, +Y, -Y and an oblique wave at atan2(3, 6) = 26.57 degrees and its opposite.
  for (const Case& c : {Case{8, 0, 0.0}, Case{-8, 0, kPi}, Case{0, 8, kPi / 2}, Case{0, -8, 1.5 * kPi},
                        Case{6, 3, std::atan2(3.0, 6.0)}, Case{-6, -3, kPi + std::atan2(3.0, 6.0)}}) {
    EtaVolume v = EmptyVolume(256, 64, 64, 0.25, 0.5);
    AddPlaneWave(&v, a, c.mx * dk, c.my * dk);
    Spectrum3dOptions o;
    const Spectrum3d s = WavenumberFrequencySpectrum(v, o);
    SCOPED_TRACE(::testing::Message() << "k index (" << c.mx << ", " << c.my << ")");
    // Integral = variance a^2/2 (the taper's correction; the spatial part is on-grid, the
    // time part leaves a cross term < 0.1%).
    EXPECT_NEAR(s.total, a * a / 2, 0.01 * a * a / 2);
    EXPECT_NEAR(s.total, s.variance, 0.01 * s.variance);
    // All of it on the dispersion shell.
    double shell = 0;
    for (double e : s.S_f_shell) shell += e * s.df;
    EXPECT_GT(shell, 0.99 * s.total);
    // Frequency: energy-weighted mean frequency of the shell = the wave's frequency.
    double fm = 0;
    for (size_t j = 0; j < s.f.size(); ++j) fm += s.f[j] * s.S_f_shell[j] * s.df;
    const double f0 = std::sqrt(9.81 * std::hypot(c.mx, c.my) * dk) / (2 * kPi);
    EXPECT_NEAR(fm / shell, f0, 0.02 * s.df);
    const DirectionalStats d = ComputeDirectionalStats(s, 0, 10);
    EXPECT_NEAR(AngleDiff(d.mean_direction, c.theta), 0, 0.5 * kPi / 180) << d.mean_direction;
    EXPECT_NEAR(AngleDiff(d.peak_direction, c.theta), 0, 2.5 * kPi / 180) << d.peak_direction;
    // A plane wave has (almost) no directional spread: only the taper's angular leakage,
    // ~ dk / (2 k) = 1/16 rad here.
    EXPECT_LT(d.spread, 0.1);
  }
}

// The axis cases are symmetric about the axis, so their mean direction is exact.
TEST(Spectrum3d, AxisDirectionsExact) {
  const double dk = 2 * kPi / 32.0;
  EtaVolume v = EmptyVolume(128, 64, 64, 0.25, 0.5);
  AddPlaneWave(&v, 0.2, 10 * dk, 0);
  const DirectionalStats east = ComputeDirectionalStats(WavenumberFrequencySpectrum(v), 0, 10);
  EXPECT_NEAR(AngleDiff(east.mean_direction, 0), 0, 1e-6);
  v = EmptyVolume(128, 64, 64, 0.25, 0.5);
  AddPlaneWave(&v, 0.2, -10 * dk, 0);
  const DirectionalStats west = ComputeDirectionalStats(WavenumberFrequencySpectrum(v), 0, 10);
  EXPECT_NEAR(AngleDiff(west.mean_direction, kPi), 0, 1e-6);
}

// Parseval for a random field with 10% gaps and a non-zero mean: the integral of S equals
// the variance of the data within 1% (white noise: the taper-weighted and plain variances
// differ by sampling noise ~ sqrt(2/N_eff) ~ 0.2% for N = 2^18 samples).
TEST(Spectrum3d, RandomFieldWithGapsIntegratesToVariance) {
  EtaVolume v = EmptyVolume(64, 64, 64, 0.5, 0.25);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(0.3, 0.1);
  std::uniform_real_distribution<double> u(0, 1);
  for (float& e : v.eta) e = u(rng) < 0.1 ? NAN : float(n(rng));
  Spectrum3dOptions o;
  o.min_valid_fraction = 0.5;  // every node has ~90% data: the box is the whole grid
  o.keep_kf_max_values = 1 << 20;
  const Spectrum3d s = WavenumberFrequencySpectrum(v, o);
  EXPECT_EQ(s.nx, 64);
  EXPECT_EQ(s.ny, 64);
  EXPECT_NEAR(s.gap_fraction, 0.1, 0.01);
  EXPECT_NEAR(s.mean, 0.3, 0.001);
  EXPECT_NEAR(s.variance, 0.01, 0.0002);
  EXPECT_NEAR(s.total, s.variance, 0.01 * s.variance);
  // The kept S(kx, ky, f) integrates to the same total.
  double kept = 0;
  for (float p : s.S_kf) kept += p * s.dkx * s.dky * s.df;
  EXPECT_NEAR(kept, s.total, 1e-4 * s.total);
  // White: the level is flat, variance / (k area * fs/2) (m^2 / ((rad/m)^2 Hz)).
  const double level = s.variance / ((2 * kPi / 0.25) * (2 * kPi / 0.25) * 1.0);
  double mid = 0;
  int cnt = 0;
  for (int jf = 8; jf < 24; ++jf)
    for (size_t i = 0; i < size_t(64) * 64; ++i) mid += s.S_kf[size_t(jf) * 64 * 64 + i], ++cnt;
  EXPECT_NEAR(mid / cnt, level, 0.02 * level);
}

TEST(Spectrum3d, LargestValidBoxInsideFootprint) {
  EtaVolume v = EmptyVolume(20, 30, 40, 0.25, 0.5);
  v.mask.assign(30 * 40, 0);
  // A trapezoid footprint: row iy covers ix in [10 - iy/3, 30 + iy/3).
  for (int iy = 0; iy < 30; ++iy)
    for (int ix = 10 - iy / 3; ix < 30 + iy / 3; ++ix) v.mask[iy * 40 + ix] = 1;
  const GridBox b = LargestValidBox(v, 0.9);
  for (int iy = b.iy0; iy < b.iy1; ++iy)
    for (int ix = b.ix0; ix < b.ix1; ++ix) ASSERT_TRUE(v.inside(iy, ix)) << ix << "," << iy;
  // Best rectangle by brute force over all (iy0, iy1): width at rows iy0..iy1-1 is that of iy0.
  long best = 0;
  for (int y0 = 0; y0 < 30; ++y0) best = std::max(best, long(30 - y0) * (20 + 2 * (y0 / 3)));
  EXPECT_EQ(long(b.nx()) * b.ny(), best);
  // Nodes that lack data in more than 10% of the frames are excluded too.
  for (int it = 0; it < 20; it += 2) v.eta[(size_t(it) * 30 + 29) * 40 + 20] = NAN;
  const GridBox c = LargestValidBox(v, 0.9);
  EXPECT_FALSE(c.iy1 == 30 && c.ix0 <= 20 && c.ix1 > 20);
}

TEST(Spectrum3d, RejectsTooSmall) {
  EtaVolume v = EmptyVolume(32, 6, 40, 0.25, 0.5);
  EXPECT_THROW(WavenumberFrequencySpectrum(v), Error);
  v = EmptyVolume(8, 16, 16, 0.25, 0.5);
  EXPECT_THROW(WavenumberFrequencySpectrum(v), Error);
}

TEST(Dispersion, DeepAndFinite) {
  EXPECT_NEAR(WavenumberFromOmega(2 * kPi * 0.35, 0), std::pow(2 * kPi * 0.35, 2) / 9.81, 1e-12);
  // Finite depth: w^2 = g k tanh(k h) holds at the returned k.
  const double w = 2 * kPi * 0.2, h = 5, k = WavenumberFromOmega(w, h);
  EXPECT_NEAR(9.81 * k * std::tanh(k * h), w * w, 1e-10);
  // Group velocity: half the phase speed in deep water, -> sqrt(g h) in shallow water.
  EXPECT_NEAR(GroupVelocityAt(1.0, 0), 0.5 * std::sqrt(9.81), 1e-12);
  EXPECT_NEAR(GroupVelocityAt(1e-4, 10), std::sqrt(9.81 * 10), 1e-3);
  EXPECT_NEAR(CosineSpreadSigma(1), 1.0, 1e-12);
}

}  // namespace
}  // namespace whvs
