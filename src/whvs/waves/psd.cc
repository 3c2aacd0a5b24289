// Welch power spectral density (see psd.h).
#include "whvs/waves/psd.h"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <mutex>

#include "whvs/core/error.h"
#include "whvs/core/fftw_planner.h"

namespace whvs {
namespace {

constexpr double kPi = 3.14159265358979323846;

// FFTW's planner is not thread-safe; plans are made and destroyed under this lock.
// |W(x)| of the Hann window's (continuous-limit) transform at x bins from the tone,
// normalized to W(0) = 1: sinc(x) / (1 - x^2).
double HannLobe(double x) {
  const double ax = std::abs(x);
  if (ax < 1e-9) return 1.0;
  if (std::abs(ax - 1) < 1e-9) return 0.5;
  return std::abs(std::sin(kPi * x) / (kPi * x) / (1 - x * x));
}

// The log-parabolic vertex offset (bins) that a pure tone at offset d in [-0.5, 0.5] from the
// largest bin yields with a Hann window.
double HannParabolicOffset(double d) {
  const double a = 2 * std::log(HannLobe(-1 - d));
  const double b = 2 * std::log(HannLobe(-d));
  const double c = 2 * std::log(HannLobe(1 - d));
  const double den = a - 2 * b + c;
  return den < 0 ? 0.5 * (a - c) / den : 0.0;
}

}  // namespace

void WelchOptions::Check(int series_length) const {
  WHVS_CHECK(segment_length >= 4 && segment_length % 2 == 0,
             "welch.segment_length: must be an even number >= 4, got ", segment_length);
  WHVS_CHECK(series_length >= segment_length, "welch.segment_length: must be <= the series length ",
             series_length, ", got ", segment_length);
}

Psd WelchPsd(const std::vector<double>& x, double fs, const WelchOptions& options) {
  WHVS_CHECK(std::isfinite(fs) && fs > 0, "welch: sampling frequency must be > 0 Hz, got ", fs);
  WHVS_CHECK(x.size() < (1u << 30), "welch: series too long (", x.size(), " samples)");
  const int n = static_cast<int>(x.size());
  options.Check(n);
  for (int i = 0; i < n; ++i)
    WHVS_CHECK(std::isfinite(x[i]), "welch: sample ", i, " is not finite (", x[i], ")");

  const int L = options.segment_length;
  const int step = L / 2;
  const int nseg = (n - L) / step + 1;
  const int nbin = L / 2 + 1;

  // Periodic ("DFT-even") Hann window: overlapping copies at 50% sum to a constant.
  std::vector<double> w(L);
  double wss = 0;
  for (int i = 0; i < L; ++i) {
    w[i] = 0.5 - 0.5 * std::cos(2 * kPi * i / L);
    wss += w[i] * w[i];
  }

  double* in = fftw_alloc_real(L);
  fftw_complex* out = fftw_alloc_complex(nbin);
  fftw_plan plan;
  {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    plan = fftw_plan_dft_r2c_1d(L, in, out, FFTW_ESTIMATE);
  }

  std::vector<double> acc(nbin, 0.0);
  const double tc = 0.5 * (L - 1);
  double stt = 0;
  for (int i = 0; i < L; ++i) stt += (i - tc) * (i - tc);
  for (int s = 0; s < nseg; ++s) {
    const double* seg = x.data() + static_cast<size_t>(s) * step;
    double mean = 0, slope = 0;
    if (options.detrend) {
      double sx = 0, stx = 0;
      for (int i = 0; i < L; ++i) {
        sx += seg[i];
        stx += (i - tc) * seg[i];
      }
      mean = sx / L;
      slope = stx / stt;
    }
    for (int i = 0; i < L; ++i) in[i] = w[i] * (seg[i] - mean - slope * (i - tc));
    fftw_execute(plan);
    for (int k = 0; k < nbin; ++k) acc[k] += out[k][0] * out[k][0] + out[k][1] * out[k][1];
  }
  {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    fftw_destroy_plan(plan);
  }
  fftw_free(in);
  fftw_free(out);

  Psd psd;
  psd.segments = nseg;
  psd.dof = WelchDof(nseg);
  psd.df = fs / L;
  psd.f.resize(nbin);
  psd.S.resize(nbin);
  // Two-sided density |X|^2 / (fs sum w^2); one-sided doubles all bins but 0 and fs/2.
  const double scale = 1.0 / (fs * wss * nseg);
  for (int k = 0; k < nbin; ++k) {
    psd.f[k] = k * psd.df;
    psd.S[k] = acc[k] * scale * ((k == 0 || k == nbin - 1) ? 1.0 : 2.0);
  }
  return psd;
}

double WelchDof(int segments) {
  WHVS_CHECK(segments >= 1, "WelchDof: needs >= 1 segment, got ", segments);
  const double c2 = 0.1667 * 0.1667, k = segments;
  return 2 * k / (1 + 2 * c2 - 2 * c2 / k);
}

double NormalQuantile(double p) {
  WHVS_CHECK(p > 0 && p < 1, "NormalQuantile: p must be in (0, 1), got ", p);
  double lo = -40, hi = 40;  // Phi(z) = erfc(-z / sqrt 2) / 2 is increasing
  for (int it = 0; it < 200 && hi - lo > 1e-13; ++it) {
    const double mid = 0.5 * (lo + hi);
    (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

double ChiSquareQuantile(double p, double nu) {
  WHVS_CHECK(nu > 0, "ChiSquareQuantile: degrees of freedom must be > 0, got ", nu);
  const double a = 2.0 / (9.0 * nu);
  const double c = 1 - a + NormalQuantile(p) * std::sqrt(a);
  return nu * std::max(c, 0.0) * std::max(c, 0.0) * std::max(c, 0.0);
}

ConfidenceFactors SpectralConfidence(double dof, double level) {
  WHVS_CHECK(level > 0 && level < 1, "confidence level must be in (0, 1), got ", level);
  const double alpha = 1 - level;
  ConfidenceFactors c;
  c.lo = dof / ChiSquareQuantile(1 - alpha / 2, dof);
  const double q = ChiSquareQuantile(alpha / 2, dof);
  c.hi = q > 0 ? dof / q : INFINITY;
  return c;
}

double SpectralMoment(const Psd& psd, int n, double f_lo, double f_hi) {
  double m = 0;
  for (size_t k = 0; k < psd.f.size() && k < psd.S.size(); ++k) {
    const double f = psd.f[k];
    if (!(f > 0) || f < f_lo || f > f_hi) continue;
    m += std::pow(f, n) * psd.S[k] * psd.df;
  }
  return m;
}

// The vertex of the parabola through the log-spectrum at the largest bin and its two
// neighbours. For a pure tone the Hann window's log main lobe is not exactly a parabola (the
// plain vertex is biased by up to 0.016 bins away from the bin centre); the vertex offset is
// mapped back through the known Hann response, which makes tones exact to ~1e-4 bins and
// moves broad peaks (where the plain vertex is already good) by at most that 0.016 bins.
double PeakFrequency(const Psd& psd) {
  const int nbin = static_cast<int>(std::min(psd.f.size(), psd.S.size()));
  WHVS_CHECK(nbin >= 2, "PeakFrequency: empty spectrum");
  int best = 1;
  for (int k = 2; k < nbin; ++k)
    if (psd.S[k] > psd.S[best]) best = k;
  if (best < 2 || best > nbin - 2) return psd.f[best];
  const double sa = psd.S[best - 1], sb = psd.S[best], sc = psd.S[best + 1];
  if (!(sa > 0 && sb > 0 && sc > 0)) return psd.f[best];
  const double a = std::log(sa), b = std::log(sb), c = std::log(sc);
  const double den = a - 2 * b + c;
  if (!(den < 0)) return psd.f[best];
  const double p = std::clamp(0.5 * (a - c) / den, -0.5, 0.5);
  // Invert HannParabolicOffset (odd and increasing on [-0.5, 0.5]) by bisection.
  double lo = 0, hi = 0.5;
  const double ap = std::abs(p);
  for (int it = 0; it < 50; ++it) {
    const double mid = 0.5 * (lo + hi);
    (HannParabolicOffset(mid) < ap ? lo : hi) = mid;
  }
  const double d = std::copysign(0.5 * (lo + hi), p);
  return psd.f[best] + d * psd.df;
}

}  // namespace whvs
