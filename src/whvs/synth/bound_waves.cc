// Second-order bound waves (see bound_waves.h).
//
// DERIVATION. Potential flow, z up, mean level 0, depth h. On z = eta the kinematic and the
// dynamic (Bernoulli) conditions are
//   eta_t + grad_h phi . grad_h eta = phi_z,     phi_t + 1/2 |grad phi|^2 + g eta = 0.
// Their time derivative along the surface combined gives, to second order, on z = eta:
//   phi_tt + g phi_z + d/dt |grad phi|^2 = 0,
// and a Taylor expansion to z = 0 with eta1 = -phi1_t / g gives the second-order problem
//   phi2_tt + g phi2_z = -d/dt |grad phi1|^2 + (1/g) phi1_t d/dz (phi1_tt + g phi1_z)    (z = 0)
//   eta2 = -(1/g) [phi2_t + 1/2 |grad phi1|^2 + eta1 phi1_tz]                           (z = 0).
// The linear field: phi1 = Re sum P_m cosh(k_m (z + h)) / cosh(k_m h) e^{i psi_m},
// P_m = -i g A_m / w_m, w_m^2 = g k_m T_m, T_m = tanh(k_m h) (deep water: T = 1). At z = 0:
//   grad_h phi1 -> i k P,   phi1_z -> k T P,   phi1_t -> -g A,   phi1_tz -> -g k T A,
//   d/dz (phi1_tt + g phi1_z) -> g k^2 (1 - T^2) P   (0 in deep water).
// A product of two real fields Re X Re Y is Re sum_a sum_b 1/2 X_a Y_b e^{i(psi_a + psi_b)}
// over a in the waves and b in the waves and their conjugates (-k, -w, conj A). For one
// ordered pair (a, b), with K = k_a + k_b, Omega = w_a + w_b, everything is A_a A_b times
//   S   = 1/2 (-k_a . k_b + |k_a| |k_b| T_a T_b) (-g^2 / (w_a w_b))       (|grad phi1|^2)
//   q   = Omega S + g^2 |k_b|^2 (1 - T_b^2) / (2 w_b)                      (forcing = i q)
// and the second-order wave solves (-Omega^2 + g |K| tanh(|K| h)) phi2 = i q at z = 0:
//   phi2 = i q / D,  D = g |K| tanh(|K| h) - Omega^2   (never 0 for K != 0: no resonance at second order)
//   eta2 = -(Omega q / D + S / 2) / g + |k_b| T_b / 2.
// Both orders (a, b) and (b, a) bind the same wave, so the kernels are summed over them (once
// for a = b). Checks (bound_waves_test): Stokes' second-order wave in any depth, eta2 =
// k a^2 / 4 cosh kh (2 + cosh 2kh) / sinh^3 kh, phi2 = 3/8 w a^2 cosh 2k(z+h) / sinh^4 kh;
// deep water collinear: sum (k_a + k_b) / 2, set-down -|k_a - k_b| / 2, phi2 of the sum = 0;
// and the free-surface conditions of a directional finite-depth sea satisfied to third order.
#include "whvs/synth/bound_waves.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include "whvs/core/error.h"

namespace whvs {
namespace {

double Tanh(double kh, bool deep) { return deep ? 1.0 : std::tanh(kh); }

// S and q of the ordered pair (a, b) (header comment), without the amplitudes.
void OrderedTerms(double kax, double kay, double wa, double kbx, double kby, double wb, double depth, double g,
                  double* s, double* q_ab, double* q_ba) {
  const bool deep = !(depth > 0) || !std::isfinite(depth);
  const double ka = std::hypot(kax, kay), kb = std::hypot(kbx, kby);
  const double ta = Tanh(ka * depth, deep), tb = Tanh(kb * depth, deep);
  const double omega = wa + wb;
  *s = 0.5 * (-(kax * kbx + kay * kby) + ka * kb * ta * tb) * (-g * g / (wa * wb));
  *q_ab = omega * *s + g * g * kb * kb * (1 - tb * tb) / (2 * wb);
  *q_ba = omega * *s + g * g * ka * ka * (1 - ta * ta) / (2 * wa);
}

}  // namespace

BoundWaves::Kernel BoundWaves::PairKernel(double kax, double kay, double wa, double kbx, double kby, double wb,
                                          bool same, double depth, double g) {
  Kernel r;
  const bool deep = !(depth > 0) || !std::isfinite(depth);
  const double Kx = kax + kbx, Ky = kay + kby, K = std::hypot(Kx, Ky), omega = wa + wb;
  const double ka = std::hypot(kax, kay), kb = std::hypot(kbx, kby);
  if (!(K > 1e-12 * (ka + kb))) return r;  // mean terms
  const double D = g * K * Tanh(K * depth, deep) - omega * omega;
  if (!(std::abs(D) > 1e-12 * g * K)) return r;
  double s, q_ab, q_ba;
  OrderedTerms(kax, kay, wa, kbx, kby, wb, depth, g, &s, &q_ab, &q_ba);
  const double ta = Tanh(ka * depth, deep), tb = Tanh(kb * depth, deep);
  const double q = same ? q_ab : q_ab + q_ba;
  const double s_sum = same ? s : 2 * s;
  const double tail = same ? 0.5 * kb * tb : 0.5 * (kb * tb + ka * ta);
  r.phi = q / D;
  r.eta = -(omega * r.phi + 0.5 * s_sum) / g + tail;
  r.ok = true;
  return r;
}

BoundWaves::BoundWaves(const std::vector<FreeWave>& waves, int64_t half_n, const BoundWaveOptions& o)
    : depth_(o.depth) {
  WHVS_CHECK(o.max_waves >= 1 && o.max_waves <= 65535, "sea.second_order_waves: must be in [1, 65535], got ",
             o.max_waves);
  WHVS_CHECK(o.g > 0 && half_n >= 2, "BoundWaves: need g > 0 and a lattice of >= 4 cells, got g = ", o.g,
             ", half_n = ", half_n);
  // The most energetic waves (ties: lattice order, so the choice is reproducible).
  std::vector<int> order(waves.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return std::norm(waves[a].a) > std::norm(waves[b].a); });
  double total = 0, kept = 0;
  for (const FreeWave& w : waves) total += std::norm(w.a);
  const size_t n = std::min(order.size(), static_cast<size_t>(o.max_waves));
  for (size_t i = 0; i < n; ++i) {
    waves_.push_back(waves[order[i]]);
    kept += std::norm(waves[order[i]].a);
  }
  retained_ = total > 0 ? kept / total : 1.0;

