// Wavenumber-frequency spectrum S(kx, ky, f) of a record eta(X, Y, t) by a 3D FFT, and the
// directional frequency spectrum S(theta, f) taken from it along the linear dispersion shell.
//
// Method (in this order):
//  1. Box: a rectangular sub-grid [ix0, ix1) x [iy0, iy1). By default the largest rectangle
//     of nodes that are inside the footprint (`valid`) and have data in at least
//     min_valid_fraction of the frames (LargestValidBox): a 3D FFT needs a rectangle, and
//     the trapezoid footprint of a camera would otherwise act as a sharp-edged window.
//  2. Mean removal: the mean over all samples with data in the box.
//  3. Gaps (NaN inside the box) are set to zero after mean removal, i.e. they carry no
//     energy, and are left out of the taper's energy correction (step 5), so that the
//     spectrum integrates to the variance of the data that exist.
//  4. Taper: a separable 3D Hann window w(t) w(y) w(x) (periodic "DFT-even" form).
//  5. Normalization: with N the number of samples, X the DFT of w eta and
//     W2 = sum over samples with data of w^2,
//        S(k, f) = c |X|^2 / (N W2 dkx dky df),  c = 2 for 0 < f < fs/2, else 1,
//     so that sum S dkx dky df = sum_w w^2 eta^2 / W2, the taper-weighted variance, which
//     equals the variance of the data for a homogeneous field (checked by tests on a
//     random field with gaps and on a plane wave). dkx = 2 pi / (nx dx), df = 1 / (nt dt).
//     Units: m^2 / ((rad/m)^2 Hz). Only f >= 0 is kept: (k, f) and (-k, -f) are one wave.
//  6. Direction convention (DESIGN.md): cartesian "going to", theta from +X counter-
//     clockwise in [0, 2 pi). For eta = a cos(k.x - w t) the forward DFT (FFTW, e^{-i...})
//     puts the positive-frequency energy at wavenumber index -k, so the physical wave vector
//     of a bin at f > 0 is minus its FFT wavenumber. This sign of f resolves the 180 degree
//     ambiguity of a single snapshot: a wave going to +X comes out at theta = 0, to -X at pi.
//  7. S(theta, f) (m^2 / (Hz rad)): for each f > 0, the energy of the bins with
//     | |k| - k(f) | <= h(f), k(f) from w^2 = g k tanh(k h) (no current), summed into theta bins
//     of width dtheta and divided by dtheta; h(f) = shell_halfwidth * max(dk, df dk/df) covers
//     the Hann main lobe in both k and f. Energy off the shell (noise, bound harmonics, mean
//     drifts) is reported separately (S_f vs S_f_shell).
// Directional statistics over a band [f_lo, f_hi] (ComputeDirectionalStats): circular moments
// a1 + i b1 = sum E e^{i theta} / sum E of the shell bins (theta of each bin, not binned):
//   mean direction  atan2(b1, a1);  m1 = |a1 + i b1|;  spread sigma = sqrt(2 (1 - m1))
// (Kuik et al. 1988), and the peak direction (largest bin of the theta distribution, parabolic
// refinement). For the cos^{2s}((theta - mean)/2) spreading of whvs synth, m1 = s / (s + 1)
// and sigma = sqrt(2 / (s + 1)) (CosineSpreadSigma); the finite box broadens the measured
// spread by the angular resolution ~ dk / k.
#pragma once

#include <cstddef>
#include <vector>

#include "whvs/waves/eta_volume.h"

namespace whvs {

struct GridBox {
  int ix0 = 0, ix1 = 0, iy0 = 0, iy1 = 0;  // [ix0, ix1) x [iy0, iy1); all 0 = automatic
  int nx() const { return ix1 - ix0; }
  int ny() const { return iy1 - iy0; }
  bool empty() const { return ix1 <= ix0 || iy1 <= iy0; }
};

// Largest axis-aligned rectangle of nodes inside the mask whose data exist in at least
// min_valid_fraction of the frames (maximal-rectangle-in-histogram, O(nx ny nt)).
GridBox LargestValidBox(const EtaVolume& volume, double min_valid_fraction);

struct Spectrum3dOptions {
  GridBox box;                    // sub-grid; empty = LargestValidBox(min_valid_fraction)
  double min_valid_fraction = 0.9;
  int theta_bins = 72;            // 5 degree bins, centres at 0, 5, ... degrees
  double depth = 0;               // water depth for the dispersion shell, m; <= 0 = deep
  double shell_halfwidth = 2.0;   // half-width of the shell, in k and f bins (see above)
  // Keep S(kx, ky, f) in memory (and so in spectrum.nc) if it has at most this many values.
  size_t keep_kf_max_values = 0;
  void Check() const;             // throws whvs::Error naming the field
};

struct Spectrum3d {
  GridBox box;
  int nt = 0, ny = 0, nx = 0;     // record analysed (box size, frames)
  double df = 0, dkx = 0, dky = 0, dtheta = 0;
  double mean = 0;                // removed mean, m
  double variance = 0;            // variance of the data in the box (mean removed), m^2
  double total = 0;               // sum S dkx dky df, m^2 (= variance, see 5.)
  double gap_fraction = 0;        // fraction of the box's samples without data
  double taper_energy = 0;        // W2 / N (mean square of the taper over data), 0.125 without gaps
  std::vector<double> f;          // Hz, 0 .. fs/2 (nt/2 + 1 values)
  std::vector<double> S_f;        // m^2/Hz, the 3D spectrum integrated over all k
  std::vector<double> S_f_shell;  // m^2/Hz, the part on the dispersion shell
  std::vector<double> a1_f, b1_f; // m^2/Hz, sum of E cos(theta), E sin(theta) on the shell
  std::vector<double> shell_k, shell_h;  // k(f) and h(f), rad/m
  std::vector<double> theta;      // rad, bin centres
  std::vector<double> S_theta_f;  // (theta, f) row-major, m^2/(Hz rad)
  // Only when kept: kx (nx), ky (ny) ascending in rad/m (physical, i.e. the propagation
  // direction), S_kf (f, ky, kx) in m^2/((rad/m)^2 Hz).
  std::vector<double> kx, ky;
  std::vector<float> S_kf;
};

Spectrum3d WavenumberFrequencySpectrum(const EtaVolume& volume, const Spectrum3dOptions& options = {});

// The share of the spectrum's energy on the dispersion shell: sum S_f_shell df / total (NaN
// when total is 0). Noise spreads over all (k, f); a linear sea lies on the shell.
double ShellEnergyFraction(const Spectrum3d& s);

struct DirectionalStats {
  double f_lo = 0, f_hi = 0;      // band, Hz
  double energy = 0;              // shell energy in the band, m^2
  double mean_direction = 0;      // rad in [0, 2 pi)
  double peak_direction = 0;      // rad in [0, 2 pi)
  double m1 = 0;                  // mean resultant length
  double spread = 0;              // sqrt(2 (1 - m1)), rad
};
DirectionalStats ComputeDirectionalStats(const Spectrum3d& s, double f_lo, double f_hi);

// sqrt(2 / (s + 1)): the Kuik spread of cos^{2s}(theta / 2) spreading, rad.
double CosineSpreadSigma(double s);

// Linear dispersion: k (rad/m) for angular frequency w (rad/s), depth <= 0 = deep water, and
// the group velocity d w / d k. (A copy of the physics in synth/spectrum.h: waves/ sits below
// synth/ and must not include it.)
double WavenumberFromOmega(double omega, double depth);
double GroupVelocityAt(double k, double depth);

}  // namespace whvs
