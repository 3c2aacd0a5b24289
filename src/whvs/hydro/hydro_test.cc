// Surface velocities (Eqs. 1-3) and the direct potential fit (Eqs. 4-5) against analytic
// answers: a small-amplitude deep-water plane wave eta = a cos(kx X + ky Y - omega t), for
// which linear theory gives u = a omega (kx/k) e^{kz} cos(theta), v = a omega (ky/k) e^{kz}
// cos(theta), w = a omega e^{kz} sin(theta), omega^2 = g k. With k a = 0.005 the nonlinear terms
// of Eqs. 1-3 are O(ka) = 0.5% of the linear ones, below every tolerance used here.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <random>

#include "whvs/core/test_support.h"
#include "whvs/hydro/denoise.h"
#include "whvs/hydro/derivatives.h"
#include "whvs/hydro/direct_solver.h"
#include "whvs/hydro/laplace_check.h"
#include "whvs/hydro/surface_velocity.h"

namespace whvs {
namespace {

constexpr double kG = 9.81;

struct Wave {
  double a, kx, ky, phase;
  double k() const { return std::hypot(kx, ky); }
  double omega() const { return std::sqrt(kG * k()); }
};

GridRecord MakeSea(const std::vector<Wave>& waves, int nt, int ny, int nx, double dt, double dx,
                   double offset = 0, double trend = 0) {
  GridRecord r(nt, ny, nx, dt, dx, dx);
  for (int t = 0; t < nt; ++t)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        double e = offset + trend * t * dt;
        for (const Wave& w : waves) e += w.a * std::cos(w.kx * i * dx + w.ky * j * dx - w.omega() * t * dt + w.phase);
        r.at(t, j, i) = float(e);
      }
  return r;
}

// Exact linear velocity component (0: u, 1: v, 2: w) at depth z.
double Exact(const std::vector<Wave>& waves, int comp, double x, double y, double t, double z) {
  double s = 0;
  for (const Wave& w : waves) {
    const double th = w.kx * x + w.ky * y - w.omega() * t + w.phase;
    const double amp = w.a * w.omega() * std::exp(w.k() * z);
    s += comp == 0 ? amp * w.kx / w.k() * std::cos(th) : comp == 1 ? amp * w.ky / w.k() * std::cos(th)
                                                                    : amp * std::sin(th);
  }
  return s;
}

// Relative RMSE of a (t, y, x) field against the exact one, over frames [t0, nt - t0) and cells
// at least `margin` from the grid edges.
double RelRmse(const GridRecord& f, const std::vector<Wave>& waves, int comp, double z, int t0, int margin) {
  double e2 = 0, r2 = 0;
  for (int t = t0; t < f.nt - t0; ++t)
    for (int j = margin; j < f.ny - margin; ++j)
      for (int i = margin; i < f.nx - margin; ++i) {
        const double ex = Exact(waves, comp, i * f.dx, j * f.dy, t * f.dt, z);
        e2 += std::pow(f.at(t, j, i) - ex, 2), r2 += ex * ex;
      }
  return std::sqrt(e2 / r2);
}

const std::vector<Wave> kPlane = {{0.01, 0.45, 0.2, 0.3}};  // |k| = 0.49 rad/m: 0.35 Hz, like A1's peak

// Amplitude error of the backward three-point difference for frequency omega at step dt:
// |(3 - 4 e^{-i w dt} + e^{-2 i w dt}) / (2 i w dt) - 1| (the known truncation error).
double Backward3Error(double w, double dt) {
  using cd = std::complex<double>;
  const cd z = std::exp(cd(0, -w * dt));
  return std::abs((3.0 - 4.0 * z + z * z) / (cd(0, 2 * w * dt)) - 1.0);
}

// Error of the regularized time integral for a sinusoid of frequency f0 over a record of
// length T with cut-off f_c: the high-pass removes the projection of the truncated wave on the
// ~2 f_c T mirrored modes below f_c, each O(1 / (pi f0 T)) of its amplitude, so
//   eps ~ sqrt(2 f_c T) / (pi f0 T).
double LeakageEstimate(double f0, double T, double fc) { return std::sqrt(2 * fc * T) / (M_PI * f0 * T); }

TEST(HydroDerivatives, TimeIntegralMatchesLeakageEstimate) {
  const double dt = 0.25;
  for (int nt : {256, 1024})
    for (double fc : {0.035, 0.105}) {
      double e2 = 0, r2 = 0;
      for (double f0 : {0.3, 0.35, 0.41})
        for (double ph : {0.3, 1.3, 2.5}) {
          const double w = 2 * M_PI * f0;
          GridRecord r(nt, 1, 1, dt, 1, 1);
          for (int t = 0; t < nt; ++t) r.at(t, 0, 0) = float(std::cos(w * t * dt + ph));
          const GridRecord I = IntegrateInTime(r, fc, 4);
          for (int t = 0; t < nt; ++t) {
            const double ex = std::sin(w * t * dt + ph) / w;
            e2 += std::pow(I.at(t, 0, 0) - ex, 2), r2 += ex * ex;
          }
        }
      const double e = std::sqrt(e2 / r2), est = LeakageEstimate(0.35, nt * dt, fc);
      std::printf("integral: T %.0f s, fc %.3f Hz: error %.4f, estimate %.4f\n", nt * dt, fc, e, est);
      EXPECT_GT(e, 0.5 * est);
      EXPECT_LT(e, 1.5 * est);
    }
}

TEST(HydroSurface, PlaneWaveSpectralScheme) {
  const int nt = 1024;
  const GridRecord eta = MakeSea(kPlane, nt, 24, 32, 0.25, 0.5);
  SurfaceVelocityOptions o;  // default: spectral in time and space
  const SurfaceVelocity s = ComputeSurfaceVelocity(eta, o);
  const double f0 = kPlane[0].omega() / (2 * M_PI);
  EXPECT_NEAR(s.peak_hz, f0, 0.01);
  EXPECT_NEAR(s.cutoff_hz, std::max(2 / (nt * 0.25), o.cutoff_fraction * s.peak_hz), 1e-9);
  const double leak = LeakageEstimate(f0, nt * 0.25, s.cutoff_hz);
  // U_z = d eta/dt + O(ka): the spectral derivative is exact for the resolved wave away from the
  // record ends (mirror kink, 8 frames) -> 1% (the O(ka) = 0.5% terms). U_x, U_y come from the
  // time integral: its leakage error (above) + 1%.
  const double tol[3] = {1.5 * leak + 0.01, 1.5 * leak + 0.01, 0.01};
  for (int c = 0; c < 3; ++c) {
    const GridRecord& f = c == 0 ? s.ux : c == 1 ? s.uy : s.uz;
    const double e = RelRmse(f, kPlane, c, 0, 8, 4);
    std::printf("spectral interior comp %d: %.4f (tol %.4f), all: %.4f\n", c, e, tol[c], RelRmse(f, kPlane, c, 0, 0, 0));
    EXPECT_LT(e, tol[c]) << "component " << c;
    // With the record ends and grid edges included the Gibbs ringing adds at most ~2%.
    EXPECT_LT(RelRmse(f, kPlane, c, 0, 0, 0), tol[c] + 0.02) << "component " << c;
  }
}

// Linear theory continued to z = eta: for a steep plane wave (ka = 0.1) the exact linear field
// at the free surface, a omega e^{k eta} (cos, sin), differs from its z = 0 value by k eta (8.5% rms
// for u, v and 4.9% for w here);
// one Taylor term leaves (k eta)^2 / 2 < 0.5% beside the time integral's leakage.
TEST(HydroSurface, LinearTheoryContinuedToTheFreeSurface) {
  const std::vector<Wave> steep = {{0.2, 0.45, 0.2, 0.3}};
  const int nt = 1024;
  const GridRecord eta = MakeSea(steep, nt, 24, 32, 0.25, 0.5);
  SurfaceVelocityOptions o;
  o.nonlinear = false;
  const SurfaceVelocity at_zero = ComputeSurfaceVelocity(eta, o);  // the default: linear theory at z = 0
  o.linear_at_eta = true;
  const SurfaceVelocity at_eta = ComputeSurfaceVelocity(eta, o);
  // Relative RMSE against the exact linear field at z = eta, interior frames and cells.
  auto rel_at_eta = [&](const GridRecord& f, int comp) {
    double e2 = 0, r2 = 0;
    for (int t = 8; t < nt - 8; ++t)
      for (int j = 4; j < f.ny - 4; ++j)
        for (int i = 4; i < f.nx - 4; ++i) {
          const double ex = Exact(steep, comp, i * f.dx, j * f.dy, t * f.dt, eta.at(t, j, i));
          e2 += std::pow(f.at(t, j, i) - ex, 2), r2 += ex * ex;
        }
    return std::sqrt(e2 / r2);
  };
  const double leak = LeakageEstimate(steep[0].omega() / (2 * M_PI), nt * 0.25, at_eta.cutoff_hz);
  for (int c = 0; c < 3; ++c) {
    const GridRecord& f = c == 0 ? at_eta.ux : c == 1 ? at_eta.uy : at_eta.uz;
    const GridRecord& g = c == 0 ? at_zero.ux : c == 1 ? at_zero.uy : at_zero.uz;
    const double e = rel_at_eta(f, c), e0 = rel_at_eta(g, c);
    std::printf("linear at z = eta comp %d: %.4f (at z = 0: %.4f; leakage %.4f)\n", c, e, e0, leak);
    EXPECT_LT(e, (c < 2 ? 1.5 * leak : 0.0) + 0.01) << "component " << c;
    EXPECT_GT(e0, 0.04) << "component " << c;  // the Taylor term matters: ~ k a / sqrt(2) for u, v
  }
}

TEST(HydroSurface, PlaneWavePaperScheme) {
  const int nt = 1024;
  const GridRecord eta = MakeSea(kPlane, nt, 24, 32, 0.25, 0.5);
  SurfaceVelocityOptions o;
  o.SetScheme("paper");
  const SurfaceVelocity s = ComputeSurfaceVelocity(eta, o);
  // U_z = d eta/dt to first order: its error is the backward three-point error at this omega.
  const double expected = Backward3Error(kPlane[0].omega(), 0.25);
  const double ew = RelRmse(s.uz, kPlane, 2, 0, 8, 1);
  const double leak = LeakageEstimate(kPlane[0].omega() / (2 * M_PI), nt * 0.25, s.cutoff_hz);
  std::printf("paper: w %.4f (backward3 theory %.4f), u %.4f (leak %.4f)\n", ew, expected,
              RelRmse(s.ux, kPlane, 0, 0, 8, 1), leak);
  EXPECT_NEAR(ew, expected, 0.01);
  EXPECT_GT(ew, 0.05);  // the 4 Hz record really is under-resolved for this scheme
  // U_x, U_y: central differences in space ((k dx)^2/6 = 1%) and the time integral's leakage.
  EXPECT_LT(RelRmse(s.ux, kPlane, 0, 0, 8, 1), 1.5 * leak + 0.015);
  EXPECT_LT(RelRmse(s.uy, kPlane, 1, 0, 8, 1), 1.5 * leak + 0.015);
}

TEST(HydroSurface, ZeroSurfaceGivesZeroVelocity) {
  const GridRecord eta(64, 12, 10, 0.25, 0.5, 0.5, 0.f);
  SurfaceVelocityOptions o;
  o.cutoff_hz = 0.05;  // no spectrum to measure a peak from
  const SurfaceVelocity s = ComputeSurfaceVelocity(eta, o);
  for (const GridRecord* f : {&s.ux, &s.uy, &s.uz})
    for (float v : f->data) ASSERT_EQ(v, 0.f);
  DirectPotentialSolver solver({});
  solver.Fit(s);
  std::vector<float> u, v, w;
  solver.EvaluateFrame(10, {-0.5, -2}, &u, &v, &w);
  for (size_t q = 0; q < u.size(); ++q) ASSERT_TRUE(u[q] == 0 && v[q] == 0 && w[q] == 0);
}

// A long record (1024 s at 4 Hz) with an offset and a slow trend of the mean level (e.g. a
// drifting mean plane): the regularized integral has no mean and no secular trend, while a
// plain cumulative integral of -g eta drifts by metres per second.
TEST(HydroSurface, LongRecordHasNoDrift) {
  const int nt = 4096;
  const double dt = 0.25, offset = 0.05, trend = 2e-5;  // 2 cm over the record
  const std::vector<Wave> waves = {{0.01, 0.49, 0, 0}};
  const GridRecord eta = MakeSea(waves, nt, 16, 16, dt, 0.5, offset, trend);
  const SurfaceVelocity s = ComputeSurfaceVelocity(eta, {});
  const double amp = waves[0].a * waves[0].omega();
  // least-squares line through U_x(t) at one cell
  double st = 0, su = 0, stt = 0, stu = 0;
  double naive = 0, naive_max = 0;
  for (int t = 0; t < nt; ++t) {
    const double tt = t * dt, u = s.ux.at(t, 8, 8);
    st += tt, su += u, stt += tt * tt, stu += tt * u;
    naive += -kG * eta.at(t, 8, 8) * dt;  // Phi^s by a running sum (no regularization)
    naive_max = std::max(naive_max, std::abs(naive));
  }
  const double mean = su / nt;
  const double slope = (stu - st * su / nt) / (stt - st * st / nt);
  std::printf("drift: mean %.2e, slope*T %.2e, amplitude %.3f, naive |Phi| max %.1f\n", mean, slope * nt * dt, amp,
              naive_max);
  EXPECT_LT(std::abs(mean), 0.005 * amp);
  EXPECT_LT(std::abs(slope * nt * dt), 0.005 * amp);
  // and the waves themselves are intact in the middle of the record
  EXPECT_LT(RelRmse(s.ux, waves, 0, 0, 64, 4), 1.5 * LeakageEstimate(waves[0].omega() / (2 * M_PI), nt * dt, s.cutoff_hz) + 0.01);
  EXPECT_GT(naive_max, 100 * amp);  // what the regularization prevents
}

TEST(HydroSurface, GapsAreFilledNotPropagated) {
  GridRecord eta = MakeSea(kPlane, 128, 40, 48, 0.25, 0.5);
  const SurfaceVelocity ref = ComputeSurfaceVelocity(eta, {});
  // a 6 x 6 hole in every frame, and a whole missing frame
  for (int t = 0; t < eta.nt; ++t)
    for (int j = 15; j < 21; ++j)
      for (int i = 20; i < 26; ++i) eta.at(t, j, i) = NAN;
  for (size_t c = 0; c < eta.frame_size(); ++c) eta.frame(60)[c] = NAN;
  const SurfaceVelocity s = ComputeSurfaceVelocity(eta, {});
  double e2 = 0, r2 = 0;
  size_t nan = 0;
  for (size_t q = 0; q < s.uz.data.size(); ++q) {
    if (std::isnan(eta.data[q])) {
      nan += std::isnan(s.uz.data[q]);
      continue;
    }
    ASSERT_TRUE(std::isfinite(s.uz.data[q]) && std::isfinite(s.ux.data[q])) << "cell " << q;
    e2 += std::pow(s.uz.data[q] - ref.uz.data[q], 2), r2 += std::pow(ref.uz.data[q], 2);
  }
  EXPECT_EQ(nan, size_t(eta.nt - 1) * 36 + eta.frame_size());
  std::printf("gap: relative change outside the gaps %.4f\n", std::sqrt(e2 / r2));
  // the fill is smooth but not the wave: the spectral derivatives see its error near the hole
  // and in the neighbouring frames of the missing one; elsewhere the result is unchanged.
  EXPECT_LT(std::sqrt(e2 / r2), 0.06);
}

// The solver alone: exact linear surface velocities (z = 0) of the plane wave on a 96 m x 64 m
// window. The mirrored domain represents the truncated wave by a spread of modes whose decay
// differs from e^{kz}; by the Poisson kernel of the half-space the error at a point d from the
// edges is O(|z| / d), so cells 10 m or more from the edges are checked: 3% down to -1 m, 6% at
// -2 m; the rms decay of w follows e^{kz} to 2%.
SurfaceVelocity ExactSurface(const std::vector<Wave>& waves, const GridRecord& eta) {
  SurfaceVelocity s;
  s.eta_filled = eta;
  s.missing.assign(eta.data.size(), 0);
  s.ux = s.uy = s.uz = eta.SameShape();
  for (int t = 0; t < eta.nt; ++t)
    for (int j = 0; j < eta.ny; ++j)
      for (int i = 0; i < eta.nx; ++i) {
        s.ux.at(t, j, i) = float(Exact(waves, 0, i * eta.dx, j * eta.dy, t * eta.dt, 0));
        s.uy.at(t, j, i) = float(Exact(waves, 1, i * eta.dx, j * eta.dy, t * eta.dt, 0));
        s.uz.at(t, j, i) = float(Exact(waves, 2, i * eta.dx, j * eta.dy, t * eta.dt, 0));
      }
  return s;
}

TEST(HydroSubsurface, PlaneWaveAtDepthAndDecay) {
  const GridRecord eta = MakeSea(kPlane, 16, 64, 96, 0.25, 1.0);
  const SurfaceVelocity s = ExactSurface(kPlane, eta);
  PotentialSolverOptions po;
  po.fit_level = "mean";  // the exact data are linear-theory values at z = 0
  auto solver = PotentialSolver::Create(po);
  solver->Fit(s);
  std::printf("lambda %.4f\n", solver->lambda());
  EXPECT_GE(solver->lambda(), 0);
  EXPECT_LT(solver->lambda(), 0.1);  // consistent data: GCV hardly shrinks
  const std::vector<double> z = {-0.5, -1, -2};
  double e2[3][3] = {}, r2[3][3] = {}, wr2[3] = {};
  std::vector<float> u, v, w;
  const int m = 10;
  for (int t = 0; t < eta.nt; t += 3) {
    solver->EvaluateFrame(t, z, &u, &v, &w);
    for (size_t zi = 0; zi < z.size(); ++zi)
      for (int j = m; j < eta.ny - m; ++j)
        for (int i = m; i < eta.nx - m; ++i) {
          const size_t q = zi * eta.frame_size() + size_t(j) * eta.nx + i;
          const float got[3] = {u[q], v[q], w[q]};
          for (int c = 0; c < 3; ++c) {
            const double ex = Exact(kPlane, c, i * eta.dx, j * eta.dy, t * eta.dt, z[zi]);
            e2[zi][c] += std::pow(got[c] - ex, 2), r2[zi][c] += ex * ex;
          }
          wr2[zi] += double(w[q]) * w[q];
        }
  }
  for (int zi = 0; zi < 3; ++zi) {
    for (int c = 0; c < 3; ++c) {
      const double e = std::sqrt(e2[zi][c] / r2[zi][c]);
      std::printf("z=%.1f comp %d: %.4f\n", z[zi], c, e);
      EXPECT_LT(e, z[zi] < -1.5 ? 0.06 : 0.03) << " z " << z[zi] << " comp " << c;
    }
    const double ratio = std::sqrt(wr2[zi] / wr2[0]), expected = std::exp(kPlane[0].k() * (z[zi] + 0.5));
    EXPECT_NEAR(ratio, expected, 0.02 * expected) << " z " << z[zi];
  }
}

// With fit_level "eta" the data are taken at z = eta: for the same linear data (which belong
// to z = 0) the fit then differs by the Taylor term, O(k a) = 0.5% here.
TEST(HydroSubsurface, EtaLevelCorrectionIsSecondOrder) {
  const GridRecord eta = MakeSea(kPlane, 8, 64, 96, 0.25, 1.0);
  const SurfaceVelocity s = ExactSurface(kPlane, eta);
  PotentialSolverOptions a, b;
  a.fit_level = "mean";
  b.fit_level = "eta";
  auto sa = PotentialSolver::Create(a), sb = PotentialSolver::Create(b);
  sa->Fit(s);
  sb->Fit(s);
  std::vector<float> u1, v1, w1, u2, v2, w2;
  sa->EvaluateFrame(4, {-1}, &u1, &v1, &w1);
  sb->EvaluateFrame(4, {-1}, &u2, &v2, &w2);
  double d2 = 0, r2 = 0;
  for (size_t q = 0; q < w1.size(); ++q) d2 += std::pow(w1[q] - w2[q], 2), r2 += double(w1[q]) * w1[q];
  const double ka = kPlane[0].k() * kPlane[0].a;
  std::printf("eta vs mean level: %.4f (ka %.4f)\n", std::sqrt(d2 / r2), ka);
  EXPECT_GT(std::sqrt(d2 / r2), 0.2 * ka);  // the correction does something
  EXPECT_LT(std::sqrt(d2 / r2), 2 * ka);    // of the expected order
}

// The fitted potential of a three-wave sea satisfies Laplace's equation: the second-order
// finite-difference Laplacian at z = -1 m (h = dx = 0.25 m in all three directions) is zero to
// the stencil's truncation, about (k h)^2 / 12 of Phi_zz for the waves present (k h <= 0.2).
TEST(HydroSubsurface, FittedPotentialSatisfiesLaplace) {
  const std::vector<Wave> waves = {{0.01, 0.45, 0.2, 0.3}, {0.006, -0.3, 0.6, 1.0}, {0.004, 0.8, -0.1, 2.0}};
  const GridRecord eta = MakeSea(waves, 48, 48, 56, 0.25, 0.25);
  const SurfaceVelocity s = ComputeSurfaceVelocity(eta, {});
  DirectPotentialSolver solver({});
  solver.Fit(s);
  const double ratio = testing::LaplacianToPhiZz(solver, 24, eta.nx, eta.ny);
  std::printf("laplace: |lap Phi| / |Phi_zz| = %.2e\n", ratio);
  EXPECT_LT(ratio, 0.01);
}

TEST(HydroSubsurface, FactoryAndErrors) {
  EXPECT_EQ(PotentialSolver::Create({})->name(), "direct");
  PotentialSolverOptions o;
  o.solver = "network";
  const std::vector<std::string> names = PotentialSolver::Names();
  if (std::find(names.begin(), names.end(), "network") != names.end())
    EXPECT_EQ(PotentialSolver::Create(o)->name(), "network");  // a build with libtorch
  else
    testing::ExpectError([&] { PotentialSolver::Create(o); }, {"network", "libtorch"});
  o.solver = "magic";
  testing::ExpectError([&] { PotentialSolver::Create(o); }, {"--solver", "magic"});
  SurfaceVelocityOptions so;
  testing::ExpectError([&] { so.SetScheme("fast"); }, {"--scheme", "fast"});
  testing::ExpectError([&] { ComputeSurfaceVelocity(GridRecord(2, 8, 8, 0.25, 1, 1), so); }, {"3 frames"});
}

// The noise-aware low-pass (hydro/denoise.h): a plane wave plus white noise of 3 mm (a third
// of the wave amplitude, 1 cm). The floor estimate recovers the noise level (it is white, as
// the estimator assumes) within 25%; the filter keeps the wave (the noise-free record changes
// by < 1% of its rms) and removes most of the noise: eta's error drops by > 3x and U_z's (the
// time derivative weights the noise by omega) by > 4x. Gaps stay NaN.
TEST(HydroDenoise, RemovesWhiteNoiseKeepsWaves) {
  const GridRecord clean = MakeSea(kPlane, 64, 48, 48, 0.25, 0.25);
  GridRecord noisy = clean;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, 0.003);
  for (float& e : noisy.data) e += float(noise(rng));
  noisy.at(10, 20, 20) = NAN;
  auto rel = [&](const GridRecord& a, const GridRecord& b) {
    double e2 = 0, r2 = 0;
    for (size_t q = 0; q < a.data.size(); ++q)
      if (std::isfinite(a.data[q])) e2 += std::pow(a.data[q] - b.data[q], 2), r2 += double(b.data[q]) * b.data[q];
    return std::sqrt(e2 / r2);
  };
  GridRecord filtered = noisy, same = clean, untouched = clean;
  DenoiseOptions always;
  always.min_relative_noise = 0;
  const DenoiseReport r = DenoiseEta(&filtered);       // auto: noise 3 mm = 0.42 std(eta) -> applied
  const DenoiseReport rc = DenoiseEta(&same, always);  // forced on the noise-free record
  const DenoiseReport ru = DenoiseEta(&untouched);     // auto on the noise-free record: not applied
  EXPECT_TRUE(r.applied);
  EXPECT_TRUE(rc.applied);
  EXPECT_FALSE(ru.applied);
  EXPECT_EQ(untouched.data, clean.data);
  EXPECT_TRUE(std::isnan(filtered.at(10, 20, 20)));
  filtered.at(10, 20, 20) = noisy.at(10, 20, 20) = clean.at(10, 20, 20);
  const double before = rel(noisy, clean), after = rel(filtered, clean), change = rel(same, clean);
  SurfaceVelocityOptions so;
  so.cutoff_hz = 0.05;
  so.nonlinear = false;
  const SurfaceVelocity vc = ComputeSurfaceVelocity(clean, so), vn = ComputeSurfaceVelocity(noisy, so),
                        vf = ComputeSurfaceVelocity(filtered, so);
  const double uz_before = rel(vn.uz, vc.uz), uz_after = rel(vf.uz, vc.uz);
  std::printf("denoise: sigma %.4f (true 0.003), eta error %.3f -> %.3f, U_z %.3f -> %.3f, clean changed %.4f (sigma %.2e)\n",
              r.noise_sigma_m, before, after, uz_before, uz_after, change, rc.noise_sigma_m);
  EXPECT_NEAR(r.noise_sigma_m, 0.003, 0.00075);
  EXPECT_LT(after, before / 3);
  EXPECT_LT(uz_after, uz_before / 4);
  EXPECT_LT(change, 0.01);
  testing::ExpectError([&] { GridRecord one(1, 4, 4, 1, 1, 1); DenoiseEta(&one); }, {"--denoise", "2 frames"});
}

