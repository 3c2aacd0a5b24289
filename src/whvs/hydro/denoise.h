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
  // The band eta was limited to before (BandLimitEta; 0 = none): the noise floors are measured
  // on the coefficients inside it only (those outside are 0, not noise), the plateau being
  // |k| >= plateau_fraction * min(k_Nyquist, k_max).
  double k_max = 0, omega_max = 0;  // rad/m, rad/s
  // Dispersion-relation filter (`whvs velocity --denoise dispersion`): after the Wiener gain,
  // every coefficient off the linear shell, |omega - sqrt(g |k|)| > W(|k|), is set to 0, with
  //   W(k)^2 = (shell_width_bins d_omega)^2 + (c_g(k) shell_width_bins d_k)^2 + (current_max k)^2:
  // the record's frequency resolution d_omega = pi / (nt dt), the window's wavenumber
  // resolution d_k = pi / min(nx dx, ny dy) carried to omega by the group velocity
  // c_g = sqrt(g / k) / 2, and the Doppler shift k . U of an unknown current |U| <= current_max.
  // Waves off the shell (bound waves: sum waves lie between omega(K) and sqrt(2) omega(K)) are
  // removed with the noise. The width is 8 cells because a travelling wave's DCT leaks along k
  // and omega as 1 / (distance in cells) (the mirror extension of its sine part has kinks): a
  // narrower shell cuts the wave itself near the record ends (hydro_test: 2 cells lose more than
  // the Wiener gain alone, 8 cells less). A small window resolves k coarsely, so its shell is
  // wide (c_g d_k): on a 12 m window it covers most of the band.
  bool shell_filter = false;
  double shell_width_bins = 8;     // resolution cells on each side of the shell
  double current_max = 0.3;        // m/s
  void Check() const;              // throws whvs::Error naming the field
};

struct DenoiseReport {
  bool applied = false;           // false: the floor is below min_relative_noise, eta unchanged
  double eta_std_m = 0;           // eta's standard deviation (gap-filled record)
  double noise_sigma_m = 0;       // white-noise standard deviation implied by the floor
  double variance_removed = 0;    // fraction of eta's variance (about its mean) the filter removed
  double k_half_gain_rad_m = 0;   // smallest |k| bin whose power-weighted mean gain over omega is < 0.5 (0: none)
  double shell_fraction_kept = 0; // shell_filter: share of the coefficients on the shell (1 without it)
};

// Filters `eta` in place (NaN cells stay NaN). Needs nt, ny, nx >= 2.
DenoiseReport DenoiseEta(GridRecord* eta, const DenoiseOptions& options = {});

// The anti-alias filter of `whvs velocity` (--anti-alias, waves/resolved_band.h): an ideal
// low-pass of eta to the band |k| <= k_max, |omega| <= omega_max, in the same 3D DCT-II as the
// Wiener filter above (gap-filled record, even mirror extension in t, y, x; coefficient
// (q, j, i) stands for omega = pi q / (nt dt), k = hypot(pi i / (nx dx), pi j / (ny dy))).
// Every coefficient outside the band is set to 0, every other one is kept as it is; the
// inverse DCT gives the filtered record, and the cells missing in the input are NaN again.
// A standing wave whose k and omega lie on the DCT grid (cos(k_i (x - x0 + dx/2)) cos(omega_q
// (t - t0 + dt/2)), k_i = pi i / (nx dx), ...) is one coefficient, kept or removed exactly. Any
// other wave, and every travelling wave, leaks across the band edge: on [0, L] the coefficient
// of cos(k x) at k_m = pi m / L is (2 / L) k sin(k L) / (k^2 - k_m^2) (the mirror extension's
// slope jumps at the ends), which falls off as 1 / (k - k_m) near k and as 1 / k_m^2 far from
// it. So the filter leaves a ringing near the record ends and grid edges that decays into the
// interior: about (1 / pi) / (|k - k_max| d) of an out-of-band wave's amplitude at a distance d
// from an edge, and about (2 / pi) k / (k_max^2 d) of an in-band one's (the same in omega, t).
struct BandLimitReport {
  bool applied = false;            // false: the band holds every DCT coefficient, eta unchanged
  double eta_std_m = 0;            // eta's standard deviation (gap-filled record, before)
  double variance_removed = 0;     // fraction of eta's variance (about its mean) outside the band
  double coefficients_removed = 0; // fraction of the DCT coefficients set to 0
};

// Filters `eta` in place. Needs nt, ny, nx >= 2 and k_max, omega_max > 0 (throws whvs::Error
// naming the argument otherwise).
BandLimitReport BandLimitEta(GridRecord* eta, double k_max, double omega_max);

}  // namespace whvs
