// Bulk wave parameters and tail power laws (see wave_parameters.h).
#include "whvs/waves/wave_parameters.h"

#include <algorithm>
#include <cmath>

#include "whvs/core/error.h"

namespace whvs {

void TailOptions::Check() const {
  WHVS_CHECK(equilibrium_lo > 0 && equilibrium_hi > equilibrium_lo, "tail.equilibrium band: need 0 < lo < hi, got ",
             equilibrium_lo, " .. ", equilibrium_hi);
  WHVS_CHECK(saturation_lo > 0 && saturation_hi > saturation_lo, "tail.saturation band: need 0 < lo < hi, got ",
             saturation_lo, " .. ", saturation_hi);
  WHVS_CHECK(max_fraction_nyquist > 0 && max_fraction_nyquist <= 1, "tail.max_fraction_nyquist: must be in (0, 1], got ",
             max_fraction_nyquist);
  WHVS_CHECK(min_bins >= 2, "tail.min_bins: must be >= 2, got ", min_bins);
  WHVS_CHECK(min_band_ratio >= 1, "tail.min_band_ratio: must be >= 1, got ", min_band_ratio);
}

PowerLawFit FitPowerLaw(const Psd& psd, double f_lo, double f_hi, int min_bins) {
  PowerLawFit fit;
  fit.f_lo = f_lo, fit.f_hi = f_hi;
  double sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0;
  int n = 0;
  for (size_t k = 0; k < psd.f.size(); ++k) {
    const double f = psd.f[k], s = psd.S[k];
    if (!(f > 0) || f < f_lo || f > f_hi || !(s > 0)) continue;
    const double lx = std::log(f), ly = std::log(s);
    sx += lx, sy += ly, sxx += lx * lx, sxy += lx * ly, syy += ly * ly, ++n;
  }
  fit.bins = n;
  if (n < std::max(2, min_bins)) {
    fit.exponent = fit.amplitude = fit.r2 = NAN;
    fit.status = "not fitted: " + std::to_string(n) + " bins in the band (need " + std::to_string(min_bins) + ")";
    return fit;
  }
  const double vx = sxx - sx * sx / n, vy = syy - sy * sy / n, cxy = sxy - sx * sy / n;
  fit.exponent = cxy / vx;
  fit.amplitude = std::exp((sy - fit.exponent * sx) / n);
  fit.r2 = vy > 0 ? cxy * cxy / (vx * vy) : 1.0;
  return fit;
}

WaveParameters ComputeWaveParameters(const Psd& psd, double fs, const TailOptions& tail) {
  tail.Check();
  WaveParameters w;
  w.m0 = SpectralMoment(psd, 0);
  w.m1 = SpectralMoment(psd, 1);
  w.m2 = SpectralMoment(psd, 2);
  w.m_1 = SpectralMoment(psd, -1);
  WHVS_CHECK(w.m0 > 0, "spectrum: zero variance (a constant series has no waves)");
  w.hm0 = 4 * std::sqrt(w.m0);
  w.fp = PeakFrequency(psd);
  w.tp = 1 / w.fp;
  w.tm01 = w.m0 / w.m1;
  w.tm02 = std::sqrt(w.m0 / w.m2);
  w.tm_10 = w.m_1 / w.m0;
  double s4 = 0, fs4 = 0;
  for (size_t k = 1; k < psd.f.size(); ++k) {
    const double q = std::pow(psd.S[k], 4);
    s4 += q, fs4 += psd.f[k] * q;
  }
  w.fp_weighted = s4 > 0 ? fs4 / s4 : NAN;
  const double f_clip = tail.max_fraction_nyquist * 0.5 * fs;
  auto band = [&](double lo, double hi) {
    const double a = lo * w.fp, b = std::min(hi * w.fp, f_clip);
    if (!(b >= a * tail.min_band_ratio)) {
      PowerLawFit fit;
      fit.f_lo = a, fit.f_hi = b;
      fit.exponent = fit.amplitude = fit.r2 = NAN;
      fit.status = b > a ? "not fitted: band narrower than f_hi/f_lo = " + std::to_string(tail.min_band_ratio) +
                               " below " + std::to_string(tail.max_fraction_nyquist) + " fs/2"
                         : "not fitted: band above " + std::to_string(tail.max_fraction_nyquist) + " fs/2";
      return fit;
    }
    PowerLawFit fit = FitPowerLaw(psd, a, b, tail.min_bins);
    if (b < hi * w.fp && fit.status == "ok") fit.status = "ok (upper edge clipped at " +
                                                         std::to_string(tail.max_fraction_nyquist) + " fs/2)";
    return fit;
  };
  w.equilibrium = band(tail.equilibrium_lo, tail.equilibrium_hi);
  w.saturation = band(tail.saturation_lo, tail.saturation_hi);
  return w;
}

}  // namespace whvs