// A standing wave that is one DCT-II coefficient of a record: a cos(omega_q (t + dt/2))
// cos(k_j (y + dy/2)) cos(k_i (x + dx/2)), omega_q = pi q / (nt dt), k_j = pi j / (ny dy),
// k_i = pi i / (nx dx) (t, y, x from the first frame and cell).
struct DctMode {
  double a;
  int q, j, i;
};

// `shape` (its values an offset) plus the modes.
GridRecord StandingModes(const GridRecord& shape, const std::vector<DctMode>& modes) {
  GridRecord r = shape;
  for (int t = 0; t < r.nt; ++t)
    for (int j = 0; j < r.ny; ++j)
      for (int i = 0; i < r.nx; ++i)
        for (const DctMode& m : modes)
          r.at(t, j, i) += float(m.a * std::cos(M_PI * m.q * (t + 0.5) / r.nt) * std::cos(M_PI * m.j * (j + 0.5) / r.ny) *
                                 std::cos(M_PI * m.i * (i + 0.5) / r.nx));
  return r;
}

// a cos(kx x + ky y - omega t + phase), omega free (not only the dispersion relation's).
struct TravellingWave {
  double a, kx, ky, omega, phase;
};

GridRecord TravellingSea(const GridRecord& shape, const std::vector<TravellingWave>& waves) {
  GridRecord r = shape;
  for (int t = 0; t < r.nt; ++t)
    for (int j = 0; j < r.ny; ++j)
      for (int i = 0; i < r.nx; ++i)
        for (const TravellingWave& w : waves)
          r.at(t, j, i) += float(w.a * std::cos(w.kx * i * r.dx + w.ky * j * r.dy - w.omega * t * r.dt + w.phase));
  return r;
}