  CellIndex cell_of;
  sum_.resize(n * (n + 1) / 2);
  diff_.resize(n * (n + 1) / 2);
  size_t q = 0;
  for (size_t m = 0; m < n; ++m)
    for (size_t j = m; j < n; ++j, ++q) {
      sum_[q] = MakePair(m, j, +1, half_n, o, &cell_of);
      diff_[q] = j > m ? MakePair(m, j, -1, half_n, o, &cell_of) : Pair{-1, 0, 0};
      pairs_kept_ += (sum_[q].cell >= 0) + (diff_[q].cell >= 0);
    }
}

BoundWaves::Pair BoundWaves::MakePair(size_t m, size_t j, int sign, int64_t half_n, const BoundWaveOptions& o,
                                      CellIndex* cell_of) {
  const Pair none{-1, 0, 0};
  const FreeWave& a = waves_[m];
  const FreeWave& b = waves_[j];
  const int64_t ix = a.ix + sign * b.ix, iy = a.iy + sign * b.iy;
  if (std::abs(ix) >= half_n || std::abs(iy) >= half_n) return none;  // beyond the lattice's Nyquist
  const double Kx = a.kx + sign * b.kx, Ky = a.ky + sign * b.ky, omega = a.omega + sign * b.omega;
  if (std::hypot(Kx, Ky) > o.k_max || std::abs(omega) > o.omega_max) return none;
  const Kernel k =
      PairKernel(a.kx, a.ky, a.omega, sign * b.kx, sign * b.ky, sign * b.omega, m == j && sign > 0, o.depth, o.g);
  if (!k.ok) return none;
  auto it = cell_of->find({ix, iy});
  if (it == cell_of->end()) {
    it = cell_of->emplace(std::make_pair(ix, iy), static_cast<int32_t>(cells_.size())).first;
    cells_.push_back({ix, iy, Kx, Ky});
  }
  return {it->second, static_cast<float>(k.eta), static_cast<float>(k.phi)};
}

namespace {

// Complex product without libgcc's NaN-careful __mulsc3 (finite data only).
inline std::complex<float> Mul(std::complex<float> a, std::complex<float> b) {
  return {a.real() * b.real() - a.imag() * b.imag(), a.real() * b.imag() + a.imag() * b.real()};
}

// Adds the terms of one bound wave (kernels p, product of the phasors prod, frequency omega)
// to acc (3 per cell: eta, eta_t, phi).
template <typename Pair>
inline void AddTerm(const Pair& p, std::complex<float> prod, float omega, std::complex<float>* acc) {
  const std::complex<float> e = p.eta * prod;
  acc[3 * p.cell] += e;
  acc[3 * p.cell + 1] += std::complex<float>(omega * e.imag(), -omega * e.real());      // d/dt: -i Omega
  acc[3 * p.cell + 2] += std::complex<float>(-p.phi * prod.imag(), p.phi * prod.real());  // phi2 = i K_phi A A
}

}  // namespace

void BoundWaves::Evaluate(double t, BoundSpectra* out) const {
  const size_t nc = cells_.size();
  std::vector<std::complex<float>> b(waves_.size());
  for (size_t m = 0; m < waves_.size(); ++m)
    b[m] = std::complex<float>(waves_[m].a * std::exp(std::complex<double>(0, -waves_[m].omega * t)));
  out->eta.assign(nc, 0.0f);
  out->eta_t.assign(nc, 0.0f);
  out->phi.assign(nc, 0.0f);
  const size_t n = waves_.size();
  const int threads = n * n > 400000 ? omp_get_max_threads() : 1;
  std::vector<std::vector<std::complex<float>>> acc(threads, std::vector<std::complex<float>>(3 * nc));
#pragma omp parallel for schedule(dynamic, 16) num_threads(threads)
  for (int64_t m = 0; m < static_cast<int64_t>(n); ++m) {
    std::complex<float>* a = acc[omp_get_thread_num()].data();
    const size_t row = m * n - m * (m - 1) / 2;  // first pair (m, m)
    const float wm = static_cast<float>(waves_[m].omega);
    for (size_t j = m; j < n; ++j) {
      const Pair& ps = sum_[row + j - m];
      const Pair& pd = diff_[row + j - m];
      const float wj = static_cast<float>(waves_[j].omega);
      if (ps.cell >= 0) AddTerm(ps, Mul(b[m], b[j]), wm + wj, a);
      if (pd.cell >= 0) AddTerm(pd, Mul(b[m], std::conj(b[j])), wm - wj, a);
    }
  }
  for (const auto& a : acc)
    for (size_t c = 0; c < nc; ++c) {
      out->eta[c] += a[3 * c];
      out->eta_t[c] += a[3 * c + 1];
      out->phi[c] += a[3 * c + 2];
    }
}

}  // namespace whvs
