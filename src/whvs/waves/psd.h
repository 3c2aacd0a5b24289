// Welch power spectral density of a real, evenly sampled series (one-sided, m^2/Hz).
#pragma once

#include <vector>

namespace whvs {

struct WelchOptions {
  int segment_length = 256;  // samples per segment (Hann window, 50% overlap)
  bool detrend = true;       // remove a least-squares line from each segment
  void Check(int series_length) const;  // throws whvs::Error naming the field
};

struct Psd {
  std::vector<double> f;   // Hz, from 0 to fs/2 inclusive (segment_length/2 + 1 bins)
  std::vector<double> S;   // one-sided PSD, units^2 / Hz; sum(S) * df = variance
  int segments = 0;        // number of averaged segments
  double df = 0;           // bin width, Hz
  // Equivalent degrees of freedom of each estimate S[k] (0 < f < fs/2): WelchDof(segments).
  double dof = 0;
};

// Equivalent degrees of freedom of a Welch estimate with a Hann window and 50% overlap from
// `segments` segments (Welch 1967; Percival & Walden 1993, Eq. 292b): for K segments
//   nu = 2 K / (1 + 2 c^2 - 2 c^2 / K),   c = 0.1667 the Hann correlation at 50% overlap,
// i.e. ~ 1.89 K for many segments (2 K if the segments were independent).
double WelchDof(int segments);

// Multiplicative confidence interval of a spectral estimate with `dof` degrees of freedom:
// nu S_hat / S ~ chi^2_nu, so S lies in [S_hat * lo, S_hat * hi] with probability `level`,
// lo = nu / chi^2_nu(1 - (1-level)/2), hi = nu / chi^2_nu((1-level)/2). The chi^2 quantiles use
// the Wilson-Hilferty cube-root normal approximation (relative error < 1% for nu >= 4, < 0.2%
// for nu >= 20); level in (0, 1), dof > 0.
struct ConfidenceFactors {
  double lo = 1, hi = 1;
};
ConfidenceFactors SpectralConfidence(double dof, double level = 0.95);
// The p-quantile of chi^2 with nu degrees of freedom (Wilson-Hilferty) and of N(0, 1) (exact
// to ~1e-12 by bisection on erfc).
double ChiSquareQuantile(double p, double nu);
double NormalQuantile(double p);

// Welch estimate with a Hann window and 50% overlap, scaled so that sum(S)*df equals the
// mean-square of the (detrended) data to within the window's leakage.
Psd WelchPsd(const std::vector<double>& x, double fs, const WelchOptions& options = {});

// Spectral moment m_n = sum f^n S df over [f_lo, f_hi] (defaults: all bins except f = 0).
double SpectralMoment(const Psd& psd, int n, double f_lo = 0, double f_hi = 1e300);

// Peak frequency with parabolic refinement of the log-spectrum around the largest bin.
double PeakFrequency(const Psd& psd);

}  // namespace whvs
