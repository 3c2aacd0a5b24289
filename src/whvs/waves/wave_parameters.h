// Bulk wave parameters from a one-sided frequency spectrum S(f) (m^2/Hz), as wave scientists
// and buoy processing report them, and the power law of the high-frequency tail.
//
// Definitions (f in Hz; moments over the bins 0 < f <= fs/2, i.e. the f = 0 bin excluded):
//   m_n   = sum f^n S(f) df
//   Hm0   = 4 sqrt(m0)                       significant wave height (spectral), m
//   fp    = peak frequency, parabolic refinement of log S around the largest bin (psd.h)
//   Tp    = 1 / fp                           s
//   Tm01  = m0 / m1,  Tm02 = sqrt(m0 / m2)   mean periods, s
//   fp_weighted = sum f S^4 / sum S^4        (Young 1995) a peak frequency that does not jump
//                                            with the noise of single bins (for comparison)
// High-frequency tail: S ~ A f^p fitted by least squares of log S on log f over the bins of a
// band stated relative to fp (the paper's Fig. 4a, DESIGN.md "tail exponent"):
//   equilibrium band  [1.5 fp, 3 fp]   (f^-4 expected for a wind sea, Toba/Phillips)
//   saturation band   [3 fp,   6 fp]   (f^-5, Phillips)
// Both are clipped above at max_fraction_nyquist * fs/2, because a point record sampled at
// fs holds aliased energy from above fs/2 (for an f^-5 tail the alias at 0.6 fN is ~1.4% of
// the true level, at 0.8 fN ~13%); the bands actually used are reported. A band with fewer than
// min_bins bins, or narrower than f_hi / f_lo = min_band_ratio, after clipping is not fitted
// (exponent NaN, status says why): over a few percent of frequency the slope is noise.
// Note on the synthetic sea (whvs synth): JONSWAP is f^-5 asymptotically (a Pierson-Moskowitz
// shape has the local log-slope -5 + 5 (fp/f)^4: -4.0 at 1.5 fp, -4.9 at 3 fp), and synth
// blends it above 3 kp (f > 1.73 fp) into a k^-4 saturation range, also f^-5 in deep water.
// Its input S(f) has the LS exponent -5.16 over [1.5, 3] fp (the blend steepens it; measured
// in pipeline/spectrum_sea_test.cc) and ~ -5 in the saturation band: a synthetic ground truth
// has no f^-4 equilibrium range, unlike the real seas of the paper's Fig. 4a.
#pragma once

#include <string>

#include "whvs/waves/psd.h"

namespace whvs {

struct TailOptions {
  double equilibrium_lo = 1.5, equilibrium_hi = 3.0;  // multiples of fp
  double saturation_lo = 3.0, saturation_hi = 6.0;    // multiples of fp
  double max_fraction_nyquist = 0.6;                  // upper clip of both bands, of fs/2
  int min_bins = 4;                                   // fewer bins: no fit
  double min_band_ratio = 1.4;                        // narrower band (f_hi / f_lo): no fit
  void Check() const;
};

struct PowerLawFit {
  double f_lo = 0, f_hi = 0;  // band actually fitted, Hz
  int bins = 0;               // bins in the band (S > 0)
  double exponent = 0;        // p of S = A f^p (NaN when not fitted)
  double amplitude = 0;       // A, m^2 Hz^(-1-p)
  double r2 = 0;              // coefficient of determination of the fit in log-log
  std::string status = "ok";  // "ok" or why it was not fitted
};

// Least-squares fit of log S = log A + p log f over the bins with f in [f_lo, f_hi] and S > 0.
PowerLawFit FitPowerLaw(const Psd& psd, double f_lo, double f_hi, int min_bins = 4);

struct WaveParameters {
  double m0 = 0, m1 = 0, m2 = 0, m_1 = 0;  // moments m0, m1, m2, m_{-1}
  double hm0 = 0;                          // m
  double fp = 0, tp = 0;                   // Hz, s
  double fp_weighted = 0;                  // Hz, sum f S^4 / sum S^4
  double tm01 = 0, tm02 = 0;               // s
  double tm_10 = 0;                        // energy period m_{-1} / m0, s
  PowerLawFit equilibrium, saturation;
};

WaveParameters ComputeWaveParameters(const Psd& psd, double fs, const TailOptions& tail = {});

}  // namespace whvs
