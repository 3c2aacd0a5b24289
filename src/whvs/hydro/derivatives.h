// Discrete derivatives, gap filling and the regularized time integral used by the surface
// velocities (hydro/surface_velocity.h). All schemes work on non-periodic records:
//
// * Finite differences (the paper's choice, WHVS-Net §2.5): backward three-point in time,
//   (3 f_n - 4 f_{n-1} + f_{n-2}) / (2 dt), with the forward three-point / central formula on
//   the first two samples; central differences in space, one-sided second order on the edges.
//   central4 is the fourth-order central stencil (falls back to second order at the edges).
// * Spectral derivative: the straight line through the two end values of the series (a cell's
//   time series, a grid row or column) is removed, the remainder (zero at both ends) is extended
//   oddly about the end samples (period 2(n-1)), so that it and its first derivative stay
//   continuous, differentiated by i*omega in the FFT domain, and the line's slope added back.
//   Only the second derivative jumps at the ends, so the error there is small (the even mirror
//   extension would force the derivative to zero at the ends). Nyquist bins are zeroed.
// * Time integral (the ∫0^t ∇T dt of Eqs. 1-2), in the frequency domain: the running integral
//   from the mirrored (even, half-sample symmetric, period 2n) FFT divided by i*omega, the
//   least-squares quadratic in t removed (an offset of eta gives a ramp, a trend a parabola), then
//   the high-pass gain H(f) = r^(2p) / (1 + r^(2p)), r = f / f_c (squared Butterworth of order p,
//   default 4) on the evenly mirrored result. H(0) = 0 exactly, so the result has zero mean and no
//   secular trend (drift) whatever the offset or trend of the input; above 2 f_c the gain differs
//   from 1 by less than 0.4% (p = 4). The cut-off is tied to the record and the spectrum by the
//   caller (SurfaceVelocityOptions: f_c = max(2 / T_record, 0.1 f_p)). Its cost is leakage: a
//   truncated wave of frequency f projects on the ~2 f_c T modes below f_c, a relative error of
//   about sqrt(2 f_c T) / (pi f T) (checked in hydro_test).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "whvs/hydro/record.h"

namespace whvs {

enum class TimeDerivative { kBackward3, kCentral2, kSpectral };
enum class SpaceDerivative { kCentral2, kCentral4, kSpectral };

// Names used on the command line and in summary.json: backward3|central2|spectral and
// central2|central4|spectral. Parse throws whvs::Error naming `what` for an unknown name.
std::string ToString(TimeDerivative d);
std::string ToString(SpaceDerivative d);
TimeDerivative ParseTimeDerivative(const std::string& name, const std::string& what);
SpaceDerivative ParseSpaceDerivative(const std::string& name, const std::string& what);

// df/dt of every cell's time series (the record must be gap-free: see FillMissing).
GridRecord TimeDerivativeOf(const GridRecord& f, TimeDerivative scheme);

// Gradient of one frame f (ny x nx, x fastest) into fx, fy (each ny * nx).
void SpatialGradient(const float* f, int ny, int nx, double dx, double dy, SpaceDerivative scheme,
                     float* fx, float* fy);

// The regularized time integral of every cell's series (see file comment), cut-off f_c (Hz),
// filter order p >= 1.
GridRecord IntegrateInTime(const GridRecord& f, double cutoff_hz, int order = 4);
// The filter gain H(f) used by IntegrateInTime.
double HighPassGain(double f_hz, double cutoff_hz, int order);

// Fills the NaN cells of every frame in place by push-pull interpolation (a pyramid of 2x2
// means of the valid cells, coarse values pulled back into the gaps bilinearly) followed by 30
// Jacobi (Laplace) smoothing sweeps over the filled cells only: smooth, bounded by the valid
// values around the gap, and O(cells) per frame. A frame with no valid cell becomes 0.
// Returns the missing mask (1 = was NaN), (t, y, x).
std::vector<uint8_t> FillMissing(GridRecord* f);

// Mean-over-cells Welch spectrum peak of the record (Hz), from up to 400 evenly spread cells
// (each series linearly detrended, Hann segments of up to 256 samples); 0 if nt < 16.
double RecordPeakFrequency(const GridRecord& f);

}  // namespace whvs
