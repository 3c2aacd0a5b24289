#include "whvs/waves/psd.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>

#include "whvs/core/error.h"

namespace whvs {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::vector<double> Sinusoid(int n, double fs, double a, double f, double phase, double offset = 0) {
  std::vector<double> x(n);
  for (int i = 0; i < n; ++i) x[i] = offset + a * std::cos(2 * kPi * f * i / fs + phase);
  return x;
}

// Standard normal deviates from mt19937_64 bits (Box-Muller), reproducible across machines.
std::vector<double> WhiteNoise(int n, double sigma, uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto uniform = [&] { return ((rng() >> 11) + 0.5) * 0x1.0p-53; };
  std::vector<double> x(n);
  for (int i = 0; i < n; i += 2) {
    const double r = std::sqrt(-2 * std::log(uniform())), t = 2 * kPi * uniform();
    x[i] = sigma * r * std::cos(t);
    if (i + 1 < n) x[i + 1] = sigma * r * std::sin(t);
  }
  return x;
}

TEST(WelchPsd, BinsAndSegments) {
  WelchOptions o;
  o.segment_length = 128;
  const Psd psd = WelchPsd(std::vector<double>(1024, 0.0), 4.0, o);
  ASSERT_EQ(psd.f.size(), 65u);
  ASSERT_EQ(psd.S.size(), 65u);
  EXPECT_EQ(psd.segments, (1024 - 128) / 64 + 1);
  EXPECT_DOUBLE_EQ(psd.df, 4.0 / 128);
  EXPECT_DOUBLE_EQ(psd.f.back(), 2.0);
}

// A sinusoid of amplitude a has variance a^2/2; the Hann window spreads it over ~3 bins but
// (Parseval) keeps the sum; the cross term with the negative-frequency image is < 1e-4 here.
TEST(WelchPsd, SinusoidVarianceAndPeak) {
  const double fs = 2.0, a = 0.7;
  WelchOptions o;
  o.segment_length = 256;
  const double df = fs / o.segment_length;
  for (double offset_bins : {0.0, 0.1, 0.25, 0.3, 0.37, 0.5, 0.82}) {
    const double f0 = (40 + offset_bins) * df;
    const Psd psd = WelchPsd(Sinusoid(8192, fs, a, f0, 0.3, 5.0), fs, o);
    const double var = SpectralMoment(psd, 0);
    EXPECT_NEAR(var, a * a / 2, 0.01 * a * a / 2) << "offset " << offset_bins;
    EXPECT_NEAR(PeakFrequency(psd), f0, 0.01 * df) << "offset " << offset_bins;
  }
}

// The plain log-parabolic vertex is off by up to 0.016 bins for a Hann tone: the refinement
// must do better than that (this fails without the window correction).
TEST(WelchPsd, PeakRefinementBeatsPlainParabola) {
  const double fs = 1.0;
  WelchOptions o;
  o.segment_length = 64;
  const double df = fs / o.segment_length;
  const double f0 = (10 + 0.3) * df;
  const Psd psd = WelchPsd(Sinusoid(4096, fs, 1.0, f0, 1.0), fs, o);
  EXPECT_NEAR(PeakFrequency(psd), f0, 0.003 * df);
}

// Parseval for white noise: sum(S) df equals the variance; with 511 segments the estimate's
// relative standard error is ~ sqrt(2 / (511 * 256 / 1.5)) ~ 0.5%, so 2% is > 4 sigma.
TEST(WelchPsd, WhiteNoiseParseval) {
  const int n = 65536;
  const double sigma = 1.3, fs = 10.0;
  const std::vector<double> x = WhiteNoise(n, sigma, 12345);
  double mean = 0, var = 0;
  for (double v : x) mean += v;
  mean /= n;
  for (double v : x) var += (v - mean) * (v - mean);
  var /= n;
  WelchOptions o;
  o.segment_length = 256;
  const Psd psd = WelchPsd(x, fs, o);
  double total = 0;
  for (double s : psd.S) total += s * psd.df;
  EXPECT_NEAR(total, var, 0.02 * var);
  // White: the level is sigma^2 / (fs/2) everywhere (checked on the band average).
  const double level = SpectralMoment(psd, 0, 1.0, 4.0) / 3.0;
  EXPECT_NEAR(level, sigma * sigma / (fs / 2), 0.03 * sigma * sigma / (fs / 2));
}

TEST(WelchPsd, DetrendRemovesLine) {
  std::vector<double> x = Sinusoid(4096, 1.0, 0.5, 0.2, 0.0);
  for (size_t i = 0; i < x.size(); ++i) x[i] += 3.0 + 0.01 * i;
  WelchOptions o;
  const Psd psd = WelchPsd(x, 1.0, o);
  EXPECT_NEAR(SpectralMoment(psd, 0), 0.125, 0.01 * 0.125);
  o.detrend = false;
  const Psd raw = WelchPsd(x, 1.0, o);
  EXPECT_GT(SpectralMoment(raw, 0), 1.0);  // the line leaks into the low bins
}

TEST(WelchPsd, MomentsOfSinusoid) {
  const double fs = 4.0, f0 = 0.5;  // on a bin: df = 4/256
  WelchOptions o;
  o.detrend = false;  // exactly 3 non-zero bins (detrending would leak ~1e-5 into low bins)
  const Psd psd = WelchPsd(Sinusoid(4096, fs, 1.0, f0, 0.0), fs, o);
  const double m0 = SpectralMoment(psd, 0), m1 = SpectralMoment(psd, 1), m2 = SpectralMoment(psd, 2);
  EXPECT_NEAR(m1 / m0, f0, 1e-3 * f0);
  EXPECT_NEAR(std::sqrt(m2 / m0), f0, 1e-2 * f0);  // the window's 3-bin width adds ~ df^2/2
  EXPECT_NEAR(m0, 0.5, 1e-6);
  EXPECT_NEAR(SpectralMoment(psd, 0, 0.4, 0.6), m0, 1e-9);
  EXPECT_NEAR(SpectralMoment(psd, 0, 1.0, 2.0), 0.0, 1e-9);
}

TEST(WelchPsd, RejectsBadInput) {
  WelchOptions o;
  o.segment_length = 256;
  EXPECT_THROW(WelchPsd(std::vector<double>(100, 0.0), 1.0, o), Error);
  o.segment_length = 3;
  EXPECT_THROW(WelchPsd(std::vector<double>(100, 0.0), 1.0, o), Error);
  o.segment_length = 16;
  EXPECT_THROW(WelchPsd(std::vector<double>(100, 0.0), 0.0, o), Error);
  std::vector<double> x(100, 0.0);
  x[7] = NAN;
  EXPECT_THROW(WelchPsd(x, 1.0, o), Error);
  try {
    o.segment_length = 7;
    o.Check(100);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("segment_length"), std::string::npos);
  }
}

}  // namespace
}  // namespace whvs

