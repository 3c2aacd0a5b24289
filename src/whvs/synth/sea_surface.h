// The synthetic sea surface eta(X, Y, t) in the sea frame (Z up, mean level Z = 0),
// synthesized by FFT on periodic grids ("cascades") that cover disjoint wavenumber bands:
// a large coarse grid for the energetic waves and finer, smaller grids (rotated, with
// incommensurate periods, so that no tiling shows in the camera footprint) for the short
// waves and the capillary-gravity roughness the cameras see.
// Each cascade holds eta and its spectral slopes on its grid; the surface at any (X, Y) is
// the sum over cascades of the interpolated grids (bicubic on the coarse cascade, bilinear
// on the fine ones). That interpolated sum IS the ground-truth surface: the renderer, the
// ground-truth NetCDF and the ground-truth disparity all evaluate this same function.
#pragma once

#include <complex>
#include <cstdint>
#include <memory>
#include <vector>

#include "whvs/synth/spectrum.h"

namespace whvs {

struct CascadeOptions {
  double length = 400;      // period of the square grid, m
  int n = 1024;             // grid points per side (power of two)
  double k_min = 0;         // band [k_min, k_max) of |k| this cascade holds, rad/m
  double k_max = 4;
  double rotation = 0;      // grid rotation in the sea frame, rad
};

// One deterministic travelling wave eta = amplitude cos(kx X + ky Y - w t + phase) (tests,
// analytic cases). The wavenumber must lie on the grid of the cascade whose band holds |k|,
// i.e. (kx, ky) = R(rotation) (2 pi / length) (i, j) with integers i, j (for the default
// coarse cascade: (2 pi / 400)(i, j), |k| < 4 rad/m); it is snapped to that grid point and
// SeaOptions::Check throws if the snap would move it by more than 1% of the grid spacing.
struct PlaneWave {
  double amplitude = 0;  // m
  double kx = 0;         // wavenumber vector in the sea frame, rad/m
  double ky = 0;
  double phase = 0;      // rad
};

struct SeaOptions {
  JonswapOptions spectrum;  // the energetic sea
  double depth = 0;         // water depth, m; <= 0 means deep water
  uint64_t seed = 1;        // random phases
  // Short-wave tail: for k above this multiple of the peak wavenumber the spectrum is
  // blended (continuously) into a saturation range B(k) = k^4 F(k) = roughness_b
  // (Phillips-type k^-4 tail, the texture cameras see). 0 disables the tail.
  double tail_start_kp = 3.0;
  double roughness_b = 0.004;  // saturation level of the short-wave tail (dimensionless)
  double k_cutoff = 350;       // highest wavenumber synthesized, rad/m
  bool second_order = false;   // add second-order bound waves (coarse cascade; bound_waves.h)
  int second_order_waves = 3000;  // the most energetic coarse waves that interact, [1, 65535]
  // Band limit (0 = none): only free waves with |k| <= band_k_max and w <= band_omega_max (and
  // bound waves with |K|, |Omega| within them); phases as in the unlimited sea (see .cc).
  double band_k_max = 0;       // rad/m
  double band_omega_max = 0;   // rad/s
  // Cascades; empty means the default set (400 m/1024, 29.2 m/1024, 2.3 m/512 with the band
  // edges at 4 and 54 rad/m, rotations 0, 0.61, 1.13 rad).
  std::vector<CascadeOptions> cascades;
  // When non-empty these waves replace the random spectrum (and the tail) entirely.
  std::vector<PlaneWave> plane_waves;
  // Throws whvs::Error naming the field ("sea.hs: must be > 0 m, got -1"). Each cascade needs
  // k_max <= 0.55 * its grid Nyquist pi n / length (>= ~4 samples per shortest wavelength,
  // so the interpolation stays accurate) and the bands must not overlap.
  void Check() const;
  // The cascades used: `cascades`, or the default set when it is empty.
  std::vector<CascadeOptions> EffectiveCascades() const;
  static std::vector<CascadeOptions> DefaultCascades(double k_cutoff);
};

struct SurfaceSample {
  double eta = 0;    // elevation, m
  double eta_x = 0;  // d eta / dX
  double eta_y = 0;  // d eta / dY
};

struct Velocity {
  double u = 0, v = 0, w = 0;  // m/s in the sea frame (X, Y, Z)
};

class SeaSurface {
 public:
  explicit SeaSurface(const SeaOptions& options);
  ~SeaSurface();

  // Evolves all cascades to time t (s): one set of inverse FFTs. Not thread-safe;
  // the Evaluate* calls below are thread-safe between SetTime calls.
  void SetTime(double t);
  double time() const;