// Relative RMSE of f against want over the cells >= margin m from the grid edges and the
// frames >= margin s from the record ends (NaN cells of f left out).
double InteriorError(const GridRecord& f, const GridRecord& want, double margin) {
  const int mt = int(std::lround(margin / f.dt)), mx = int(std::lround(margin / f.dx)),
            my = int(std::lround(margin / f.dy));
  double e2 = 0, r2 = 0;
  for (int t = mt; t < f.nt - mt; ++t)
    for (int j = my; j < f.ny - my; ++j)
      for (int i = mx; i < f.nx - mx; ++i)
        if (std::isfinite(f.at(t, j, i)))
          e2 += std::pow(f.at(t, j, i) - want.at(t, j, i), 2), r2 += std::pow(want.at(t, j, i), 2);
  return std::sqrt(e2 / r2);
}

// A record of standing waves on the DCT grid (hydro/denoise.h BandLimitEta): each is one DCT
// coefficient, so the band limit keeps the in-band wave and removes the one with |k| > k_max
// and the one with omega > omega_max exactly (to float storage, 1e-6 m on 2 cm waves), and the
// variance removed is theirs: the three are orthogonal, with mean squares a^2 / 8 (three cosine
// factors) or a^2 / 4 (a factor cos(0) = 1).
TEST(HydroBandLimit, StandingWavesOnTheDctGridAreKeptOrRemovedExactly) {
  const int nt = 32, ny = 16, nx = 24;
  const double dt = 0.25, dx = 0.5;
  const DctMode in_band{0.02, 4, 2, 3};    // omega 1.57 rad/s, |k| = hypot(0.785, 0.785) = 1.11 rad/m
  const DctMode k_out{0.015, 4, 0, 9};     // |k| = 2.36 rad/m > k_max
  const DctMode omega_out{0.01, 12, 2, 3};  // omega = 4.71 rad/s > omega_max
  const double k_max = 2.0, omega_max = 4.0, offset = 0.1;
  const GridRecord shape(nt, ny, nx, dt, dx, dx, float(offset));
  GridRecord all = StandingModes(shape, {in_band, k_out, omega_out});
  const GridRecord want = StandingModes(shape, {in_band});
  const BandLimitReport r = BandLimitEta(&all, k_max, omega_max);
  EXPECT_TRUE(r.applied);
  double max_err = 0;
  for (size_t q = 0; q < all.data.size(); ++q) max_err = std::max(max_err, double(std::abs(all.data[q] - want.data[q])));
  EXPECT_LT(max_err, 1e-6);
  const double ms_in = in_band.a * in_band.a / 8, ms_k = k_out.a * k_out.a / 4, ms_w = omega_out.a * omega_out.a / 8;
  EXPECT_NEAR(r.variance_removed, (ms_k + ms_w) / (ms_in + ms_k + ms_w), 1e-5);
  // q <= 10 of 32 kept (omega_q <= 4.0), and |k| <= 2 of the 16 x 24 wavenumbers
  int k_in = 0;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) k_in += std::hypot(M_PI * i / (nx * dx), M_PI * j / (ny * dx)) <= k_max;
  EXPECT_NEAR(r.coefficients_removed, 1 - (11.0 / nt) * k_in / (ny * nx), 1e-12);
  // A band that holds every coefficient leaves the record as it is; bad bands are errors.
  GridRecord same = want;
  const BandLimitReport none = BandLimitEta(&same, 100, 100);
  EXPECT_FALSE(none.applied);
  EXPECT_EQ(same.data, want.data);
  testing::ExpectError([&] { BandLimitEta(&same, 0, 1); }, {"k_max", "> 0"});
  testing::ExpectError([&] { BandLimitEta(&same, 1, NAN); }, {"omega_max", "> 0"});
  testing::ExpectError([&] { GridRecord one(1, 4, 4, 1, 1, 1); BandLimitEta(&one, 1, 1); }, {"--anti-alias", "2 frames"});
}

