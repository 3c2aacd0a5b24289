// Second-order bound waves of a sea of free waves on one periodic lattice (a cascade of
// sea_surface.h): the elevation eta2, its time derivative and the second-order velocity
// potential phi2, for any directional spreading and any depth (the perturbation expansion of
// Longuet-Higgins & Stewart, Sharma & Dean, derived again here; see bound_waves.cc).
//
// With eta1 = Re sum_m A_m e^{i psi_m}, psi_m = k_m . x - w_m t, every pair of free waves
// (m, n) binds a sum wave (k_m + k_n, w_m + w_n) and a difference wave (k_m - k_n, w_m - w_n):
//   eta2 = Re sum K_eta(m, n) A_m A_n e^{i (psi_m + psi_n)} + K_eta(m, -n) A_m conj(A_n) e^{i (psi_m - psi_n)}
//   phi2 = Re i sum K_phi(...) (same products) cosh(|K| (z + h)) / cosh(|K| h),   K = k_m +- k_n
// with real kernels. The pair sum costs N^2, so only the `max_waves` most energetic free
// waves interact (the rest stay linear); `retained_variance_fraction` says how much of the
// free waves' variance that is. Bound waves with |K| > k_max or |Omega| > omega_max are left
// out (the band of a band-limited truth); the mean (K = 0) terms are left out, so the mean
// level stays 0 and there is no mean current.
#pragma once

#include <complex>
#include <cstdint>
#include <limits>
#include <map>
#include <utility>
#include <vector>

namespace whvs {

struct FreeWave {
  int64_t ix = 0, iy = 0;      // lattice indices: k_grid = dk (ix, iy)
  double kx = 0, ky = 0;       // wavenumber in the sea frame, rad/m
  double omega = 0;            // rad/s, > 0
  std::complex<double> a;      // complex amplitude at t = 0, m
};

struct BoundWaveOptions {
  int max_waves = 3000;        // the most energetic free waves that interact, [1, 65535]
  double depth = 0;            // water depth, m; <= 0 or infinite: deep water
  double g = 9.81;             // m s-2
  double k_max = std::numeric_limits<double>::infinity();      // bound waves kept: |K| <= k_max
  double omega_max = std::numeric_limits<double>::infinity();  // and |Omega| <= omega_max
};

// One lattice cell that bound waves fall in, K = k_m +- k_n.
struct BoundCell {
  int64_t ix = 0, iy = 0;      // lattice indices (any sign; |ix|, |iy| < lattice n / 2)
  double kx = 0, ky = 0;       // sea frame, rad/m
};

// One-sided coefficients of the cells at one time: a field f = Re sum_c f[c] e^{i K_c . x}.
struct BoundSpectra {
  std::vector<std::complex<float>> eta, eta_t, phi;  // eta2, d eta2 / dt, phi2 at z = 0
};

class BoundWaves {
 public:
  // `waves`: the free waves of one lattice; `half_n`: bound cells need |ix|, |iy| < half_n
  // (others, beyond the lattice's Nyquist, are dropped). Throws whvs::Error on bad options.
  BoundWaves(const std::vector<FreeWave>& waves, int64_t half_n, const BoundWaveOptions& options);

  void Evaluate(double t, BoundSpectra* out) const;
  const std::vector<BoundCell>& cells() const { return cells_; }
  double retained_variance_fraction() const { return retained_; }
  size_t pair_count() const { return pairs_kept_; }
  double depth() const { return depth_; }

  // The kernels of one ordered-or-symmetric pair, for tests: eta2 and phi2(z = 0) coefficients
  // of A_a A_b e^{i((k_a + k_b) . x - (w_a + w_b) t)} for the waves a and b (b may be the
  // conjugate of a wave: -k, -w), summed over both orders when a != b.
  struct Kernel {
    double eta = 0, phi = 0;   // eta2 = Re eta A_a A_b e^{...}, phi2 = Re i phi A_a A_b e^{...}
    bool ok = false;           // false: K = 0 (mean terms) or a degenerate denominator
  };
  static Kernel PairKernel(double kax, double kay, double wa, double kbx, double kby, double wb, bool same,
                           double depth, double g);

 private:
  // One bound wave of the pair (m, j), j >= m, stored in row order of the triangle m <= j
  // (row m starts at m N - m (m - 1) / 2); cell < 0: left out.
  struct Pair {
    int32_t cell;
    float eta, phi;
  };
  using CellIndex = std::map<std::pair<int64_t, int64_t>, int32_t>;
  // The bound waves of waves_[m] and (sign = +1) waves_[j] or (-1) its conjugate, if kept.
  Pair MakePair(size_t m, size_t j, int sign, int64_t half_n, const BoundWaveOptions& o, CellIndex* cell_of);

  std::vector<FreeWave> waves_;        // the interacting waves
  std::vector<BoundCell> cells_;
  std::vector<Pair> sum_, diff_;       // sum: A_m A_j; difference: A_m conj(A_j)
  size_t pairs_kept_ = 0;
  double retained_ = 0, depth_ = 0;
};

}  // namespace whvs