  // The surface at the current time (sum over cascades, see file comment).
  SurfaceSample Evaluate(double x, double y) const;
  double Height(double x, double y) const;
  // Only the coarse cascade (for ray marching) and a bound on what the others add.
  SurfaceSample EvaluateCoarse(double x, double y) const;
  double HeightCoarse(double x, double y) const;  // eta of the coarse cascade only (cheaper)
  double FineHeightBound() const;     // max over the grid of |sum of fine cascades|
  double MaxAbsHeight() const;        // bound on |eta| at the current time
  double MaxCoarseSlope() const;      // max |grad eta_coarse| at the current time
  // The three bounds are rigorous for the interpolated fields: FineHeightBound sums the grid
  // maxima of the (bilinear, hence convex) fine cascades; the coarse bounds add to the grid
  // maximum the Catmull-Rom overshoot bound (max|D_xx| + 1.25 max|D_yy|) / 8 from the grid's
  // second differences (a fraction of a percent for the resolved spectrum). MaxCoarseSlope
  // bounds the interpolated slope grids; the derivative of the interpolated height differs
  // from those by O((k dx)^2).

  // Linear-theory velocity at (x, y, z), z <= 0 (z = 0 is the linear "surface" value;
  // finite depth uses cosh/sinh profiles). Computed on demand for a set of depths on the
  // cascade grids: call PrepareVelocities({z...}) after SetTime, then EvaluateVelocity with
  // one of those z. Cascades whose e^{k_min z} < 1e-6 are skipped at that depth.
  // PrepareVelocities is not thread-safe (like SetTime); SetTime discards prepared depths.
  void PrepareVelocities(const std::vector<double>& depths);
  Velocity EvaluateVelocity(double x, double y, double z) const;

  // The velocity at the free surface z = eta(x, y), second order in steepness:
  // u(0) + eta du1/dz(0). With second_order, u(0) includes the bound waves' velocity and the
  // Taylor term is that of the interacting waves (second_order_waves) only, consistent with
  // their bound waves (see .cc). Without it this is the linear field continued to z = eta by
  // one Taylor term, which over-weights short waves on long-wave crests (e^{k eta} - 1 ~ k eta).
  // Call PrepareSurfaceVelocities after SetTime (not thread-safe, like PrepareVelocities).
  void PrepareSurfaceVelocities();
  Velocity EvaluateSurfaceVelocity(double x, double y) const;

  // Time derivative d eta / dt at the current time (with the bound waves when second_order).
  double EvaluateDetaDt(double x, double y) const;

  // The realized (discrete) variance of eta summed over all components, and the part of
  // it in the JONSWAP band (coarse cascade); 4 sqrt(var) is the realized Hm0.
  double DiscreteVariance() const;
  const SeaOptions& options() const;
  // Peak wavenumber of the input spectrum (rad/m).
  double PeakWavenumber() const;

  // The directional wavenumber spectrum synthesized, m^2/(rad/m)^2 (JONSWAP blended into the
  // saturation tail, see sea_surface.cc), zero above k_cutoff; 0 for plane-wave seas.
  double SpectralDensity(double kx, double ky) const;
  // One cascade alone (c = 0 is the coarse one), interpolated as in Evaluate.
  int CascadeCount() const;
  SurfaceSample EvaluateCascade(int c, double x, double y) const;
  // As Evaluate, with the slopes of cascade c scaled by slope_weight[c] (CascadeCount()
  // entries; heights are not scaled): the renderer's pixel-footprint filter, in one pass.
  SurfaceSample EvaluateFiltered(double x, double y, const float* slope_weight) const;
  // Tells the memory system that (x, y) will be evaluated soon: a software prefetch of the
  // fine cascades' cells there (their grids are too large for the caches and a pixel's
  // lookups barely share cells with its neighbours'). Changes no result.
  void Prefetch(double x, double y) const;
  // Variance of the linear surface velocity |u(0)|^2 = u^2 + v^2 + w^2 summed over all
  // components (m^2 s^-2): the velocity counterpart of DiscreteVariance.
  double SurfaceVelocityVariance() const;
  // Second order: the share of the coarse free waves' variance held by the interacting waves
  // (0 without second order), and the number of bound-wave pairs.
  double BoundWaveRetainedFraction() const;
  size_t BoundPairCount() const;
  // Number of synthesized (non-zero) components over all cascades.
  size_t ComponentCount() const;
  // The part of DiscreteVariance held by cascade c (linear components only: the
  // second-order bound waves are not counted in either), m^2.
  double CascadeVariance(int c) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace whvs
