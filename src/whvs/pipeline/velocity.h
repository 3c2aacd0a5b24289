// `whvs velocity`: the 3D velocity field from a free-surface record eta(X, Y, t) (any eta.nc of
// `whvs synth` or `whvs reconstruct`): nonlinear surface velocities (hydro/surface_velocity.h,
// WHVS-Net Eqs. 1-3) and the subsurface potential fit (hydro/potential_solver.h, Eqs. 4-5).
//
// Output folder (written as <out>.partial, renamed when complete; nothing at <out> on error):
//   velocity.nc   CF-1.8: u_s, v_s, w_s (time, y, x) at z = eta; u, v, w (time, z, y, x) at the
//                 depth levels (z positive up, 0 = mean sea level), m s-1; NaN where eta was missing
//   vtk/          with vtk = true: frame_NNNNNN.vts (structured grid: the free surface z = eta on
//                 top, the depth levels below; point arrays velocity (vector), speed, valid) for
//                 every vtk_every-th frame, and velocity.pvd (the time series for ParaView)
//   figures/      uz_over_eta_NNNNNN.png: U_z colour-mapped over the grid with eta contours, at
//                 `figures` instants spread over the record (paper Fig. 6a)
//   summary.json  input, grid, band (k_max_rad_m, f_max_hz, fraction, applied, variance_removed),
//                 schemes, cut-off, lambda, timings, the settings (the options,
//                 pipeline/velocity_options.h) and, with a truth, the metrics
//
// The band. With anti_alias (the default) eta is first low-passed to the band the record
// resolves, |k| <= k_max and f <= f_max (waves/resolved_band.h, deep water), so every velocity
// written represents the waves of that band only; the band is recorded either way (summary.json
// `band`, velocity.nc global attributes band_k_max_rad_m, band_f_max_hz, band_fraction,
// anti_alias and `band`, a sentence saying which waves the velocities represent). The denoising
// then measures its noise floors inside the band (DenoiseOptions k_max, omega_max).
//
// With `truth` (a `whvs synth` folder or its gt/velocity.nc) the result is compared with the
// exact velocities: relative RMSE sqrt(sum (a - a_true)^2 / sum a_true^2) of each component,
// over all selected frames and all cells (and, separately, cells at least metrics_margin m from
// the grid edges); cells outside the truth's valid footprint (eta.nc `valid`, when present next
// to it) or NaN in the result are left out. Levels:
//   surface  the surface velocities against the truth at z = eta (its u_s, v_s, w_s) when it
//            has them, else against its z = 0 level (truth files of earlier whvs synth versions)
//   z=0      with u_s in the truth and no depth level 0 asked for: the surface velocities
//            against the truth's z = 0 level (what "surface" was against such files)
//   z=<d>    each depth level the truth has
// and, when the truth has eta (time, y, x), metrics.eta: the eta the surface stage used (after
// the band limit and the denoising, NaN where the input was missing) against the truth's. The
// truth's band attributes are copied into the metrics, with band_mismatch = true (and a warning)
// when the truth is band-limited to a band that differs from this run's by > 1% in k_max or
// f_max, or when this run has anti_alias off.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "whvs/hydro/denoise.h"
#include "whvs/hydro/potential_solver.h"
#include "whvs/hydro/surface_velocity.h"

namespace whvs {

struct VelocityOptions {
  std::filesystem::path eta_file;               // input eta.nc (eta(time, y, x), x, y, time)
  std::filesystem::path out;                    // output folder
  std::vector<double> depths = {-0.5, -1.0, -2.0};  // m, < 0 or = 0, Z up
  std::string scheme = "spectral";              // spectral | paper (derivative schemes)
  std::string time_derivative;                  // override: backward3 | central2 | spectral
  std::string space_derivative;                 // override: central2 | central4 | spectral
  bool linear = false;                          // linear theory instead of Eqs. (1)-(3)
  // Linear theory: continue the z = 0 surface velocities to z = eta by one Taylor term
  // (hydro/surface_velocity.h linear_at_eta). Right for a linear sea only: the eta of a real,
  // nonlinear sea holds bound waves whose linear velocities already carry that term.
  bool linear_taylor = false;
  double cutoff_hz = 0;                         // time-integral cut-off; 0 = automatic rule
  // Anti-alias filter: low-pass eta to the band the grid and frame rate resolve
  // (waves/resolved_band.h ResolvedBandOf(dx, dy, dt), deep water, 0.8 of the Nyquist limits;
  // hydro/denoise.h BandLimitEta) before the denoising and the surface velocities.
  bool anti_alias = true;
  // Noise-aware Wiener low-pass of eta (hydro/denoise.h): auto (when the measured noise floor is
  // >= 5% of std(eta)), on (always), off.
  std::string denoise = "auto";
  // --denoise dispersion: the Wiener gain and then only the dispersion shell, widened by the
  // Doppler shift of a current up to this speed (m/s; hydro/denoise.h shell_filter).
  double current_max = 0.3;
  // Cells whose eta_std (eta.nc of whvs reconstruct) exceeds this multiple of the record's
  // median eta_std are treated as gaps (filled like missing cells, NaN in the outputs); 0 = off.
  double eta_std_gap = 0;
  PotentialSolverOptions solver;                // --solver, --lambda, --fit-level, --edge-mode
  std::filesystem::path truth;                  // synthetic run folder or its velocity.nc
  double metrics_margin = 8.0;                  // m, interior metrics
  bool vtk = false;                             // write vtk/
  int vtk_every = 1;                            // every N-th frame
  int figures = 4;                              // number of Fig. 6a-style PNGs (0 = none)
  std::string frames;                           // "A:B" (frame indices, B exclusive); "" = all
  bool overwrite = false;
  void Check() const;                           // throws whvs::Error naming the option
};

// Runs everything and returns summary.json's content.
nlohmann::json RunVelocity(const VelocityOptions& options);

// The subsurface solvers this build has (--solver), "direct" first; registers the network
// solver with PotentialSolver where the build has libtorch.
std::vector<std::string> VelocitySolverNames();

// A short human-readable report of a summary (the metrics table when present).
std::string FormatVelocitySummary(const nlohmann::json& summary);

}  // namespace whvs