// Travelling waves at wavenumbers off the DCT grid: an in-band wave (|k| = 1.7 rad/m, omega =
// 4.08 rad/s), one beyond k_max = 5 rad/m (|k| = 10.8) and one beyond omega_max = 7 rad/s
// (omega = 14). The cut leaves a ringing that decays away from the record ends and grid edges
// (hydro/denoise.h): at >= 3 m and >= 3 s from them, 1 / (pi |k - k_max| d) = 1.8% of the
// k-out wave, 1 / (pi |omega - omega_max| t) = 1.5% of the omega-out one, and (2 / pi) k /
// (k_max^2 d) = 1.4% (space) + (2 / pi) omega / (omega_max^2 t) = 1.8% (time) of the in-band
// wave: 1.4 + 1.8 + 0.9 + 0.8 = 4.9% of the in-band wave's amplitude (the out-of-band waves
// have half of it) on the border of the interior, falling as 1 / d inwards, so as an RMS over
// the interior the filtered record differs from the in-band wave by < 4% (relative RMSE),
// while without the filter the out-of-band waves are 71% of it. Over the whole record the
// variance removed is theirs, (0.01^2 + 0.01^2) / (0.02^2 + 0.01^2 + 0.01^2) = 1/3, to within
// the energy that leaks across the band edge: about 1 / (pi^2 n) of a wave n bins from it
// (tails of 1 / (pi n)), the in-band wave being 12-13 bins (pi / 12.8 rad/m, rad/s) inside in
// k and in omega: 0.8% + 0.8% of its two thirds, so 0.01.
TEST(HydroBandLimit, TravellingWavesOutsideTheBandAreRemoved) {
  const int nt = 128, ny = 48, nx = 64;
  const double dt = 0.1, dx = 0.2, k_max = 5.0, omega_max = 7.0;
  const TravellingWave in_band{0.02, 1.5, 0.8, std::sqrt(kG * std::hypot(1.5, 0.8)), 0.3};
  const std::vector<TravellingWave> out = {{0.01, 10.0, 4.0, 3.0, 1.1}, {0.01, 1.0, -1.2, 14.0, 2.0}};
  const GridRecord shape(nt, ny, nx, dt, dx, dx);
  GridRecord all = TravellingSea(shape, {in_band, out[0], out[1]});
  const GridRecord want = TravellingSea(shape, {in_band});
  all.at(60, 20, 30) = NAN;
  const GridRecord unfiltered = all;
  const BandLimitReport r = BandLimitEta(&all, k_max, omega_max);
  EXPECT_TRUE(std::isnan(all.at(60, 20, 30)));
  const double before = InteriorError(unfiltered, want, 3), after = InteriorError(all, want, 3);
  std::printf("band limit: interior error %.4f -> %.4f, variance removed %.4f, coefficients removed %.3f\n", before,
              after, r.variance_removed, r.coefficients_removed);
  EXPECT_NEAR(before, std::sqrt(2 * 0.01 * 0.01 / (0.02 * 0.02)), 0.02);
  EXPECT_LT(after, 0.04);
  EXPECT_NEAR(r.variance_removed, 1.0 / 3, 0.01);
}

