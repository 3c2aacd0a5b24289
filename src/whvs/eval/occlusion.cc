#include "whvs/eval/occlusion.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>

#include "whvs/core/error.h"

namespace whvs {

AreaError CompareOver(const std::vector<float>& estimate, const std::vector<float>& reference,
                      const std::vector<uint8_t>& select) {
  WHVS_CHECK(estimate.size() == reference.size() && select.size() == reference.size(),
             "CompareOver: estimate (", estimate.size(), "), reference (", reference.size(), ") and selection (",
             select.size(), ") differ in length");
  AreaError e;
  double sum_abs = 0, sum_sq = 0, sum = 0;
  for (size_t i = 0; i < reference.size(); ++i) {
    if (!select[i] || !std::isfinite(reference[i])) continue;
    ++e.selected;
    if (!std::isfinite(estimate[i])) continue;
    const double d = double(estimate[i]) - double(reference[i]);
    ++e.samples;
    sum_abs += std::fabs(d);
    sum_sq += d * d;
    sum += d;
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  e.mean_abs = e.samples ? sum_abs / e.samples : nan;
  e.rmse = e.samples ? std::sqrt(sum_sq / e.samples) : nan;
  e.bias = e.samples ? sum / e.samples : nan;
  e.coverage = e.selected ? double(e.samples) / e.selected : nan;
  return e;
}

long FillHolesHarmonic(float* field, int ny, int nx, const uint8_t* domain, double tolerance, int max_sweeps) {
  WHVS_CHECK(ny > 0 && nx > 0, "FillHolesHarmonic: empty grid ", ny, " x ", nx);
  WHVS_CHECK(tolerance > 0 && max_sweeps > 0, "FillHolesHarmonic: tolerance and max_sweeps must be > 0");
  const size_t n = size_t(ny) * nx;
  // 0: not an unknown, 1: unknown not yet reached, 2: unknown with a value.
  std::vector<uint8_t> state(n, 0);
  std::deque<size_t> queue;
  for (size_t i = 0; i < n; ++i) {
    if (!domain[i]) continue;
    if (std::isfinite(field[i])) {
      queue.push_back(i);
    } else {
      state[i] = 1;
    }
  }
  // Initial guess: breadth-first from the finite nodes, each reached node the mean of the
  // neighbours that already have a value (nodes never reached keep NaN).
  const int di[4] = {-1, 1, 0, 0}, dj[4] = {0, 0, -1, 1};
  std::vector<size_t> unknowns;
  while (!queue.empty()) {
    const size_t q = queue.front();
    queue.pop_front();
    const int i = int(q / nx), j = int(q % nx);
    for (int k = 0; k < 4; ++k) {
      const int a = i + di[k], b = j + dj[k];
      if (a < 0 || a >= ny || b < 0 || b >= nx) continue;
      const size_t p = size_t(a) * nx + b;
      if (state[p] != 1) continue;
      double s = 0;
      int c = 0;
      for (int m = 0; m < 4; ++m) {
        const int a2 = a + di[m], b2 = b + dj[m];
        if (a2 < 0 || a2 >= ny || b2 < 0 || b2 >= nx) continue;
        const size_t r = size_t(a2) * nx + b2;
        if (domain[r] && std::isfinite(field[r])) s += field[r], ++c;
      }
      field[p] = float(s / c);  // c >= 1: q is a neighbour with a value
      state[p] = 2;
      unknowns.push_back(p);
      queue.push_back(p);
    }
  }
  if (unknowns.empty()) return 0;
  // SOR sweeps over the unknowns (in raster order for Gauss-Seidel locality).
  std::sort(unknowns.begin(), unknowns.end());
  const double omega = 1.9;
  for (int sweep = 0; sweep < max_sweeps; ++sweep) {
    double max_change = 0;
    for (const size_t p : unknowns) {
      const int i = int(p / nx), j = int(p % nx);
      double s = 0;
      int c = 0;
      for (int k = 0; k < 4; ++k) {
        const int a = i + di[k], b = j + dj[k];
        if (a < 0 || a >= ny || b < 0 || b >= nx) continue;
        const size_t r = size_t(a) * nx + b;
        if (domain[r]) s += field[r], ++c;
      }
      const double target = s / c;
      const double change = omega * (target - field[p]);
      field[p] = float(field[p] + change);
      max_change = std::max(max_change, std::fabs(change));
    }
    if (max_change < tolerance) break;
  }
  return long(unknowns.size());
}

}  // namespace whvs
