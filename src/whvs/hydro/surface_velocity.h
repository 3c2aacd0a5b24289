// Nonlinear surface velocities from the measured free surface, WHVS-Net Eqs. (1)-(3)
// (paper §2.5, derivation §4.5):
//
//   T    = -g eta + 1/2 (d eta/dt)^2 / (1 + |grad eta|^2)                    (3)
//   Phi^s = ∫0^t T dt                  (surface potential, Eq. 25)
//   U_z  = (d eta/dt + grad eta . grad Phi^s) / (1 + |grad eta|^2)           (1)
//   U_eta = (U_x, U_y) = grad Phi^s - grad eta U_z                           (2)
//
// ∫0^t grad T dt = grad ∫0^t T dt (both operators are linear and act on different axes), so
// one regularized time integral per cell suffices. The integral is done in the frequency
// domain (hydro/derivatives.h) with the high-pass H(f) = r^8/(1+r^8), r = f/f_c, and
//   f_c = max(2 / T_record, 0.1 f_p)       (overridable: cutoff_hz, cutoff_fraction)
// where T_record = nt * dt and f_p is the record's spectral peak (RecordPeakFrequency): the
// lowest frequency a record can resolve is 1/T_record, and for wind seas and swell the energy
// below 0.5 f_p is negligible (JONSWAP: < 1e-6 of the peak density), so the filter removes the
// 1/omega singularity, the mean, trends (offset of the mean plane, slow drift of a rig) and
// infragravity motion, not the wind sea. The price: the high-pass also removes the projection
// of each (truncated) wave on the ~2 f_c T mirrored modes below f_c, a relative error of about
// sqrt(2 f_c T) / (pi f T) on U_x, U_y (hydro_test: 1.5% for T = 256 s, f_c = 0.035 Hz,
// f = 0.35 Hz; 3% for T = 64 s), so a lower f_c or a longer record is more accurate, as long as
// the record has no low-frequency junk between the two.
//
// Schemes (time derivative / space gradient): "paper" = backward3 / central2 as in the paper;
// "spectral" = spectral / spectral (FFTs of odd extensions, see derivatives.h) — the default, because it
// is the most accurate one measured (README table, hydro_test): on an A1-like 4 Hz record the
// backward three-point difference costs about (omega dt)^2/3 of amplitude and a phase lag at the
// peak (omega dt = 0.55 at 0.35 Hz).
//
// Missing cells (NaN) are filled frame by frame (FillMissing: push-pull + Laplace smoothing)
// before any derivative, so a gap never spreads NaN through the FFTs; the outputs are NaN at the
// cells that were missing. Velocities are in m/s in the sea frame, Z up.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "whvs/hydro/derivatives.h"
#include "whvs/hydro/record.h"

namespace whvs {

struct SurfaceVelocityOptions {
  TimeDerivative time_derivative = TimeDerivative::kSpectral;   // d eta / dt
  SpaceDerivative space_derivative = SpaceDerivative::kSpectral;  // grad eta, grad Phi^s
  double g = 9.81;               // gravitational acceleration, m s-2
  double cutoff_hz = 0;          // high-pass cut-off of the time integral; 0 = the rule above
  double cutoff_fraction = 0.1;  // f_c >= cutoff_fraction * f_p
  int filter_order = 4;          // p of H(f)
  bool nonlinear = true;         // false: linear theory (T = -g eta, U_z = d eta/dt, U = grad Phi^s)
  // Linear theory only: continue its velocities at z = 0 to the free surface z = eta by one
  // Taylor term, U(eta) = U(0) + eta dU/dz(0), with dU/dz from the surface field itself (an
  // irrotational, incompressible flow: d(u, v)/dz = grad w, dw/dz = -div(u, v)), exact to second
  // order for a linear sea. A nonlinear sea's eta holds bound waves whose linear velocities
  // already carry most of that term, so there it counts it twice (docs/results.md). false: the
  // velocities at z = 0 (linear theory's own level).
  bool linear_at_eta = false;
  void Check() const;            // throws whvs::Error naming the field
  // Sets both derivative schemes from a name: "spectral" or "paper".
  void SetScheme(const std::string& name);
};

struct SurfaceVelocity {
  GridRecord ux, uy, uz;          // m/s at z = eta (linear theory: at z = 0 unless linear_at_eta), NaN where eta was missing
  GridRecord eta_filled;          // eta with the gaps filled (input of the subsurface fit)
  std::vector<uint8_t> missing;   // 1 where eta was NaN, (t, y, x)
  double cutoff_hz = 0;           // f_c used
  double peak_hz = 0;             // f_p measured (0 if not needed / record too short)
};

// Needs nt >= 3 frames (throws otherwise). `eta` is not modified.
SurfaceVelocity ComputeSurfaceVelocity(const GridRecord& eta, const SurfaceVelocityOptions& options);

}  // namespace whvs
