// Bulk parameters and tail power laws against known answers.
#include "whvs/waves/wave_parameters.h"

#include <gtest/gtest.h>

#include <cmath>

#include "whvs/waves/psd.h"

namespace whvs {
namespace {

constexpr double kPi = 3.14159265358979323846;

Psd Analytic(double df, int n, double (*S)(double)) {
  Psd p;
  p.df = df;
  for (int k = 0; k < n; ++k) p.f.push_back(k * df), p.S.push_back(k == 0 ? 0 : S(p.f.back()));
  return p;
}

// A pure power law is recovered exactly by the log-log least squares.
TEST(FitPowerLaw, ExactPowerLaw) {
  const Psd p = Analytic(0.01, 200, [](double f) { return 0.003 * std::pow(f, -4.3); });
  const PowerLawFit fit = FitPowerLaw(p, 0.5, 1.5);
  EXPECT_NEAR(fit.exponent, -4.3, 1e-9);
  EXPECT_NEAR(fit.amplitude, 0.003, 1e-9);
  EXPECT_NEAR(fit.r2, 1.0, 1e-12);
  EXPECT_EQ(fit.bins, 101);
  EXPECT_TRUE(std::isnan(FitPowerLaw(p, 0.5, 0.52).exponent));
}

// Pierson-Moskowitz S = A f^-5 exp(-5/4 (fp/f)^4): the moments have closed forms
// (m0 = A / (5 fp^4), Tm01 and Tm02 from Gamma functions); the tail band [3, 6] fp is
// within 0.3% of f^-5 (local slope -5 + 5 (fp/f)^4 >= -5 + 0.062).
TEST(WaveParameters, PiersonMoskowitzMomentsAndTail) {
  static const double fp = 0.2;
  const Psd p = Analytic(0.0005, 4001, [](double f) { return 0.01 * std::pow(f, -5) * std::exp(-1.25 * std::pow(fp / f, 4)); });
  const WaveParameters w = ComputeWaveParameters(p, 4.0);
  const double m0 = 0.01 / (5 * std::pow(fp, 4));
  EXPECT_NEAR(w.m0, m0, 0.002 * m0);  // the band ends at 2 Hz: the missing tail is 1e-4 of m0
  EXPECT_NEAR(w.hm0, 4 * std::sqrt(m0), 0.001 * 4 * std::sqrt(m0));
  EXPECT_NEAR(w.fp, fp, 0.1 * p.df);
  EXPECT_NEAR(w.tp, 1 / fp, 0.01);
  // m1/m0 = fp (5/4)^(1/4) Gamma(3/4); m2/m0 = fp^2 sqrt(5/4) sqrt(pi) (closed forms of PM).
  // The record ends at 2 Hz: m1 misses 0.13% of its f^-4 tail, m2 1.2% of its f^-3 tail
  // (Tm02 comes out 0.6% long).
  EXPECT_NEAR(w.tm01, 1 / (fp * std::pow(1.25, 0.25) * std::tgamma(0.75)), 0.003 * w.tm01);
  EXPECT_NEAR(w.tm02, 1 / (fp * std::sqrt(std::sqrt(1.25) * std::sqrt(kPi))), 0.01 * w.tm02);
  EXPECT_NEAR(w.saturation.exponent, -5, 0.05);
  EXPECT_NEAR(w.saturation.f_lo, 3 * w.fp, 1e-12);
  EXPECT_NEAR(w.saturation.f_hi, 1.2, 1e-12);  // clipped at 0.6 fs/2 = 1.2 Hz < 6 fp
  EXPECT_NE(w.saturation.status.find("clipped"), std::string::npos);
  // Equilibrium band of PM: local slope -4.0 at 1.5 fp to -4.94 at 3 fp.
  EXPECT_GT(w.equilibrium.exponent, -4.9);
  EXPECT_LT(w.equilibrium.exponent, -4.2);
}

TEST(WaveParameters, BandAboveNyquistNotFitted) {
  const Psd p = Analytic(0.01, 101, [](double f) { return std::exp(-std::pow((f - 0.4) / 0.05, 2)) + 1e-6; });
  const WaveParameters w = ComputeWaveParameters(p, 2.0);  // 0.6 fN = 0.6 Hz < 3 fp
  EXPECT_TRUE(std::isnan(w.saturation.exponent));
  EXPECT_NE(w.saturation.status.find("not fitted"), std::string::npos);
  // A band clipped to a sliver (here [3 fp, 0.6 fN] = [1.2, 1.26] Hz at fs = 4.2 Hz) is not fitted either.
  const WaveParameters n = ComputeWaveParameters(p, 4.2);
  EXPECT_TRUE(std::isnan(n.saturation.exponent));
  EXPECT_NE(n.saturation.status.find("narrower"), std::string::npos);
}

// The S^4-weighted peak frequency of a symmetric peak is its centre.
TEST(WaveParameters, WeightedPeakFrequency) {
  const Psd p = Analytic(0.01, 101, [](double f) { return std::exp(-std::pow((f - 0.4) / 0.05, 2)); });
  EXPECT_NEAR(ComputeWaveParameters(p, 2.0).fp_weighted, 0.4, 1e-6);
}

}  // namespace
}  // namespace whvs
