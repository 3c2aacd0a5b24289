// `whvs spectrum`: wave spectral analysis of an eta(X, Y, t) record (OUT/eta.nc of
// `whvs reconstruct`, or gt/eta.nc of `whvs synth`), optionally compared with a reference
// record (e.g. the synthetic ground truth) the way the paper validates (§2.3, Fig. 3-4).
//
// What it computes (definitions in waves/psd.h, waves/wave_parameters.h, waves/spectrum3d.h):
//  - a point series at the grid centre or at --point X Y (nearest node, or the mean over the
//    nodes within --neighbourhood R m); short gaps interpolated in time;
//  - its Welch PSD (Hann, 50% overlap, linear detrend per segment, --segment N samples), with
//    the chi^2 confidence interval from the equivalent degrees of freedom;
//  - Hm0, fp (parabolic refinement), Tp, Tm01, Tm02, and the tail exponents over the
//    equilibrium [1.5, 3] fp and saturation [3, 6] fp bands (clipped at 0.6 fs/2);
//  - unless --no-3d: the 3D wavenumber-frequency spectrum over the largest rectangle of the
//    footprint, S(theta, f) on the linear dispersion shell, the mean / peak direction and the
//    Kuik spread, over the "peak band" [0.7, 1.5] fp and over all frequencies;
//  - with --reference: the same for the reference at the same point (and the same 3D box),
//    and R^2, RMSE, NRMSE of the PSD amplitudes (bins 0 < f <= fs/2), Hs error (%), fp error
//    (Hz, %), both tail exponents, the S(theta, f) residual and its maximum, and the time
//    series metrics at the point. Both records are cut to their common number of frames; their
//    sampling rate and start time must agree.
// Output folder OUT (written as OUT.partial, renamed when complete; nothing on error):
//   spectrum.json   every number with its unit, the bands, the point, segment, dof, CI, and the
//                   settings (the options, pipeline/spectrum_options.h)
//   psd.csv         f, S, CI lo/hi (and the reference S)
//   spectrum.nc     psd(f) and S(theta, f) (and the reference, residual; S(kx, ky, f) if small),
//                   and S(theta, f) as wavespectra reads it: efth(freq, dir) in m2 Hz-1 deg-1,
//                   dir nautical "coming from" (clockwise from North, +X at --x-bearing)
//   psd.png, directional.png (+ directional_reference.png, directional_residual.png), series.png
#pragma once

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "whvs/waves/spectrum3d.h"
#include "whvs/waves/wave_parameters.h"

namespace whvs {

struct SpectrumOptions {
  std::filesystem::path eta;        // the eta NetCDF to analyse
  std::filesystem::path out;        // output folder
  std::filesystem::path reference;  // optional reference eta NetCDF (empty = none)
  bool has_point = false;           // false: the grid centre
  double point_x = 0, point_y = 0;  // m, sea frame
  double neighbourhood = 0;         // m, radius of the spatial average (0 = nearest node)
  int segment = 256;                // Welch segment length, samples (even, >= 16)
  double confidence = 0.95;         // level of the PSD confidence interval
  bool spectrum_3d = true;          // false: --no-3d
  double depth = 0;                 // water depth for the dispersion shell, m; <= 0 deep
  double peak_band_lo = 0.7, peak_band_hi = 1.5;  // directional "peak band", multiples of fp
  TailOptions tail;
  int theta_bins = 72;
  double x_bearing_deg = 90;        // compass bearing +X points to (clockwise from North), for efth's dir
  size_t keep_kf_max_values = size_t(1) << 22;  // S(kx, ky, f) into spectrum.nc up to 16 MiB
  bool figures = true;
  bool overwrite = false;
  void Check() const;  // throws whvs::Error naming the option / file
};

// Runs the analysis and writes OUT; returns the content of spectrum.json.
nlohmann::json RunSpectrum(const SpectrumOptions& options);

// A short human summary of the result (Hm0, Tp, fp, Tm01, Tm02, tails, direction, spread,
// and the comparison numbers).
std::string FormatSpectrum(const nlohmann::json& result);

}  // namespace whvs
