#include "whvs/synth/sea_surface.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include "whvs/core/error.h"
#include "whvs/waves/psd.h"

namespace whvs {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDk0 = 2 * kPi / 400;  // wavenumber spacing of the default coarse cascade

// A small single cascade (400 m / 256, Nyquist 2.01 rad/m) for time-stepping tests.
CascadeOptions SmallCascade() { return {400.0, 256, 0.0, 1.1, 0.0}; }

SeaOptions PlaneSea(std::vector<PlaneWave> waves, std::vector<CascadeOptions> cascades = {},
                    double depth = 0) {
  SeaOptions o;
  o.plane_waves = std::move(waves);
  o.cascades = std::move(cascades);
  o.depth = depth;
  return o;
}

// Wavenumber of grid point (i, j) of a cascade, in the sea frame.
void GridK(const CascadeOptions& c, double i, double j, double* kx, double* ky) {
  const double dk = 2 * kPi / c.length;
  *kx = dk * (std::cos(c.rotation) * i - std::sin(c.rotation) * j);
  *ky = dk * (std::sin(c.rotation) * i + std::cos(c.rotation) * j);
}

std::string CheckMessage(const SeaOptions& o) {
  try {
    o.Check();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// Times of the up-crossings of a sampled series (linear interpolation).
std::vector<double> UpCrossings(const std::vector<double>& v, double dt) {
  std::vector<double> out;
  for (size_t i = 1; i < v.size(); ++i)
    if (v[i - 1] < 0 && v[i] >= 0) out.push_back((i - 1 + v[i - 1] / (v[i - 1] - v[i])) * dt);
  return out;
}

double MeanSpacing(const std::vector<double>& c) {
  return (c.back() - c.front()) / (c.size() - 1);
}

TEST(SeaOptions, CheckNamesTheField) {
  SeaOptions o;
  EXPECT_EQ(CheckMessage(o), "");
  o.spectrum.hs = -1;
  EXPECT_EQ(CheckMessage(o), "sea.hs: must be > 0 m, got -1");
  EXPECT_THROW(SeaSurface{o}, Error);
  o = {};
  o.spectrum.gamma = 0.9;
  EXPECT_NE(CheckMessage(o).find("sea.gamma"), std::string::npos);
  o = {};
  o.depth = NAN;
  EXPECT_NE(CheckMessage(o).find("sea.depth"), std::string::npos);
  o = {};
  o.roughness_b = -0.1;
  EXPECT_NE(CheckMessage(o).find("sea.roughness_b"), std::string::npos);
  o = {};
  o.tail_start_kp = 0.5;
  EXPECT_NE(CheckMessage(o).find("sea.tail_start_kp"), std::string::npos);
  o = {};
  o.k_cutoff = 500;  // beyond 0.55 Nyquist of the default 2.3 m / 512 cascade
  EXPECT_NE(CheckMessage(o).find("sea.cascades[2].k_max"), std::string::npos);
  o = {};
  o.cascades = {{400, 1000, 0, 4, 0}};
  EXPECT_NE(CheckMessage(o).find("sea.cascades[0].n"), std::string::npos);
  o.cascades = {{400, 1024, 0, 5, 0}};  // 0.55 * 8.04 = 4.42 rad/m
  EXPECT_NE(CheckMessage(o).find("sea.cascades[0].k_max"), std::string::npos);
  o.cascades = {{400, 1024, 0, 4, 0}, {29.2, 1024, 3, 54, 0.6}};
  EXPECT_NE(CheckMessage(o).find("sea.cascades[1].k_min"), std::string::npos);
  o.cascades = {{-1, 1024, 0, 4, 0}};
  EXPECT_NE(CheckMessage(o).find("sea.cascades[0].length"), std::string::npos);
  o = PlaneSea({{0.1, 0.5 * kDk0 + 30 * kDk0, 0, 0}});  // half-way between grid points
  EXPECT_NE(CheckMessage(o).find("sea.plane_waves[0].k"), std::string::npos);
  o = PlaneSea({{0.1, 30.001 * kDk0, 0, 0}});  // within 1% of a grid point: snapped
  EXPECT_EQ(CheckMessage(o), "");
  o = PlaneSea({{0.1, 0, 0, 0}});
  EXPECT_NE(CheckMessage(o).find("sea.plane_waves[0].k"), std::string::npos);
}

TEST(SeaOptions, DefaultCascades) {
  const std::vector<CascadeOptions> d = SeaOptions{}.EffectiveCascades();
  ASSERT_EQ(d.size(), 3u);
  EXPECT_EQ(d[0].length, 400);
  EXPECT_EQ(d[0].n, 1024);
  EXPECT_EQ(d[1].k_min, 4);
  EXPECT_EQ(d[2].k_min, 54);
  EXPECT_EQ(d[2].k_max, 350);
  EXPECT_DOUBLE_EQ(d[1].rotation, 0.61);
  EXPECT_DOUBLE_EQ(d[2].rotation, 1.13);
  const std::vector<CascadeOptions> c = SeaOptions::DefaultCascades(30);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c[1].k_max, 30);
}

// A plane wave on the (default) coarse cascade: values and slopes are the analytic ones at
// arbitrary points (negative coordinates and far away included: periodic wrap), and the
// wavelength and amplitude follow. Catmull-Rom attenuates a wave with k dx = 0.18 by 3e-5.
TEST(PlaneWave, CoarseCascadeValuesWavelengthSlopes) {
  double kx, ky;
  GridK(SeaOptions::DefaultCascades(350)[0], 24, -18, &kx, &ky);
  const double a = 0.3, phase = 0.4, k = std::hypot(kx, ky);
  SeaSurface sea(PlaneSea({{a, kx, ky, phase}}));
  EXPECT_EQ(sea.ComponentCount(), 1u);
  EXPECT_NEAR(sea.DiscreteVariance(), a * a / 2, 1e-12);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> pos(-2000, 2000);
  double max_err = 0, max_slope_err = 0;
  for (int i = 0; i < 5000; ++i) {
    const double x = pos(rng), y = pos(rng);
    const double psi = kx * x + ky * y + phase;
    const SurfaceSample s = sea.Evaluate(x, y);
    max_err = std::max(max_err, std::abs(s.eta - a * std::cos(psi)));
    max_slope_err = std::max(max_slope_err, std::hypot(s.eta_x + a * kx * std::sin(psi),
                                                       s.eta_y + a * ky * std::sin(psi)));
  }
  EXPECT_LT(max_err, 0.005 * a);
  EXPECT_LT(max_slope_err, 0.005 * a * k);
  // Along the direction of travel from an arbitrary point.
  const double lambda = 2 * kPi / k, ds = lambda / 200;
  std::vector<double> line;
  double peak = 0;
  for (int i = 0; i < 2001; ++i) {
    const double s = i * ds;
    line.push_back(sea.Height(13.7 + s * kx / k, -4.1 + s * ky / k));
    peak = std::max(peak, line.back());
  }
  EXPECT_NEAR(MeanSpacing(UpCrossings(line, ds)), lambda, 1e-3 * lambda);
  EXPECT_NEAR(peak, a, 0.005 * a);
}

// Plane waves on the rotated fine cascades; bilinear interpolation attenuates by up to
// (k dx)^2 / 8 (0.3% on cascade 1, 1.9% on cascade 2 for these waves).
TEST(PlaneWave, FineRotatedCascades) {
  const std::vector<CascadeOptions> d = SeaOptions::DefaultCascades(350);
  const int ij[2][2] = {{25, -7}, {30, 11}};
  for (int c = 1; c <= 2; ++c) {
    double kx, ky;
    GridK(d[c], ij[c - 1][0], ij[c - 1][1], &kx, &ky);
    const double a = 0.01, phase = -1.2, k = std::hypot(kx, ky);
    ASSERT_GE(k, d[c].k_min);
    ASSERT_LT(k, d[c].k_max);
    SeaSurface sea(PlaneSea({{a, kx, ky, phase}}));
    const double kdx = k * d[c].length / d[c].n;
    const double tol = kdx * kdx / 8 + 1e-3;
    std::mt19937_64 rng(c);
    std::uniform_real_distribution<double> pos(-100, 100);
    double max_err = 0, max_slope_err = 0, max_coarse = 0;
    for (int i = 0; i < 5000; ++i) {
      const double x = pos(rng), y = pos(rng);
      const double psi = kx * x + ky * y + phase;
      const SurfaceSample s = sea.Evaluate(x, y);
      max_err = std::max(max_err, std::abs(s.eta - a * std::cos(psi)));
      max_slope_err = std::max(max_slope_err, std::hypot(s.eta_x + a * kx * std::sin(psi),
                                                         s.eta_y + a * ky * std::sin(psi)));
      max_coarse = std::max(max_coarse, std::abs(sea.EvaluateCoarse(x, y).eta));
      ASSERT_NEAR(sea.EvaluateCascade(c, x, y).eta, s.eta, 1e-7);
    }
    EXPECT_LT(max_err, tol * a) << "cascade " << c;
    EXPECT_LT(max_slope_err, tol * a * k) << "cascade " << c;
    EXPECT_EQ(max_coarse, 0.0);
    EXPECT_NEAR(sea.FineHeightBound(), a, 0.001 * a);
  }
}

// Period from the up-crossings of a point time series, and the direction of travel: the crest
// at the origin (phase 0) is a quarter wavelength further along +k a quarter period later.
TEST(PlaneWave, PeriodAndDirection) {
  struct Case {
    double i, j, depth;
  };
  for (const Case& cs : {Case{30, 0, 0}, Case{-30, 0, 0}, Case{0, 25, 0}, Case{-12, -21, 2.0}}) {
    double kx, ky;
    GridK(SmallCascade(), cs.i, cs.j, &kx, &ky);
    const double a = 0.2, k = std::hypot(kx, ky);
    SeaSurface sea(PlaneSea({{a, kx, ky, 0.0}}, {SmallCascade()}, cs.depth));
    const double omega = cs.depth > 0 ? std::sqrt(kGravity * k * std::tanh(k * cs.depth))
                                      : std::sqrt(kGravity * k);
    const double T = 2 * kPi / omega, dt = T / 40;
    std::vector<double> series;
    for (int i = 0; i <= 400; ++i) {
      sea.SetTime(i * dt);
      series.push_back(sea.Height(3.3, -7.9));
    }
    EXPECT_NEAR(MeanSpacing(UpCrossings(series, dt)), T, 1e-3 * T) << cs.i << "," << cs.j;
    const double q = 2 * kPi / k / 4;
    sea.SetTime(T / 4);
    EXPECT_NEAR(sea.Height(q * kx / k, q * ky / k), a, 0.005 * a) << cs.i << "," << cs.j;
    EXPECT_NEAR(sea.Height(-q * kx / k, -q * ky / k), -a, 0.005 * a) << cs.i << "," << cs.j;
    // d eta / dt = a w sin(psi) = -a w at the origin a quarter period after the crest.
    EXPECT_NEAR(sea.EvaluateDetaDt(0, 0), -a * omega, 0.005 * a * omega);
    EXPECT_NEAR(sea.time(), T / 4, 1e-12);
  }
}

// Linear velocity profiles of a plane wave: u = a w P(z) cos(psi) k^, w = a w Q(z) sin(psi)
// with P = Q = e^{kz} (deep) or P = cosh k(z+h) / sinh kh, Q = sinh k(z+h) / sinh kh.
TEST(Velocity, PlaneWaveProfiles) {
  for (double depth : {0.0, 6.0}) {
    double kx, ky;
    GridK(SmallCascade(), 12, -7, &kx, &ky);  // k dx = 0.34: Catmull-Rom error 6e-4
    const double a = 0.05, k = std::hypot(kx, ky), phase = 0.8;
    SeaSurface sea(PlaneSea({{a, kx, ky, phase}}, {SmallCascade()}, depth));
    const double omega = DispersionOmega(k, depth), t = 1.3;
    sea.SetTime(t);
    const std::vector<double> zs = {0.0, -0.5, -2.0, -5.0};
    sea.PrepareVelocities(zs);
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> pos(-300, 300);
    for (double z : zs) {
      const double P = depth > 0 ? std::cosh(k * (z + depth)) / std::sinh(k * depth) : std::exp(k * z);
      const double Q = depth > 0 ? std::sinh(k * (z + depth)) / std::sinh(k * depth) : std::exp(k * z);
      double err = 0;
      for (int i = 0; i < 500; ++i) {
        const double x = pos(rng), y = pos(rng);
        const double psi = kx * x + ky * y - omega * t + phase;
        const Velocity v = sea.EvaluateVelocity(x, y, z);
        err = std::max(err, std::abs(v.u - a * omega * P * std::cos(psi) * kx / k) / (a * omega * P));
        err = std::max(err, std::abs(v.v - a * omega * P * std::cos(psi) * ky / k) / (a * omega * P));
        err = std::max(err, std::abs(v.w - a * omega * Q * std::sin(psi)) / (a * omega * P));
      }
      EXPECT_LT(err, 0.005) << "depth " << depth << " z " << z;
    }
    EXPECT_THROW(sea.EvaluateVelocity(0, 0, -1.0), Error);  // not prepared
    EXPECT_THROW(sea.PrepareVelocities({0.1}), Error);       // above the surface
    if (depth > 0) EXPECT_THROW(sea.PrepareVelocities({-depth - 1}), Error);  // below the bed
    sea.SetTime(t + 1);
    EXPECT_THROW(sea.EvaluateVelocity(0, 0, 0.0), Error);  // stale after SetTime
  }
}

// A short wave on cascade 2 (k = 87 rad/m) is skipped at z = -1 m (e^{54 z} < 1e-6) and
// present, decayed by e^{kz}, at z = -0.05 m.
TEST(Velocity, ShortWavesSkippedAtDepth) {
  const std::vector<CascadeOptions> d = SeaOptions::DefaultCascades(350);
  double kx, ky;
  GridK(d[2], 30, 11, &kx, &ky);
  const double a = 0.002, k = std::hypot(kx, ky), omega = std::sqrt(kGravity * k);
  SeaSurface sea(PlaneSea({{a, kx, ky, 0.0}}));
  sea.PrepareVelocities({-1.0, -0.05});
  EXPECT_EQ(sea.EvaluateVelocity(0.3, 0.2, -1.0).w, 0.0);
  double peak = 0;
  for (int i = 0; i < 2000; ++i) peak = std::max(peak, std::abs(sea.EvaluateVelocity(i * 1e-4, 0, -0.05).w));
  const double kdx = k * d[2].length / d[2].n;
  EXPECT_NEAR(peak, a * omega * std::exp(-0.05 * k), (kdx * kdx / 8 + 0.005) * a * omega * std::exp(-0.05 * k));
}

// Continuity u_x + v_y + w_z = 0 for a JONSWAP sea, deep and finite depth. Derivatives by
// finite differences at the grid nodes (where the interpolation is exact): 4th-order in X, Y
// (error (k dx)^4 / 30 < 1.2% at the band edge, far less where the energy is), central in z
// with dz = 1 cm ((k dz)^2 / 6 < 1e-4).
TEST(Velocity, Continuity) {
  for (double depth : {0.0, 4.0}) {
    SeaOptions o;
    o.cascades = {{400.0, 1024, 0.0, 2.0, 0.0}};
    o.tail_start_kp = 0;
    o.depth = depth;
    o.seed = 5;
    SeaSurface sea(o);
    sea.SetTime(3.0);
    const double z0 = -0.5, dz = 0.01, h = 400.0 / 1024;
    sea.PrepareVelocities({z0 - dz, z0, z0 + dz});
    std::mt19937_64 rng(11);
    double res2 = 0, wz2 = 0;
    for (int i = 0; i < 1500; ++i) {
      const double x = static_cast<double>(rng() % 1024) * h, y = static_cast<double>(rng() % 1024) * h;
      auto d4 = [&](auto f) { return (-f(2) + 8 * f(1) - 8 * f(-1) + f(-2)) / (12 * h); };
      const double ux = d4([&](int s) { return sea.EvaluateVelocity(x + s * h, y, z0).u; });
      const double vy = d4([&](int s) { return sea.EvaluateVelocity(x, y + s * h, z0).v; });
      const double wz = (sea.EvaluateVelocity(x, y, z0 + dz).w - sea.EvaluateVelocity(x, y, z0 - dz).w) / (2 * dz);
      res2 += (ux + vy + wz) * (ux + vy + wz);
      wz2 += wz * wz;
    }
    EXPECT_LT(std::sqrt(res2 / wz2), 0.02) << "depth " << depth;
    EXPECT_GT(wz2, 0);
  }
}

// Kinematic condition of linear theory: w(z = 0) = d eta / dt, and d eta / dt is the time
// derivative of eta (central difference, dt = 1 ms: (w dt)^2 / 6 < 6e-4 up to k = 350).
TEST(Velocity, KinematicCondition) {
  SeaOptions o;
  o.seed = 2;
  SeaSurface sea(o);
  const double t0 = 5.0, dt = 1e-3;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> pos(-30, 30);
  std::vector<double> xs, ys, dedt, w0, hm, hp;
  for (int i = 0; i < 5000; ++i) xs.push_back(pos(rng)), ys.push_back(pos(rng));
  sea.SetTime(t0);
  sea.PrepareVelocities({0.0});
  for (size_t i = 0; i < xs.size(); ++i) {
    dedt.push_back(sea.EvaluateDetaDt(xs[i], ys[i]));
    w0.push_back(sea.EvaluateVelocity(xs[i], ys[i], 0.0).w);
  }
  sea.SetTime(t0 - dt);
  for (size_t i = 0; i < xs.size(); ++i) hm.push_back(sea.Height(xs[i], ys[i]));
  sea.SetTime(t0 + dt);
  for (size_t i = 0; i < xs.size(); ++i) hp.push_back(sea.Height(xs[i], ys[i]));
  double ref = 0, e_w = 0, e_fd = 0;
  for (size_t i = 0; i < xs.size(); ++i) {
    ref += dedt[i] * dedt[i];
    e_w += (w0[i] - dedt[i]) * (w0[i] - dedt[i]);
    const double fd = (hp[i] - hm[i]) / (2 * dt);
    e_fd += (fd - dedt[i]) * (fd - dedt[i]);
  }
  EXPECT_LT(std::sqrt(e_w / ref), 0.01);
  EXPECT_LT(std::sqrt(e_fd / ref), 0.01);
  EXPECT_GT(std::sqrt(ref / xs.size()), 0.1);  // ~ w_p Hs / 4 = 0.24 m/s: a real signal
}

// Realized Hm0 of 10 seeds from the grid variance at one time (all cascades, no tail): the
// amplitudes are deterministic, so only the interference of opposite components (tiny with
// s = 10) and the Riemann sum of the spectrum (<< 1%) separate it from the nominal.
TEST(SeaSurface, EnsembleSignificantWaveHeight) {
  SeaOptions o;
  o.tail_start_kp = 0;
  const double m0 = o.spectrum.hs * o.spectrum.hs / 16;
  double mean_hs = 0;
  const int seeds = 10, n = 1024;
  for (int s = 1; s <= seeds; ++s) {
    o.seed = s;
    SeaSurface sea(o);
    EXPECT_NEAR(sea.DiscreteVariance(), m0, 0.01 * m0);
    EXPECT_NEAR(sea.CascadeVariance(0) + sea.CascadeVariance(1) + sea.CascadeVariance(2),
                sea.DiscreteVariance(), 1e-12);
    sea.SetTime(17.0 * s);
    double sum = 0, sum2 = 0;
    for (int jy = 0; jy < n; ++jy)
      for (int jx = 0; jx < n; ++jx) {
        const double h = sea.Height(jx * 400.0 / n, jy * 400.0 / n);
        sum += h;
        sum2 += h * h;
      }
    const double mean = sum / (n * n), var = sum2 / (n * n) - mean * mean;
    const double hs = 4 * std::sqrt(var);
    EXPECT_NEAR(hs, o.spectrum.hs, 0.03 * o.spectrum.hs) << "seed " << s;
    EXPECT_NEAR(mean, 0.0, 1e-3);
    mean_hs += hs / seeds;
  }
  EXPECT_NEAR(mean_hs, o.spectrum.hs, 0.01 * o.spectrum.hs);
}

// Peak period from the Welch spectrum of point time series (64 points x 3 seeds, 1024 s at
// 2 Hz): the peak must be within one bin (df = 1/128 Hz, 2.3% of fp) of 1/Tp. The Hann
// window's smoothing of the asymmetric JONSWAP peak shifts it by ~0.14 bins; the estimate's
// scatter with ~2900 segments is ~0.2 bins.
TEST(SeaSurface, EnsemblePeakPeriod) {
  SeaOptions o;
  o.cascades = {SmallCascade()};
  o.tail_start_kp = 0;
  const double fs = 2.0;
  const int samples = 2048;
  WelchOptions w;
  w.segment_length = 256;
  std::vector<double> S;
  double var = 0;
  int count = 0, df_count = 0;
  Psd mean_psd;
  for (int seed = 1; seed <= 3; ++seed) {
    o.seed = seed;
    SeaSurface sea(o);
    std::vector<std::vector<double>> series(64, std::vector<double>(samples));
    for (int i = 0; i < samples; ++i) {
      sea.SetTime(i / fs);
      for (int p = 0; p < 64; ++p) series[p][i] = sea.Height(50.0 * (p % 8) + 3.1, 50.0 * (p / 8) - 7.3);
    }
    for (const std::vector<double>& x : series) {
      const Psd psd = WelchPsd(x, fs, w);
      if (S.empty()) S.assign(psd.S.size(), 0.0), mean_psd = psd;
      for (size_t k = 0; k < S.size(); ++k) S[k] += psd.S[k];
      ++count;
    }
    var += sea.DiscreteVariance();
    ++df_count;
  }
  for (size_t k = 0; k < S.size(); ++k) mean_psd.S[k] = S[k] / count;
  const double fp = PeakFrequency(mean_psd);
  std::printf("[ info ] ensemble peak frequency %.5f Hz (1/Tp = %.5f Hz, bin %.5f Hz)\n", fp,
              1 / o.spectrum.tp, mean_psd.df);
  EXPECT_NEAR(fp, 1 / o.spectrum.tp, mean_psd.df);
  // The point variance is the discrete variance (statistical error ~1%).
  EXPECT_NEAR(SpectralMoment(mean_psd, 0), var / df_count, 0.05 * var / df_count);
}

// Stokes: a single deep-water wave with ak = 0.1 gets the bound harmonic 1/2 k a^2 cos 2 psi
// (4th-order difference slopes: error (2 k dx)^4 / 30 < 1e-3).
TEST(SecondOrder, StokesHarmonic) {
  const double k = 30 * kDk0, a = 0.1 / k, phase = 0.3;
  SeaOptions o = PlaneSea({{a, k, 0, phase}});
  o.second_order = true;
  SeaSurface sea(o);
  const double omega = std::sqrt(kGravity * k), t = 1.234;
  sea.SetTime(t);
  const int n = 1024;
  double c1 = 0, c2 = 0, s2 = 0, mean = 0;
  for (int j = 0; j < n; ++j) {
    const double x = j * 400.0 / n, psi = k * x - omega * t + phase;
    const SurfaceSample s = sea.Evaluate(x, 11 * 400.0 / n);
    c1 += 2.0 / n * s.eta * std::cos(psi);
    c2 += 2.0 / n * s.eta * std::cos(2 * psi);
    s2 += 2.0 / n * s.eta_x * std::sin(2 * psi);
    mean += s.eta / n;
  }
  EXPECT_NEAR(c1, a, 1e-3 * a);
  EXPECT_NEAR(c2, 0.5 * k * a * a, 0.02 * 0.5 * k * a * a);
  EXPECT_NEAR(s2, -k * k * a * a, 0.02 * k * k * a * a);
  EXPECT_NEAR(mean, 0.0, 1e-6);
  // Without second order the harmonic is absent.
  o.second_order = false;
  SeaSurface lin(o);
  lin.SetTime(t);
  double l2 = 0;
  for (int j = 0; j < n; ++j) {
    const double x = j * 400.0 / n, psi = k * x - omega * t + phase;
    l2 += 2.0 / n * lin.Height(x, 0) * std::cos(2 * psi);
  }
  EXPECT_NEAR(l2, 0.0, 1e-3 * 0.5 * k * a * a);
}

// On a rotated coarse grid, at arbitrary points: eta = a cos psi + 1/2 k a^2 cos 2 psi.
TEST(SecondOrder, RotatedGridPointwise) {
  const CascadeOptions c{400.0, 1024, 0.0, 4.0, 0.3};
  double kx, ky;
  GridK(c, 24, -18, &kx, &ky);
  const double k = std::hypot(kx, ky), a = 0.1 / k;
  SeaOptions o = PlaneSea({{a, kx, ky, 0.0}}, {c});
  o.second_order = true;
  SeaSurface sea(o);
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> pos(-200, 200);
  double e = 0, es = 0;
  for (int i = 0; i < 3000; ++i) {
    const double x = pos(rng), y = pos(rng), psi = kx * x + ky * y;
    const SurfaceSample s = sea.Evaluate(x, y);
    e = std::max(e, std::abs(s.eta - a * std::cos(psi) - 0.5 * k * a * a * std::cos(2 * psi)));
    const double d = -a * std::sin(psi) - k * a * a * std::sin(2 * psi);  // d eta / d psi
    es = std::max(es, std::hypot(s.eta_x - d * kx, s.eta_y - d * ky));
  }
  EXPECT_LT(e, 0.02 * 0.5 * k * a * a);
  EXPECT_LT(es, 0.02 * k * k * a * a);
}

// Two collinear waves: sum term 1/2 (k1 + k2) a1 a2 cos(psi1 + psi2) and the set-down
// -1/2 a1 a2 |k1 - k2| cos(psi1 - psi2) (the two components fall in different |k| bands).
TEST(SecondOrder, BichromaticSumAndDifference) {
  const double k1 = 30 * kDk0, k2 = 36 * kDk0, a1 = 0.1, a2 = 0.08, p1 = 0.3, p2 = 1.1;
  SeaOptions o = PlaneSea({{a1, k1, 0, p1}, {a2, k2, 0, p2}});
  o.second_order = true;
  SeaSurface sea(o);
  const int n = 1024;
  double cd = 0, cs = 0;
  for (int j = 0; j < n; ++j) {
    const double x = j * 400.0 / n;
    const double h = sea.Height(x, 0);
    cd += 2.0 / n * h * std::cos((k2 - k1) * x + p2 - p1);
    cs += 2.0 / n * h * std::cos((k1 + k2) * x + p1 + p2);
  }
  const double diff = -0.5 * a1 * a2 * (k2 - k1), sum = 0.5 * (k1 + k2) * a1 * a2;
  EXPECT_NEAR(cd, diff, 0.02 * std::abs(diff));
  EXPECT_NEAR(cs, sum, 0.02 * sum);
}

// Second order on a random sea: a small, zero-mean correction (Hs ak ~ 0.05 here) with
// positive skewness (sharper crests, flatter troughs).
TEST(SecondOrder, RandomSeaSkewness) {
  SeaOptions o;
  o.cascades = {{400.0, 1024, 0.0, 4.0, 0.0}};
  o.spectrum.hs = 1.0;
  o.spectrum.tp = 4.0;
  o.tail_start_kp = 0;
  o.seed = 4;
  SeaSurface lin(o);
  o.second_order = true;
  SeaSurface nl(o);
  double m1 = 0, m2 = 0, m3 = 0, d2 = 0;
  const int n = 512;
  for (int jy = 0; jy < n; ++jy)
    for (int jx = 0; jx < n; ++jx) {
      const double x = jx * 400.0 / n, y = jy * 400.0 / n;
      const double h = nl.Height(x, y), l = lin.Height(x, y);
      m1 += h;
      m2 += h * h;
      m3 += h * h * h;
      d2 += (h - l) * (h - l);
    }
  const double N = static_cast<double>(n) * n;
  m1 /= N;
  m2 /= N;
  m3 /= N;
  const double skew = (m3 - 3 * m1 * m2 + 2 * m1 * m1 * m1) / std::pow(m2 - m1 * m1, 1.5);
  std::printf("[ info ] second-order skewness %.4f, rms correction / rms eta %.4f\n", skew,
              std::sqrt(d2 / N / m2));
  EXPECT_NEAR(m1, 0.0, 1e-4);
  EXPECT_GT(skew, 0.05);  // narrow-band theory: 3 k_p sigma ~ 0.1-0.2 for this steepness
  EXPECT_LT(skew, 0.4);
  EXPECT_LT(std::sqrt(d2 / N / m2), 0.15);
}

// Stokes' wave in finite depth (kh = 1.41, ak = 0.05) through the lattice: eta gets
// k a^2 / 4 cosh kh (2 + cosh 2kh) / sinh^3 kh cos 2 psi, the velocities grad phi2 with
// phi2 = 3/8 w a^2 cosh 2k(z+h) / sinh^4 kh sin 2 psi, and the velocity at z = eta is
// u(0) + eta1 du1/dz(0).
TEST(SecondOrder, FiniteDepthStokesVelocities) {
  const double k = 30 * kDk0, h = 3.0, a = 0.05 / k, kh = k * h;
  SeaOptions o = PlaneSea({{a, k, 0, 0.0}}, {}, h);
  o.second_order = true;
  SeaSurface sea(o);
  const double w = std::sqrt(kGravity * k * std::tanh(kh)), t = 0.7, z = -1.0;
  sea.SetTime(t);
  sea.PrepareVelocities({z});
  sea.PrepareSurfaceVelocities();
  const double e2 = k * a * a / 4 * std::cosh(kh) * (2 + std::cosh(2 * kh)) / std::pow(std::sinh(kh), 3);
  const double p2 = 3.0 / 8 * w * a * a / std::pow(std::sinh(kh), 4);
  double err_eta = 0, err_u = 0, err_w = 0, err_s = 0;
  for (int j = 0; j < 200; ++j) {
    const double x = j * 0.173, psi = k * x - w * t;
    const double eta = a * std::cos(psi) + e2 * std::cos(2 * psi);
    err_eta = std::max(err_eta, std::abs(sea.Height(x, 3.0) - eta));
    const double u1 = w * a * std::cosh(k * (z + h)) / std::sinh(kh) * std::cos(psi);
    const double w1 = w * a * std::sinh(k * (z + h)) / std::sinh(kh) * std::sin(psi);
    const double u2 = p2 * 2 * k * std::cosh(2 * k * (z + h)) * std::cos(2 * psi);
    const double w2 = p2 * 2 * k * std::sinh(2 * k * (z + h)) * std::sin(2 * psi);
    const Velocity v = sea.EvaluateVelocity(x, 3.0, z);
    err_u = std::max(err_u, std::abs(v.u - u1 - u2));
    err_w = std::max(err_w, std::abs(v.w - w1 - w2));
    // At z = eta: u1(0) + u2(0) + eta1 du1/dz(0) (eta1 = a cos psi: second order).
    const double us = w * a / std::tanh(kh) * std::cos(psi) + p2 * 2 * k * std::cosh(2 * kh) * std::cos(2 * psi) +
                      a * std::cos(psi) * w * a * k * std::cos(psi);
    err_s = std::max(err_s, std::abs(sea.EvaluateSurfaceVelocity(x, 3.0).u - us));
  }
  const double u2_amp = p2 * 2 * k * std::cosh(2 * k * (z + h));
  std::printf("[ info ] eta2 %.3g m (error %.2g), u2 %.3g m/s (errors u %.2g, w %.2g, at z = eta %.2g)\n", e2, err_eta,
              u2_amp, err_u, err_w, err_s);
  EXPECT_LT(err_eta, 0.02 * e2);
  EXPECT_LT(err_u, 0.02 * u2_amp);
  EXPECT_LT(err_w, 0.02 * u2_amp);
  EXPECT_LT(err_s, 0.02 * a * k * w * a / std::tanh(kh) + 0.02 * u2_amp);
}

// A band-limited sea is the resolved part of the unlimited one: the waves beyond band_k_max
// (or band_omega_max) are gone, the others unchanged, phases included.
TEST(SeaSurface, BandLimitKeepsTheResolvedWaves) {
  const double k1 = 20 * kDk0, k2 = 200 * kDk0, a1 = 0.2, a2 = 0.01;
  for (const bool by_omega : {false, true}) {
    SeaOptions o = PlaneSea({{a1, k1, 0, 0.4}, {a2, 0, k2, 1.3}});
    if (by_omega)
      o.band_omega_max = std::sqrt(kGravity * 2.0);
    else
      o.band_k_max = 2.0;
    SeaSurface sea(o);
    sea.SetTime(1.5);
    EXPECT_NEAR(sea.DiscreteVariance(), 0.5 * a1 * a1, 1e-12);
    double err = 0;
    for (int j = 0; j < 100; ++j) {
      const double x = 0.37 * j, y = 0.11 * j;
      err = std::max(err, std::abs(sea.Height(x, y) - a1 * std::cos(k1 * x - std::sqrt(kGravity * k1) * 1.5 + 0.4)));
    }
    EXPECT_LT(err, 1e-3 * a1) << (by_omega ? "band_omega_max" : "band_k_max");
  }
  // The random sea: the limited sea's components are a subset with the same phases, so its
  // variance is that of the unlimited sea's components in the band.
  SeaOptions full;
  full.seed = 5;
  SeaOptions limited = full;
  limited.band_k_max = 2.5;
  const SeaSurface a(full), b(limited);
  EXPECT_LT(b.DiscreteVariance(), a.DiscreteVariance());
  EXPECT_GT(b.DiscreteVariance(), 0.9 * a.DiscreteVariance());  // the JONSWAP peak (k_p ~ 0.47 rad/m) is in the band
  EXPECT_EQ(b.CascadeCount(), a.CascadeCount());
  EXPECT_LT(b.ComponentCount(), a.ComponentCount());
}

// The tail: B(k) = k^3 Phi(k) = roughness_b well above k_t, the JONSWAP spectrum below k_t,
// continuous in between, broad (1 + cos) spreading, nothing above k_cutoff.
TEST(SeaSurface, SpectrumTail) {
  SeaOptions o;
  SeaSurface sea(o);
  const Jonswap j(o.spectrum);
  const double kp = sea.PeakWavenumber(), kt = o.tail_start_kp * kp;
  EXPECT_NEAR(kp, std::pow(2 * kPi / o.spectrum.tp, 2) / kGravity, 1e-12);
  auto phi = [&](double k) {  // omnidirectional, int F k dtheta
    const int n = 3600;
    double s = 0;
    for (int i = 0; i < n; ++i) {
      const double th = (i + 0.5) * 2 * kPi / n;
      s += sea.SpectralDensity(k * std::cos(th), k * std::sin(th));
    }
    return s * 2 * kPi / n * k;
  };
  for (double k : {2.5 * kt, 10.0, 50.0, 300.0})
    EXPECT_NEAR(std::pow(k, 3) * phi(k), o.roughness_b, 1e-4 * o.roughness_b) << "k " << k;
  EXPECT_DOUBLE_EQ(sea.SpectralDensity(0.9 * kt, 0.1), j.F(0.9 * kt, 0.1, 0));
  for (double k : {kt, 2 * kt}) EXPECT_NEAR(phi(k * (1 + 1e-5)) / phi(k * (1 - 1e-5)), 1.0, 1e-3);
  const double k = 20;
  EXPECT_NEAR(sea.SpectralDensity(0, k), 0.5 * sea.SpectralDensity(k, 0), 1e-9 * sea.SpectralDensity(k, 0));
  EXPECT_NEAR(sea.SpectralDensity(-k, 0), 0.0, 1e-12);
  EXPECT_EQ(sea.SpectralDensity(351, 0), 0.0);
  // The synthesized variance is the integral of the spectrum (Riemann sums of the cascades).
  double var = 0;
  const int nk = 6000;
  const double lk0 = std::log(0.02), lk1 = std::log(350.0);
  for (int i = 0; i < nk; ++i) {
    const double kk = std::exp(lk0 + (i + 0.5) * (lk1 - lk0) / nk);
    var += phi(kk) * kk * (lk1 - lk0) / nk;
  }
  EXPECT_NEAR(sea.DiscreteVariance(), var, 0.02 * var);
}

TEST(SeaSurface, Reproducible) {
  SeaOptions o;
  o.cascades = {SmallCascade()};
  o.seed = 42;
  SeaSurface a(o), b(o);
  o.seed = 43;
  SeaSurface c(o);
  double diff = 0;
  for (int i = 0; i < 100; ++i) {
    EXPECT_EQ(a.Height(i * 3.7, -i * 1.3), b.Height(i * 3.7, -i * 1.3));
    diff += std::abs(a.Height(i * 3.7, -i * 1.3) - c.Height(i * 3.7, -i * 1.3));
  }
  EXPECT_GT(diff, 1.0);
}

// Evaluate = Height = the sum of the cascades; the coarse cascade plus at most the fine
// bound; the bounds hold at sampled points and are tight (the Catmull-Rom margin is small).
TEST(SeaSurface, EvaluateConsistencyAndBounds) {
  SeaOptions o;
  o.seed = 3;
  SeaSurface sea(o);
  sea.SetTime(2.5);
  ASSERT_EQ(sea.CascadeCount(), 3);
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> pos(-50, 50);
  double max_h = 0;
  for (int i = 0; i < 20000; ++i) {
    const double x = pos(rng), y = pos(rng);
    const SurfaceSample s = sea.Evaluate(x, y);
    const SurfaceSample c = sea.EvaluateCoarse(x, y);
    ASSERT_NEAR(s.eta, sea.Height(x, y), 1e-6);
    double e = 0, ex = 0, ey = 0;
    for (int k = 0; k < 3; ++k) {
      const SurfaceSample p = sea.EvaluateCascade(k, x, y);
      e += p.eta, ex += p.eta_x, ey += p.eta_y;
    }
    ASSERT_NEAR(s.eta, e, 1e-6);
    ASSERT_NEAR(s.eta_x, ex, 1e-6);
    ASSERT_NEAR(s.eta_y, ey, 1e-6);
    ASSERT_LE(std::abs(s.eta - c.eta), sea.FineHeightBound());
    ASSERT_LE(std::abs(s.eta), sea.MaxAbsHeight());
    ASSERT_LE(std::hypot(c.eta_x, c.eta_y), sea.MaxCoarseSlope());
    max_h = std::max(max_h, std::abs(s.eta));
  }
  // Tightness: the coarse bounds exceed the grid maxima only by the Catmull-Rom margin from
  // the second differences (dominated by the tail near the band edge, k dx up to 1.6, which
  // dominates the slope field): < 10% for eta, < 20% for the slope.
  double node_max = 0, node_slope = 0;
  const double h = 400.0 / 1024;
  for (int jy = 0; jy < 1024; ++jy)
    for (int jx = 0; jx < 1024; ++jx) {
      const SurfaceSample c = sea.EvaluateCoarse(jx * h, jy * h);
      node_max = std::max(node_max, std::abs(c.eta));
      node_slope = std::max(node_slope, std::hypot(c.eta_x, c.eta_y));
    }
  EXPECT_LT(sea.MaxAbsHeight() - sea.FineHeightBound(), 1.1 * node_max);
  EXPECT_LT(sea.MaxCoarseSlope(), 1.2 * node_slope);
  EXPECT_GT(sea.FineHeightBound(), 0);
  EXPECT_LT(sea.FineHeightBound(), 0.5 * node_max);
  std::printf("[ info ] max|eta| sampled %.4f m, grid %.4f m, MaxAbsHeight %.4f m, fine bound %.4f m, "
              "max coarse slope %.3f\n", max_h, node_max, sea.MaxAbsHeight(), sea.FineHeightBound(),
              sea.MaxCoarseSlope());
}

// Not an assertion: the cost of the calls the renderer makes, on the default sea.
TEST(SeaSurface, Timing) {
  using Clock = std::chrono::steady_clock;
  SeaOptions o;
  const auto t0 = Clock::now();
  SeaSurface sea(o);
  const auto t1 = Clock::now();
  const int reps = 5;
  for (int i = 0; i < reps; ++i) sea.SetTime(0.1 * (i + 1));
  const auto t2 = Clock::now();
  // A camera-like raster: 2000 x 1000 points over 22 m x 20 m of sea, row by row.
  const int nx = 2000, ny = 1000;
  double sink = 0;
  const auto t3 = Clock::now();
  for (int r = 0; r < ny; ++r)
    for (int c = 0; c < nx; ++c) sink += sea.Evaluate(10 + 22.0 * c / nx, -10 + 20.0 * r / ny).eta;
  const auto t4 = Clock::now();
  for (int r = 0; r < ny; ++r)
    for (int c = 0; c < nx; ++c) sink += sea.Height(10 + 22.0 * c / nx, -10 + 20.0 * r / ny);
  const auto t5 = Clock::now();
  for (int r = 0; r < ny; ++r)
    for (int c = 0; c < nx; ++c) sink += sea.EvaluateCoarse(10 + 22.0 * c / nx, -10 + 20.0 * r / ny).eta;
  const auto t6 = Clock::now();
  std::mt19937_64 rng(1);
  std::vector<double> pts(2 * 1000000);
  for (double& p : pts) p = (rng() >> 11) * 0x1.0p-53 * 40 - 20;
  const auto t7 = Clock::now();
  for (size_t i = 0; i < pts.size(); i += 2) sink += sea.Evaluate(pts[i], pts[i + 1]).eta;
  const auto t8 = Clock::now();
  auto ns = [](Clock::time_point a, Clock::time_point b, double n) {
    return std::chrono::duration<double, std::nano>(b - a).count() / n;
  };
  const double n = static_cast<double>(nx) * ny;
  std::printf("[ info ] default sea: %zu components; construct %.0f ms, SetTime %.1f ms\n",
              sea.ComponentCount(), ns(t0, t1, 1e6), ns(t1, t2, 1e6 * reps));
  std::printf("[ info ] ns per call (raster): Evaluate %.1f, Height %.1f, EvaluateCoarse %.1f; "
              "Evaluate random in 40 m x 40 m: %.1f  (sink %g)\n",
              ns(t3, t4, n), ns(t4, t5, n), ns(t5, t6, n), ns(t7, t8, 1e6), sink);
}

}  // namespace
}  // namespace whvs