namespace whvs {
namespace {

// Table values: chi^2_20 quantiles 0.025 -> 9.591, 0.975 -> 34.170; chi^2_100: 74.222,
// 129.561; the normal 0.975 quantile 1.959964.
TEST(SpectralConfidence, ChiSquareQuantiles) {
  EXPECT_NEAR(NormalQuantile(0.975), 1.959964, 1e-6);
  EXPECT_NEAR(ChiSquareQuantile(0.025, 20), 9.591, 0.01 * 9.591);
  EXPECT_NEAR(ChiSquareQuantile(0.975, 20), 34.170, 0.002 * 34.170);
  EXPECT_NEAR(ChiSquareQuantile(0.025, 100), 74.222, 0.001 * 74.222);
  EXPECT_NEAR(ChiSquareQuantile(0.975, 100), 129.561, 0.001 * 129.561);
  const ConfidenceFactors c = SpectralConfidence(20, 0.95);
  EXPECT_NEAR(c.lo, 20 / 34.170, 0.003);
  EXPECT_NEAR(c.hi, 20 / 9.591, 0.02);
}

// Hann, 50% overlap: nu = 36 K^2 / (19 K - 1) (Percival & Walden); one segment: 2.
TEST(SpectralConfidence, WelchDof) {
  EXPECT_NEAR(WelchDof(1), 2.0, 1e-9);
  EXPECT_NEAR(WelchDof(10), 3600.0 / 189, 0.01);
  const Psd psd = WelchPsd(std::vector<double>(1024, 0.0), 1.0, WelchOptions{});
  EXPECT_NEAR(psd.dof, WelchDof(7), 1e-12);
}

// The interval is a real coverage statement: for white noise about 95% of the bins'
// estimates lie within [S lo, S hi] of the true level (binomial sd of the fraction over 2000
// bins ~ 0.5%, so [0.92, 0.98] is a 5-sigma band).
TEST(SpectralConfidence, CoverageOnWhiteNoise) {
  const double sigma = 1.0, fs = 1.0;
  WelchOptions o;
  o.segment_length = 4096;
  const std::vector<double> x = WhiteNoise(4096 * 8, sigma, 99);
  const Psd psd = WelchPsd(x, fs, o);
  const ConfidenceFactors c = SpectralConfidence(psd.dof, 0.95);
  const double level = 2 * sigma * sigma / fs;
  int inside = 0, n = 0;
  for (size_t k = 10; k + 10 < psd.S.size(); ++k, ++n)
    inside += (level >= psd.S[k] * c.lo && level <= psd.S[k] * c.hi);
  EXPECT_GT(double(inside) / n, 0.92);
  EXPECT_LT(double(inside) / n, 0.98);
}

}  // namespace
}  // namespace whvs