// The Wiener filter after the band limit (the order of `whvs velocity`): the coefficients
// outside the band are 0, so a floor measured over all of them would be ~0 and the filter a
// no-op; told the band, it measures the floor inside it, where the white noise is what it was
// (the DCT is orthonormal up to scale: zeroing some coefficients leaves the others), and finds
// the same 3 mm within 25%, as on the whole record (RemovesWhiteNoiseKeepsWaves).
TEST(HydroDenoise, MeasuresTheNoiseInsideTheBandAfterTheBandLimit) {
  GridRecord noisy = MakeSea(kPlane, 64, 48, 48, 0.25, 0.25);
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0, 0.003);
  for (float& e : noisy.data) e += float(noise(rng));
  const double k_max = 0.8 * M_PI / 0.25, omega_max = 0.8 * M_PI / 0.25;
  BandLimitEta(&noisy, k_max, omega_max);
  GridRecord blind = noisy;
  DenoiseOptions told;
  told.k_max = k_max, told.omega_max = omega_max;
  const DenoiseReport r = DenoiseEta(&noisy, told), rb = DenoiseEta(&blind);
  std::printf("denoise after the band limit: sigma %.4f (told the band), %.2e (not told)\n", r.noise_sigma_m,
              rb.noise_sigma_m);
  EXPECT_TRUE(r.applied);
  EXPECT_NEAR(r.noise_sigma_m, 0.003, 0.00075);
  EXPECT_LT(rb.noise_sigma_m, 0.0005);
  told.k_max = -1;
  testing::ExpectError([&] { DenoiseEta(&noisy, told); }, {"k_max", ">= 0"});
}

