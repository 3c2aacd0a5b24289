#include "whvs/synth/bound_waves.h"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <vector>

#include "whvs/synth/spectrum.h"

namespace whvs {
namespace {

using cd = std::complex<double>;
constexpr double kG = 9.81;

// Stokes' second-order wave in depth h: eta2 = k a^2 / 4 cosh kh (2 + cosh 2kh) / sinh^3 kh
// cos 2 psi and phi2 = 3/8 w a^2 cosh 2k(z+h) / sinh^4 kh sin 2 psi; with phi2 = Re i K_phi
// A^2 e^{2 i psi}, K_phi = -3/8 w cosh 2kh / sinh^4 kh at z = 0.
TEST(BoundWaves, StokesInFiniteDepth) {
  for (const double kh : {0.5, 1.0, 2.0, 4.0}) {
    const double k = 0.3, h = kh / k, w = DispersionOmega(k, h);
    const BoundWaves::Kernel r = BoundWaves::PairKernel(k, 0, w, k, 0, w, true, h, kG);
    ASSERT_TRUE(r.ok);
    const double eta = k / 4 * std::cosh(kh) * (2 + std::cosh(2 * kh)) / std::pow(std::sinh(kh), 3);
    const double phi = -3.0 / 8 * w * std::cosh(2 * kh) / std::pow(std::sinh(kh), 4);
    EXPECT_NEAR(r.eta, eta, 1e-12 * eta) << "kh = " << kh;
    EXPECT_NEAR(r.phi, phi, 1e-12 * std::abs(phi)) << "kh = " << kh;
  }
  // Deep water: 1/2 k a^2 cos 2 psi and no second-order potential.
  const BoundWaves::Kernel deep = BoundWaves::PairKernel(0.3, 0, std::sqrt(kG * 0.3), 0.3, 0, std::sqrt(kG * 0.3),
                                                         true, 0, kG);
  EXPECT_NEAR(deep.eta, 0.15, 1e-12);
  EXPECT_NEAR(deep.phi, 0.0, 1e-12);
}

// Deep water, collinear (Longuet-Higgins 1963): sum (k_a + k_b) / 2 without a potential,
// difference (set-down) -|k_a - k_b| / 2 with the potential i sqrt(g k_a) (k_a > k_b).
TEST(BoundWaves, DeepCollinearPair) {
  const double ka = 0.5, kb = 0.3, wa = std::sqrt(kG * ka), wb = std::sqrt(kG * kb);
  const BoundWaves::Kernel s = BoundWaves::PairKernel(ka, 0, wa, kb, 0, wb, false, 0, kG);
  EXPECT_NEAR(s.eta, 0.5 * (ka + kb), 1e-12);
  EXPECT_NEAR(s.phi, 0.0, 1e-12);
  const BoundWaves::Kernel d = BoundWaves::PairKernel(ka, 0, wa, -kb, 0, -wb, false, 0, kG);
  EXPECT_NEAR(d.eta, -0.5 * (ka - kb), 1e-12);
  EXPECT_NEAR(d.phi, std::sqrt(kG * ka), 1e-12);
  // Mean terms (a wave with its own conjugate) are not bound waves.
  EXPECT_FALSE(BoundWaves::PairKernel(ka, 0, wa, -ka, 0, -wa, false, 0, kG).ok);
}

// A directional sea of a few waves in finite depth, summed directly (no lattice): eta, phi and
// their derivatives at (x, y, z, t).
struct Field {
  double eta = 0, eta_t = 0, eta_x = 0, eta_y = 0;
  double phi_t = 0, u = 0, v = 0, w = 0;  // at (x, y, z)
};

struct Wave {
  double kx, ky, w;
  cd a;
};

// Adds Re c e^{i(K.x - W t)} profile(z) and its derivatives (phi: cosh profile; eta: none).
void AddTerm(cd c, double kx, double ky, double w, double x, double y, double z, double t, double h, bool potential,
             Field* f) {
  const double K = std::hypot(kx, ky);
  const cd e = c * std::exp(cd(0, kx * x + ky * y - w * t));
  if (!potential) {
    f->eta += e.real();
    f->eta_t += (cd(0, -w) * e).real();
    f->eta_x += (cd(0, kx) * e).real();
    f->eta_y += (cd(0, ky) * e).real();
    return;
  }
  const double fc = std::cosh(K * (z + h)) / std::cosh(K * h), fs = std::sinh(K * (z + h)) / std::cosh(K * h);
  f->phi_t += (cd(0, -w) * e).real() * fc;
  f->u += (cd(0, kx) * e).real() * fc;
  f->v += (cd(0, ky) * e).real() * fc;
  f->w += e.real() * K * fs;
}

Field Evaluate(const std::vector<Wave>& waves, double x, double y, double z, double t, double h, bool second) {
  Field f;
  for (const Wave& a : waves) {
    AddTerm(a.a, a.kx, a.ky, a.w, x, y, z, t, h, false, &f);
    AddTerm(cd(0, -kG / a.w) * a.a, a.kx, a.ky, a.w, x, y, z, t, h, true, &f);  // P = -i g A / w
  }
  if (!second) return f;
  for (size_t m = 0; m < waves.size(); ++m)
    for (size_t n = m; n < waves.size(); ++n)
      for (const int sign : {+1, -1}) {
        if (sign < 0 && n == m) continue;
        const Wave& a = waves[m];
        const Wave& b = waves[n];
        const BoundWaves::Kernel k =
            BoundWaves::PairKernel(a.kx, a.ky, a.w, sign * b.kx, sign * b.ky, sign * b.w, n == m, h, kG);
        if (!k.ok) continue;
        const cd ab = a.a * (sign > 0 ? b.a : std::conj(b.a));
        const double kx = a.kx + sign * b.kx, ky = a.ky + sign * b.ky, w = a.w + sign * b.w;
        AddTerm(k.eta * ab, kx, ky, w, x, y, z, t, h, false, &f);
        AddTerm(cd(0, k.phi) * ab, kx, ky, w, x, y, z, t, h, true, &f);
      }
  return f;
}

// Largest residuals of the exact kinematic and dynamic conditions on z = eta over a set of
// points (the dynamic one about its value at the first point: the mean terms left out are a
// constant there).
void Residuals(const std::vector<Wave>& waves, double h, bool second, double* kinematic, double* dynamic) {
  *kinematic = *dynamic = 0;
  double d0 = 0;
  for (int i = 0; i < 40; ++i) {
    const double x = 3.7 * i - 40, y = 2.3 * ((i * 7) % 13) - 15, t = 0.37 * i;
    const double eta = Evaluate(waves, x, y, 0, t, h, second).eta;
    const Field f = Evaluate(waves, x, y, eta, t, h, second);
    const double rk = f.eta_t + f.u * f.eta_x + f.v * f.eta_y - f.w;
    const double rd = f.phi_t + 0.5 * (f.u * f.u + f.v * f.v + f.w * f.w) + kG * f.eta;
    if (i == 0) d0 = rd;
    *kinematic = std::max(*kinematic, std::abs(rk));
    *dynamic = std::max(*dynamic, std::abs(rd - d0));
  }
}

// With the bound waves the free-surface conditions hold to third order in steepness: halving
// the amplitudes divides the residuals by ~8 (by ~4 for the linear sea alone).
TEST(BoundWaves, FreeSurfaceConditionsToThirdOrder) {
  const double h = 6.0;
  const double dirs[4] = {0.0, 0.5, -0.8, 2.6};
  const double ks[4] = {0.35, 0.5, 0.28, 0.6};
  const double amps[4] = {0.05, 0.03, 0.04, 0.02};
  for (const bool second : {true, false}) {
    double rk[2], rd[2];
    for (int s = 0; s < 2; ++s) {
      std::vector<Wave> waves;
      for (int i = 0; i < 4; ++i) {
        const double k = ks[i];
        waves.push_back({k * std::cos(dirs[i]), k * std::sin(dirs[i]), DispersionOmega(k, h),
                         std::polar(amps[i] * (s ? 0.5 : 1.0), 0.7 * i + 0.2)});
      }
      Residuals(waves, h, second, &rk[s], &rd[s]);
    }
    const double ratio_k = rk[0] / rk[1], ratio_d = rd[0] / rd[1];
    std::printf("[ info ] %s: kinematic residual %.3g -> %.3g (x%.2f), dynamic %.3g -> %.3g (x%.2f)\n",
                second ? "second order" : "linear", rk[0], rk[1], ratio_k, rd[0], rd[1], ratio_d);
    if (second) {
      EXPECT_GT(ratio_k, 7.0);
      EXPECT_GT(ratio_d, 7.0);
    } else {
      EXPECT_LT(ratio_k, 5.0);
      EXPECT_LT(ratio_d, 5.0);
    }
  }
}

// The lattice accumulation equals the direct sum of the kernels, and only the strongest waves
// interact (their variance share reported).
TEST(BoundWaves, LatticeSumAndSelection) {
  const double dk = 2 * 3.14159265358979323846 / 400;
  std::vector<FreeWave> waves;
  const int idx[3][2] = {{30, 2}, {25, -6}, {40, 9}};
  const double amp[3] = {0.1, 0.05, 0.01};
  for (int i = 0; i < 3; ++i) {
    FreeWave w;
    w.ix = idx[i][0], w.iy = idx[i][1];
    w.kx = dk * w.ix, w.ky = dk * w.iy;
    w.omega = DispersionOmega(std::hypot(w.kx, w.ky), 0);
    w.a = std::polar(amp[i], 0.4 * i);
    waves.push_back(w);
  }
  BoundWaveOptions o;
  o.max_waves = 2;
  const BoundWaves bw(waves, 512, o);
  EXPECT_NEAR(bw.retained_variance_fraction(), (0.01 + 0.0025) / (0.01 + 0.0025 + 0.0001), 1e-12);
  EXPECT_EQ(bw.pair_count(), 4u);  // (0,0), (1,1), (0,1) sum, (0,1) difference
  BoundSpectra s;
  const double t = 3.3;
  bw.Evaluate(t, &s);
  // eta2 at a point from the cells against the direct sum over the two waves.
  const double x = 12.5, y = -7.25;
  double lattice = 0;
  for (size_t c = 0; c < bw.cells().size(); ++c)
    lattice += (cd(s.eta[c]) * std::exp(cd(0, bw.cells()[c].kx * x + bw.cells()[c].ky * y))).real();
  std::vector<Wave> two;
  for (int i = 0; i < 2; ++i) two.push_back({waves[i].kx, waves[i].ky, waves[i].omega, waves[i].a});
  const double direct = Evaluate(two, x, y, 0, t, 0, true).eta - Evaluate(two, x, y, 0, t, 0, false).eta;
  EXPECT_NEAR(lattice, direct, 1e-6 * 0.5 * 0.8 * 0.01);
  // A band limit drops the sum waves beyond it (|K| > 0.8 rad/m) and keeps the difference.
  o.k_max = 0.8;
  const BoundWaves limited(waves, 512, o);
  EXPECT_EQ(limited.pair_count(), 1u);
}

}  // namespace
}  // namespace whvs
