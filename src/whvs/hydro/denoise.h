// Noise-aware low-pass of a free-surface record eta(t, y, x) before its derivatives
// (`whvs velocity --denoise`): a Wiener filter in (k, omega) whose noise level is measured
// from the record's own high-wavenumber plateau.
//
// Why. Stereo eta (SGBM) carries a few cm of nearly white matching noise; the surface
// velocities need d/dt and grad of eta, which weight the spectrum by omega and k, so the noise
// at high (k, omega) dominates them (README: 100-390% error from SGBM eta without a filter).
//
// How.
//  1. Transform: 3D DCT-II of the gap-filled record (FillMissing per frame) — the FFT of its
//     even mirror extension in t, y and x, so the record ends and grid edges make no jumps.
//     Frequencies k_x = pi i / (nx dx), k_y = pi j / (ny dy), omega = pi q / (nt dt).
//  2. Spectrum: P = C^2 averaged over bins of (|k|, omega) (|k| bins of width
//     pi / max(nx dx, ny dy), one bin per omega index): the smoothed power S(|k|, omega).
//  3. Noise floor N: white noise has a flat DCT spectrum, so N is estimated on the plateau of
//     the highest wavenumbers, |k| >= plateau_fraction * k_Nyquist (k_Nyquist = min(pi/dx,
//     pi/dy)), all omega: N = median(P) / 0.4549 (the median of a chi-square with 1 degree of
//     freedom is 0.4549 times its mean, so a few strong waves there do not bias it).
//  4. Gain G = max(0, 1 - N / S) per bin (the Wiener gain S_signal / (S_signal + N) with
//     S_signal = S - N), applied to every coefficient; inverse DCT; the cells missing in the
//     input are NaN again.
// The filter is applied only when the plateau floor is a sizable noise (options below): on a
// noise-free record N is tiny (round-off, or the energy of the real short waves in the
// plateau), and even there the gain would remove the weak wave energy that a finite record
// leaks off the dispersion shell (A1 from ground-truth eta, 256 s: U_z 0.9% -> 1.4% with --denoise on). The noise standard deviation it implies,
// sigma = sqrt(N / (8 nt ny nx)) (the DCT-II scaling), and the variance removed are reported.
#pragma once

#include <string>

#include "whvs/hydro/record.h"

namespace whvs {

struct DenoiseOptions {
  double plateau_fraction = 0.75;  // noise floor from |k| >= this fraction of k_Nyquist
  // Per-|k| floor from the cells off the linear dispersion shell omega = sqrt(g |k|): those with
  // |omega - sqrt(g k)| > max(shell_bins * d_omega, shell_fraction * sqrt(g k)).
  bool dispersion = true;
  // Applied only if the plateau's white-noise sigma is at least this fraction of eta's standard
  // deviation (`--denoise auto`; 0 = always, `--denoise on`). Stereo eta of the A1 scene: 0.19;
  // ground-truth eta: 6e-5 (band-limited synthetic record) to 0.027 (the full spectrum's own
  // short waves on the plateau), so those are left untouched.
  double min_relative_noise = 0.05;
  double shell_bins = 3, shell_fraction = 0.3, g = 9.81;
  void Check() const;              // throws whvs::Error naming the field
};

struct DenoiseReport {
  bool applied = false;           // false: the floor is below min_relative_noise, eta unchanged
  double eta_std_m = 0;           // eta's standard deviation (gap-filled record)
  double noise_sigma_m = 0;       // white-noise standard deviation implied by the floor
  double variance_removed = 0;    // fraction of eta's variance (about its mean) the filter removed
  double k_half_gain_rad_m = 0;   // smallest |k| bin whose power-weighted mean gain over omega is < 0.5 (0: none)
};

// Filters `eta` in place (NaN cells stay NaN). Needs nt, ny, nx >= 2.
DenoiseReport DenoiseEta(GridRecord* eta, const DenoiseOptions& options = {});

}  // namespace whvs