// The dispersion-shell filter: a wave on the shell plus white noise (3 mm) keeps the wave and
// loses more noise than the Wiener gain alone; a wave off the shell (omega = 2 sqrt(g k)) is
// removed when the window resolves k well enough to tell it from the shell.
TEST(HydroDenoise, DispersionShellKeepsFreeWavesOnly) {
  const GridRecord clean = MakeSea(kPlane, 256, 48, 48, 0.25, 0.25);
  GridRecord noisy = clean;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, 0.003);
  for (float& e : noisy.data) e += float(noise(rng));
  for (int t = 40; t < 60; ++t)
    for (int j = 20; j < 26; ++j)
      for (int i = 20; i < 26; ++i) noisy.at(t, j, i) = NAN;
  auto rel = [&](const GridRecord& a, const GridRecord& b, bool gaps_only) {
    double e2 = 0, r2 = 0;
    for (size_t q = 0; q < a.data.size(); ++q) {
      if (gaps_only != std::isnan(noisy.data[q])) continue;
      e2 += std::pow(a.data[q] - b.data[q], 2), r2 += double(b.data[q]) * b.data[q];
    }
    return std::sqrt(e2 / r2);
  };
  DenoiseOptions wiener, shell;
  wiener.min_relative_noise = shell.min_relative_noise = 0;
  shell.shell_filter = true;
  shell.current_max = 0;
  GridRecord fw = noisy, fs = noisy;
  DenoiseEta(&fw, wiener);
  const DenoiseReport rs = DenoiseEta(&fs, shell);
  EXPECT_TRUE(std::isnan(fs.at(50, 22, 22)));
  // The gaps' values before they are NaN again: filter a copy whose gaps are tracked apart.
  const double e_noisy = rel(noisy, clean, false), e_wiener = rel(fw, clean, false), e_shell = rel(fs, clean, false);
  std::printf("dispersion shell: eta error %.3f (noisy) -> %.3f (Wiener) -> %.3f (shell), %.3f of the coefficients kept\n",
              e_noisy, e_wiener, e_shell, rs.shell_fraction_kept);
  // Width 8 resolution cells (the default): a travelling wave's DCT leaks along k and omega as
  // 1 / (distance in cells), so a narrower shell cuts the wave itself near the record ends;
  // this one keeps a fifth of the coefficients and loses less than the Wiener gain alone.
  EXPECT_LT(e_shell, 0.8 * e_wiener);
  EXPECT_LT(rs.shell_fraction_kept, 0.25);
  // Off the shell: removed (its DCT leakage onto the shell aside) on a 48 m window, where the
  // shell's half width at k = 0.49 rad/m is sqrt((8 d_omega)^2 + (c_g 8 d_k)^2) = 1.2 rad/s
  // and the wave sits 2.2 rad/s above it (on the 12 m window above the width is 4.7 rad/s).
  GridRecord bound = MakeSea(kPlane, 256, 64, 64, 0.25, 0.75);
  const double w_off = 2.0 * kPlane[0].omega();
  for (int t = 0; t < bound.nt; ++t)
    for (int j = 0; j < bound.ny; ++j)
      for (int i = 0; i < bound.nx; ++i)
        bound.at(t, j, i) = float(0.01 * std::cos(0.45 * i * 0.75 + 0.2 * j * 0.75 - w_off * t * 0.25));
  GridRecord fb = bound;
  DenoiseEta(&fb, shell);
  double e2 = 0, r2 = 0;
  for (size_t q = 0; q < fb.data.size(); ++q) e2 += double(fb.data[q]) * fb.data[q], r2 += double(bound.data[q]) * bound.data[q];
  std::printf("dispersion shell: a wave at 2 omega(k) keeps %.3f of its rms\n", std::sqrt(e2 / r2));
  EXPECT_LT(std::sqrt(e2 / r2), 0.3);
  shell.current_max = -1;
  testing::ExpectError([&] { DenoiseEta(&fb, shell); }, {"--current-max"});
}

TEST(HydroDerivatives, HighPassGain) {
  EXPECT_EQ(HighPassGain(0, 0.1, 4), 0.0);
  EXPECT_NEAR(HighPassGain(0.1, 0.1, 4), 0.5, 1e-12);
  EXPECT_GT(HighPassGain(0.2, 0.1, 4), 0.996);
}

}  // namespace
}  // namespace whvs
