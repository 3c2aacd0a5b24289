// The spectral analysis (waves/) against the synthetic sea (synth/): JONSWAP seas of known Hs,
// fp and tail; directional seas of known mean direction and cos-2s spreading.
// Lives in pipeline/ because it needs whvs_synth, which sits above whvs_waves (waves/ must
// not depend on synth/, and synth's targets are only defined after waves/CMakeLists.txt).
//
// To keep the suite fast the seas use small cascades (100 m / 256^2 and 12.5 m / 256^2,
// unrotated, instead of the default 400 m / 1024^2 set): the physics (JONSWAP, cos-2s, the
// k^-4 saturation tail, deterministic amplitudes with random phases) is the same. The points
// analysed are nodes of both cascade grids, where the interpolated surface is exact.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>

#include "whvs/synth/sea_surface.h"
#include "whvs/waves/eta_volume.h"
#include "whvs/waves/psd.h"
#include "whvs/waves/spectrum3d.h"
#include "whvs/waves/wave_parameters.h"

namespace whvs {
namespace {

constexpr double kPi = 3.14159265358979323846;

SeaOptions SmallSea(uint64_t seed, bool tail) {
  SeaOptions o;
  o.spectrum.hs = 0.45;
  o.spectrum.tp = 1 / 0.35;
  o.seed = seed;
  o.cascades = {CascadeOptions{100, 256, 0, 4.4, 0}};
  if (tail) {
    o.cascades.push_back(CascadeOptions{12.5, 256, 4.4, 30, 0});
    o.k_cutoff = 30;  // f < 2.7 Hz: nothing above the Nyquist frequency of 8 Hz sampling
  } else {
    o.tail_start_kp = 0;
    o.k_cutoff = 4.4;
  }
  return o;
}

// The omnidirectional input spectrum S(f) of the sea (deep water): the integral of its
// directional wavenumber spectrum over the dispersion ring, S(f) = int F(k, theta) k dtheta dk/df.
Psd InputSpectrum(const SeaSurface& sea, double df, double f_max) {
  Psd p;
  p.df = df;
  for (double f = 0; f <= f_max; f += df) {
    const double k = std::pow(2 * kPi * f, 2) / 9.81, dk_df = f > 0 ? 2 * k / f : 0;
    double ring = 0;
    const int n = 720;
    for (int j = 0; j < n; ++j) {
      const double th = 2 * kPi * j / n;
      ring += sea.SpectralDensity(k * std::cos(th), k * std::sin(th)) * k * (2 * kPi / n);
    }
    p.f.push_back(f);
    p.S.push_back(ring * dk_df);
  }
  return p;
}

// JONSWAP (A1: Hs 0.45 m, fp 0.35 Hz, gamma 3.3) with its k^-4 saturation tail, 10 min at
// 6 Hz, an ensemble of 64 point records (an 8 x 8 lattice 11.7 m apart, about one
// wavelength at the peak), Welch with 384-sample (64 s) segments.
// Expected: Hs within 3% of the realized 4 sqrt(DiscreteVariance) (the sampling error of a
// 10-min point record is ~6% in Hs; 64 partly correlated records bring it to ~1-1.5%);
// fp within one bin (1/64 Hz) of 0.35 Hz; the saturation band [3 fp, 6 fp] clipped at
// 0.6 fs/2 = [1.05, 1.8] Hz is f^-5 (k^-4 in 2D is f^-5 in deep water) -> -5 +- 0.3; the
// equilibrium band [1.5 fp, 3 fp] has the exponent of the input spectrum over the same band
// (the JONSWAP-to-tail blend of whvs synth makes it ~ -5.2 there, not the f^-4 of a real
// wind sea), within 0.3.
TEST(SpectrumSea, JonswapEnsembleHsFpTail) {
  const double fs = 6.0;
  const int nt = 3600, lattice = 8;
  const double spacing = 30 * (100.0 / 256);  // 11.72 m, a node of both cascades
  WelchOptions wo;
  wo.segment_length = 384;
  Psd mean_psd;
  double realized_var = 0;
  const int seeds = 1;
  for (int seed = 1; seed <= seeds; ++seed) {
    SeaSurface sea(SmallSea(seed, true));
    realized_var += sea.DiscreteVariance() / seeds;
    std::vector<std::vector<double>> series(lattice * lattice, std::vector<double>(nt));
    for (int it = 0; it < nt; ++it) {
      sea.SetTime(it / fs);
      for (int p = 0; p < lattice * lattice; ++p)
        series[p][it] = sea.Height((p % lattice) * spacing, (p / lattice) * spacing);
    }
    for (const auto& s : series) {
      const Psd psd = WelchPsd(s, fs, wo);
      if (mean_psd.S.empty()) mean_psd = psd, std::fill(mean_psd.S.begin(), mean_psd.S.end(), 0.0);
      for (size_t k = 0; k < psd.S.size(); ++k) mean_psd.S[k] += psd.S[k] / (seeds * lattice * lattice);
    }
  }
  const WaveParameters w = ComputeWaveParameters(mean_psd, fs);
  const PowerLawFit input_eq = FitPowerLaw(InputSpectrum(SeaSurface(SmallSea(1, true)), 0.005, 3.0),
                                           w.equilibrium.f_lo, w.equilibrium.f_hi);
  const double hs_true = 4 * std::sqrt(realized_var);
  RecordProperty("hm0", std::to_string(w.hm0));
  std::printf("Hm0 %.4f (realized %.4f, input 0.45) fp %.4f Hz (df %.4f) eq %.3f [%.2f, %.2f] sat %.3f [%.2f, %.2f] input eq %.3f\n",
              w.hm0, hs_true, w.fp, mean_psd.df, w.equilibrium.exponent, w.equilibrium.f_lo, w.equilibrium.f_hi,
              w.saturation.exponent, w.saturation.f_lo, w.saturation.f_hi, input_eq.exponent);
  EXPECT_NEAR(w.hm0, hs_true, 0.03 * hs_true);
  EXPECT_NEAR(w.fp, 0.35, mean_psd.df);
  EXPECT_NEAR(w.saturation.exponent, -5, 0.3);
  EXPECT_NEAR(w.saturation.f_hi, 0.6 * fs / 2, 1e-9);
  EXPECT_NEAR(w.equilibrium.exponent, input_eq.exponent, 0.3) << "input " << input_eq.exponent;
}

// A directional JONSWAP sea (no tail: cos-2s spreading at all frequencies) sampled on the
// whole 100 m periodic domain of its cascade at 0.78 m, 512 frames at 4 Hz: the 3D spectrum's
// mean direction is within 5 degrees of the input, and the Kuik spread matches
// sqrt(2 / (s + 1)) broadened by the box's angular resolution (Hann main lobe ~ dk / k_p =
// 0.13 rad: in quadrature it adds < 0.05 rad to the spread of s = 10, 0.025 to s = 3).
TEST(SpectrumSea, DirectionalSeaMeanDirectionAndSpread) {
  struct Case { double dir_deg, s; };
  for (const Case c : {Case{95, 10}, Case{-150, 3}}) {
    SeaOptions o = SmallSea(5, false);
    o.cascades[0].k_max = 3.9;  // below the 0.78 m sampling's Nyquist (4.0 rad/m)
    o.k_cutoff = 3.9;
    o.spectrum.mean_direction = c.dir_deg * kPi / 180;
    o.spectrum.spreading_s = c.s;
    SeaSurface sea(o);
    EtaVolume v;
    v.source = "sea";
    v.nt = 512, v.ny = v.nx = 128;
    v.dt = 0.25, v.dx = v.dy = 100.0 / 128;
    for (int i = 0; i < v.nt; ++i) v.t.push_back(i * v.dt);
    for (int i = 0; i < v.nx; ++i) v.x.push_back(i * v.dx), v.y.push_back(i * v.dy);
    v.eta.resize(size_t(v.nt) * v.ny * v.nx);
    for (int it = 0; it < v.nt; ++it) {
      sea.SetTime(v.t[it]);
      for (int iy = 0; iy < v.ny; ++iy)
        for (int ix = 0; ix < v.nx; ++ix)
          v.eta[(size_t(it) * v.ny + iy) * v.nx + ix] = float(sea.Height(v.x[ix], v.y[iy]));
    }
    const Spectrum3d s = WavenumberFrequencySpectrum(v);
    const DirectionalStats d = ComputeDirectionalStats(s, 0.7 * 0.35, 1.5 * 0.35);
    const double expect = CosineSpreadSigma(c.s);
    std::printf("dir %.1f s %.0f: mean %.2f deg peak %.2f deg spread %.4f rad (cos-2s %.4f) shell %.3f of total\n",
                c.dir_deg, c.s, d.mean_direction * 180 / kPi, d.peak_direction * 180 / kPi, d.spread, expect,
                [&] { double e = 0; for (double x : s.S_f_shell) e += x * s.df; return e / s.total; }());
    EXPECT_NEAR(std::remainder(d.mean_direction - o.spectrum.mean_direction, 2 * kPi), 0, 5 * kPi / 180);
    // The peak of the 5-degree histogram: sharp for s = 10; for the broad s = 3 (spread 40
    // degrees) the argmax of a noisy, flat-topped distribution is not a stable statistic.
    if (c.s >= 10)
      EXPECT_NEAR(std::remainder(d.peak_direction - o.spectrum.mean_direction, 2 * kPi), 0, 10 * kPi / 180);
    EXPECT_GT(d.spread, expect - 0.03);
    EXPECT_LT(d.spread, std::sqrt(expect * expect + 0.13 * 0.13) + 0.03);
  }
}

}  // namespace
}  // namespace whvs
