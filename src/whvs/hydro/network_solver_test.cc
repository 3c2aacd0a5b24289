// The network subsurface solver (hydro/network_solver.h) against analytic answers: a deep-water
// plane wave eta = a cos(kx X + ky Y - omega t) with its exact linear velocities
// (u, v, w) = a omega e^{kz} (kx/k cos, ky/k cos, sin), the direct solver on the same data, a
// zero surface, and Laplace's equation. Small grids, few frames, few epochs, fixed seed: seconds.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "whvs/core/test_support.h"
#include "whvs/hydro/direct_solver.h"
#include "whvs/hydro/laplace_check.h"
#include "whvs/hydro/network_solver.h"
#include "whvs/hydro/potential_solver.h"

namespace whvs {
namespace {

// The network solver is registered by the library that builds it.
const bool kNetworkRegistered = (RegisterNetworkPotentialSolver(), true);

constexpr double kG = 9.81;
constexpr double kA = 0.01, kKx = 0.45, kKy = 0.2, kPhase = 0.3;  // |k| = 0.49 rad/m, 0.35 Hz

double K() { return std::hypot(kKx, kKy); }
double Omega() { return std::sqrt(kG * K()); }
double Exact(int comp, double x, double y, double t, double z) {
  const double th = kKx * x + kKy * y - Omega() * t + kPhase, amp = kA * Omega() * std::exp(K() * z);
  return comp == 0 ? amp * kKx / K() * std::cos(th) : comp == 1 ? amp * kKy / K() * std::cos(th) : amp * std::sin(th);
}

// Exact linear surface velocities (z = 0) of the plane wave on an nx x ny grid (spacing dx).
SurfaceVelocity PlaneWaveSurface(int nt, int ny, int nx, double dt, double dx) {
  SurfaceVelocity s;
  s.eta_filled = GridRecord(nt, ny, nx, dt, dx, dx);
  for (int t = 0; t < nt; ++t)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        s.eta_filled.at(t, j, i) = float(kA * std::cos(kKx * i * dx + kKy * j * dx - Omega() * t * dt + kPhase));
  s.missing.assign(s.eta_filled.data.size(), 0);
  s.ux = s.uy = s.uz = s.eta_filled.SameShape();
  for (int t = 0; t < nt; ++t)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        s.ux.at(t, j, i) = float(Exact(0, i * dx, j * dx, t * dt, 0));
        s.uy.at(t, j, i) = float(Exact(1, i * dx, j * dx, t * dt, 0));
        s.uz.at(t, j, i) = float(Exact(2, i * dx, j * dx, t * dt, 0));
      }
  return s;
}

PotentialSolverOptions NetworkOptions() {
  PotentialSolverOptions o;
  o.solver = "network";
  o.fit_level = "mean";  // the exact data are linear-theory values at z = 0
  o.network.epochs = 60;
  o.network.batch_frames = 8;
  o.network.seed = 7;
  return o;
}

// The network against the exact velocities at depth (interior, >= 10 m from the edges, as the
// direct solver's test: the truncated wave's error near the edges is O(|z| / d)) and against
// the direct solver on the same data. Tolerances: the direct solver's (3% to -1 m, 6% at -2 m)
// plus 1%, and 1.5% from the direct solver (the network's remaining training misfit and the
// modes it leaves out, mode_energy = 0.9999 -> ~1%).
TEST(NetworkSolver, PlaneWaveAtDepthMatchesAnalyticAndDirect) {
  const SurfaceVelocity s = PlaneWaveSurface(32, 48, 72, 0.25, 1.0);
  auto net = PotentialSolver::Create(NetworkOptions());
  ASSERT_EQ(net->name(), "network");
  net->Fit(s);
  PotentialSolverOptions d;
  d.fit_level = "mean";
  d.lambda = net->lambda();
  DirectPotentialSolver direct(d);
  direct.Fit(s);
  const nlohmann::json info = net->Details();
  std::printf("network: %s\n", info.dump().c_str());
  EXPECT_EQ(info["seed"].get<unsigned long long>(), 7u);
  EXPECT_EQ(info["epochs"].get<int>(), 60);
  EXPECT_LT(info["final_relative_misfit"].get<double>(), 2e-3);
  const std::vector<double> z = {-0.5, -1, -2};
  double e2[3][3] = {}, r2[3][3] = {}, dd2[3][3] = {};
  std::vector<float> u, v, w, du, dv, dw;
  const int m = 10, nx = s.ux.nx, ny = s.ux.ny;
  for (int t = 0; t < s.ux.nt; t += 3) {
    net->EvaluateFrame(t, z, &u, &v, &w);
    direct.EvaluateFrame(t, z, &du, &dv, &dw);
    for (size_t zi = 0; zi < z.size(); ++zi)
      for (int j = m; j < ny - m; ++j)
        for (int i = m; i < nx - m; ++i) {
          const size_t q = zi * size_t(nx) * ny + size_t(j) * nx + i;
          const float got[3] = {u[q], v[q], w[q]}, dir[3] = {du[q], dv[q], dw[q]};
          for (int c = 0; c < 3; ++c) {
            const double ex = Exact(c, i * 1.0, j * 1.0, t * 0.25, z[zi]);
            e2[zi][c] += std::pow(got[c] - ex, 2), r2[zi][c] += ex * ex;
            dd2[zi][c] += std::pow(got[c] - dir[c], 2);
          }
        }
  }
  for (int zi = 0; zi < 3; ++zi)
    for (int c = 0; c < 3; ++c) {
      const double e = std::sqrt(e2[zi][c] / r2[zi][c]), ed = std::sqrt(dd2[zi][c] / r2[zi][c]);
      std::printf("z=%.1f comp %d: vs exact %.4f, vs direct %.4f\n", z[zi], c, e, ed);
      EXPECT_LT(e, (z[zi] < -1.5 ? 0.06 : 0.03) + 0.01) << " z " << z[zi] << " comp " << c;
      EXPECT_LT(ed, 0.015) << " z " << z[zi] << " comp " << c;
    }
}

// Every mode is harmonic, so the network's Phi satisfies Laplace's equation whatever the
// weights: the second-order finite-difference Laplacian (h = dx = 0.25 m) is zero to the
// stencil's truncation, (k h)^2 / 12 = 0.13% of Phi_zz for the dominant wave (more for the
// shorter modes that represent the truncated wave: 1% is the direct solver's bound).
TEST(NetworkSolver, PotentialSatisfiesLaplace) {
  const SurfaceVelocity s = PlaneWaveSurface(16, 48, 56, 0.25, 0.25);
  PotentialSolverOptions o = NetworkOptions();
  o.network.epochs = 10;
  auto net = PotentialSolver::Create(o);
  net->Fit(s);
  const double ratio = testing::LaplacianToPhiZz(*net, 8, s.ux.nx, s.ux.ny);
  std::printf("laplace: |lap Phi| / |Phi_zz| = %.2e\n", ratio);
  EXPECT_LT(ratio, 0.01);
}

TEST(NetworkSolver, ZeroSurfaceGivesZeroVelocity) {
  SurfaceVelocity s;
  s.eta_filled = GridRecord(12, 10, 14, 0.25, 0.5, 0.5, 0.f);
  s.missing.assign(s.eta_filled.data.size(), 0);
  s.ux = s.uy = s.uz = s.eta_filled;
  PotentialSolverOptions o = NetworkOptions();
  o.fit_level = "eta";
  o.network.epochs = 3;
  auto net = PotentialSolver::Create(o);
  net->Fit(s);
  EXPECT_EQ(net->Details()["modes_kept"].get<int>(), 0);
  std::vector<float> u, v, w;
  net->EvaluateFrame(5, {0, -1}, &u, &v, &w);
  ASSERT_EQ(u.size(), 2u * 10 * 14);
  for (size_t q = 0; q < u.size(); ++q) ASSERT_TRUE(u[q] == 0 && v[q] == 0 && w[q] == 0) << q;
}

TEST(NetworkSolver, Errors) {
  PotentialSolverOptions o = NetworkOptions();
  o.network.epochs = 0;
  testing::ExpectError([&] { PotentialSolver::Create(o); }, {"--net-epochs", ">= 1"});
  o = NetworkOptions();
  o.edge_mode = "blend";
  auto net = PotentialSolver::Create(o);
  testing::ExpectError([&] { net->Fit(PlaneWaveSurface(4, 6, 6, 0.25, 1.0)); }, {"--edge-mode", "direct"});
}

}  // namespace
}  // namespace whvs
