// The acceptance check on a synthetic sea like A1 (directional JONSWAP, Hs 0.45 m,
// fp 0.35 Hz), from ground-truth eta, against the exact linear velocities of SeaSurface.
// The sea holds wavenumbers up to 4 rad/m only, on one 100 m / 256^2 cascade: that is what a
// 0.5 m grid (Nyquist 6.3 rad/m) sampled at 4 Hz (Nyquist 16 rad/m) resolves; shorter waves
// exist in images but cannot be in a gridded eta, so no method could return their velocities.
// Record: 64 x 64 cells at 0.5 m (32 m square), 512 frames at 4 Hz (128 s, ~45 peak periods).
//
// The truth is linear theory (velocities at fixed z, the "surface" value at z = 0), so the
// check runs the surface velocities in linear mode (U_z = d eta/dt, U = grad ∫ -g eta dt) and
// the fit at z = 0; the nonlinear Eqs. (1)-(3) differ from linear theory by O(slope), which is
// printed (and reported in the README) but is physics, not error.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "whvs/hydro/direct_solver.h"
#include "whvs/hydro/surface_velocity.h"
#include "whvs/synth/scene.h"
#include "whvs/synth/sea_surface.h"

namespace whvs {
namespace {

struct Truth {
  GridRecord eta;
  std::vector<GridRecord> uvw;  // 3 per depth: u, v, w
  std::vector<double> z;
};

Truth MakeA1Like(int nt, int n, double dx) {
  SeaOptions so = ScenePreset("A1").sea;
  so.k_cutoff = 2.5;
  so.cascades = {{128.0, 256, 0.0, 2.5, 0.0}};
  SeaSurface sea(so);
  Truth tr;
  tr.z = {0.0, -0.5, -1.0, -2.0};
  const double dt = 0.25, x0 = 10, y0 = -0.5 * n * dx;
  tr.eta = GridRecord(nt, n, n, dt, dx, dx);
  tr.uvw.assign(3 * tr.z.size(), tr.eta.SameShape());
  for (int t = 0; t < nt; ++t) {
    sea.SetTime(t * dt);
    sea.PrepareVelocities(tr.z);
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        tr.eta.at(t, j, i) = float(sea.Height(x0 + i * dx, y0 + j * dx));
        for (size_t zi = 0; zi < tr.z.size(); ++zi) {
          const Velocity v = sea.EvaluateVelocity(x0 + i * dx, y0 + j * dx, tr.z[zi]);
          tr.uvw[3 * zi].at(t, j, i) = float(v.u);
          tr.uvw[3 * zi + 1].at(t, j, i) = float(v.v);
          tr.uvw[3 * zi + 2].at(t, j, i) = float(v.w);
        }
      }
  }
  return tr;
}

// Relative RMSE over cells at least `margin` cells from the grid edges.
double Rel(const GridRecord& a, const GridRecord& b, int margin = 0) {
  double e2 = 0, r2 = 0;
  for (int t = 0; t < a.nt; ++t)
    for (int j = margin; j < a.ny - margin; ++j)
      for (int i = margin; i < a.nx - margin; ++i)
        e2 += std::pow(a.at(t, j, i) - b.at(t, j, i), 2), r2 += std::pow(b.at(t, j, i), 2);
  return std::sqrt(e2 / r2);
}

TEST(HydroSyntheticSea, A1LikeSurfaceAndDepth) {
  const Truth tr = MakeA1Like(256, 64, 1.0);
  for (const std::string scheme : {"spectral", "paper"})
    for (bool nonlinear : {false, true}) {
      SurfaceVelocityOptions o;
      o.SetScheme(scheme);
      o.nonlinear = nonlinear;
      const SurfaceVelocity s = ComputeSurfaceVelocity(tr.eta, o);
      const double surf[3] = {Rel(s.ux, tr.uvw[0]), Rel(s.uy, tr.uvw[1]), Rel(s.uz, tr.uvw[2])};
      std::printf("%s %s surface: Ux %.3f Uy %.3f Uz %.3f (fc %.3f Hz, fp %.3f Hz)\n", scheme.c_str(),
                  nonlinear ? "nonlinear" : "linear", surf[0], surf[1], surf[2], s.cutoff_hz, s.peak_hz);
      if (nonlinear) continue;  // printed for the record: differs from linear theory by O(slope)
      if (scheme == "paper") {
        EXPECT_GT(surf[2], 0.10);  // the paper's backward three-point difference misses at 4 Hz
        continue;
      }
      for (int c = 0; c < 3; ++c) EXPECT_LT(surf[c], 0.10) << "surface component " << c;
      PotentialSolverOptions po;
      po.fit_level = "mean";
      auto solver = PotentialSolver::Create(po);
      solver->Fit(s);
      std::vector<GridRecord> rec(9, tr.eta.SameShape());
      std::vector<float> u, v, w;
      const std::vector<double> depths(tr.z.begin() + 1, tr.z.end());
      const size_t fs = tr.eta.frame_size();
      for (int t = 0; t < tr.eta.nt; ++t) {
        solver->EvaluateFrame(t, depths, &u, &v, &w);
        for (size_t zi = 0; zi < depths.size(); ++zi) {
          std::copy(u.begin() + zi * fs, u.begin() + (zi + 1) * fs, rec[3 * zi].frame(t));
          std::copy(v.begin() + zi * fs, v.begin() + (zi + 1) * fs, rec[3 * zi + 1].frame(t));
          std::copy(w.begin() + zi * fs, w.begin() + (zi + 1) * fs, rec[3 * zi + 2].frame(t));
        }
      }
      // Interior: >= 8 m from the edges. Below a point at distance d from the edge of the
      // observed window the field depends on the (unobserved) surface outside it with a weight
      // ~|z| / (pi d) (half-space Poisson kernel), so the edges are the limit of any method.
      const int margin = 8;
      auto rms = [&](const GridRecord& f) {
        double s2 = 0;
        for (float x : f.data) s2 += double(x) * x;
        return std::sqrt(s2 / f.data.size());
      };
      for (size_t zi = 0; zi < depths.size(); ++zi) {
        double e[3], ei[3];
        for (int c = 0; c < 3; ++c) {
          e[c] = Rel(rec[3 * zi + c], tr.uvw[3 * (zi + 1) + c]);
          ei[c] = Rel(rec[3 * zi + c], tr.uvw[3 * (zi + 1) + c], margin);
        }
        std::printf("  z %.1f: all u %.3f v %.3f w %.3f; interior u %.3f v %.3f w %.3f (lambda %.3g)\n", depths[zi], e[0],
                    e[1], e[2], ei[0], ei[1], ei[2], solver->lambda());
        for (int c = 0; c < 3; ++c) EXPECT_LT(ei[c], 0.15) << "interior z " << depths[zi] << " c " << c;
        EXPECT_LT(e[2], 0.15) << "w, whole grid, z " << depths[zi];
        // decay with depth: rms(w(z)) / rms(w(0)) as in the truth (the spectrum's e^{kz} mix)
        const double got = rms(rec[3 * zi + 2]) / rms(s.uz), want = rms(tr.uvw[3 * (zi + 1) + 2]) / rms(tr.uvw[2]);
        std::printf("    decay of rms w: %.3f (truth %.3f, e^{k_p z} = %.3f)\n", got, want,
                    std::exp(std::pow(2 * M_PI * 0.35, 2) / 9.81 * depths[zi]));
        EXPECT_NEAR(got, want, 0.05 * want);
      }
    }
}

}  // namespace
}  // namespace whvs
