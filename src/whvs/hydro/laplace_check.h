// Test helper (include from *_test.cc only): how far a fitted potential is from harmonic.
// The 7-point finite-difference Laplacian of Φ at z = -1 m (levels -1 ± h), rms over the cells
// at least `margin` from the grid edges, relative to the rms of Φ_zz. Every mode of Eq. 4 is
// harmonic, so what remains is the stencil's truncation error (~(kh)²/12).
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

#include "whvs/hydro/potential_solver.h"

namespace whvs::testing {

inline double LaplacianToPhiZz(const PotentialSolver& solver, int t, int nx, int ny, double h = 0.25,
                               int margin = 8) {
  std::vector<float> phi;
  solver.EvaluatePotential(t, {-1 + h, -1, -1 - h}, &phi);
  auto P = [&](int zi, int j, int i) { return double(phi[size_t(zi) * ny * nx + size_t(j) * nx + i]); };
  double lap2 = 0, zz2 = 0;
  for (int j = margin; j < ny - margin; ++j)
    for (int i = margin; i < nx - margin; ++i) {
      const double pxx = (P(1, j, i + 1) - 2 * P(1, j, i) + P(1, j, i - 1)) / (h * h);
      const double pyy = (P(1, j + 1, i) - 2 * P(1, j, i) + P(1, j - 1, i)) / (h * h);
      const double pzz = (P(0, j, i) - 2 * P(1, j, i) + P(2, j, i)) / (h * h);
      lap2 += std::pow(pxx + pyy + pzz, 2), zz2 += pzz * pzz;
    }
  return std::sqrt(lap2 / zz2);
}

}  // namespace whvs::testing
