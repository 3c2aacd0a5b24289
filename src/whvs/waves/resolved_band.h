// The band of waves a gridded record eta(t, y, x) can represent: what the grid spacing and the
// frame rate resolve. `whvs synth` band-limits its velocity truth to it and `whvs velocity`
// low-passes eta to it (its anti-alias filter), so that a measured velocity is compared with
// the part of the sea the record could have seen; both record the band they used.
//
//   omega_max = fraction * pi / dt                      (the frame rate's Nyquist, times fraction)
//   k_max     = min(fraction * pi / max(dx, dy), k(omega_max))
// with k(omega) the free-wave wavenumber of omega^2 = g k tanh(k h). A free wave with
// |k| > k(omega_max) oscillates faster than the frames resolve (it aliases in time even where
// the grid resolves it in space), so the wavenumber limit includes it. `fraction` < 1 keeps
// the band off the Nyquist limits, where a finite, non-periodic record cannot tell a wave from
// its alias; 0.8 is the default of both commands.
#pragma once

namespace whvs {

constexpr double kResolvedBandFraction = 0.8;

struct ResolvedBand {
  double k_max = 0;      // rad/m
  double omega_max = 0;  // rad/s
  double fraction = 0;   // of the Nyquist limits
  double f_max_hz() const;
};

// Throws whvs::Error naming the argument when dx, dy, dt are not > 0 or fraction is not in (0, 1].
// depth <= 0 means deep water.
ResolvedBand ResolvedBandOf(double dx, double dy, double dt, double depth = 0,
                            double fraction = kResolvedBandFraction, double g = 9.81);

}  // namespace whvs
