#include "whvs/waves/resolved_band.h"

#include <algorithm>
#include <cmath>

#include "whvs/core/error.h"

namespace whvs {
namespace {

constexpr double kPi = 3.14159265358979323846;

// k of omega^2 = g k tanh(k h) (h <= 0: deep water), by Newton's method from the deep-water k.
double FreeWaveNumber(double omega, double depth, double g) {
  double k = omega * omega / g;
  if (!(depth > 0) || !std::isfinite(depth)) return k;
  k = std::max(k, omega / std::sqrt(g * depth));  // shallow-water start: above the root
  for (int i = 0; i < 60; ++i) {
    const double t = std::tanh(k * depth);
    const double f = g * k * t - omega * omega;
    const double df = g * (t + k * depth * (1 - t * t));
    const double step = f / df;
    k -= step;
    if (std::abs(step) < 1e-13 * k) break;
  }
  return k;
}

}  // namespace

double ResolvedBand::f_max_hz() const { return omega_max / (2 * kPi); }

ResolvedBand ResolvedBandOf(double dx, double dy, double dt, double depth, double fraction, double g) {
  WHVS_CHECK(std::isfinite(dx) && dx > 0 && std::isfinite(dy) && dy > 0, "resolved band: grid spacing must be > 0 m, got dx = ",
             dx, ", dy = ", dy);
  WHVS_CHECK(std::isfinite(dt) && dt > 0, "resolved band: frame interval must be > 0 s, got ", dt);
  WHVS_CHECK(std::isfinite(fraction) && fraction > 0 && fraction <= 1,
             "resolved band: fraction of the Nyquist limits must be in (0, 1], got ", fraction);
  ResolvedBand b;
  b.fraction = fraction;
  b.omega_max = fraction * kPi / dt;
  b.k_max = std::min(fraction * kPi / std::max(dx, dy), FreeWaveNumber(b.omega_max, depth, g));
  return b;
}

}  // namespace whvs
