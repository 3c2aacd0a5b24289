// Pieces of the occlusion study (paper Fig. 5; pipeline/occlusion_study.h runs it): errors
// over a selected part of the sea-frame grid (the occluded area, the rest, a band) and the
// harmonic hole filling the study applies to a reconstruction before comparing it where it
// has no data.
//
// Fields are flat (ny, nx) or (nt, ny, nx) float arrays, row-major, NaN = no value.
#pragma once

#include <cstdint>
#include <vector>

namespace whvs {

// Error of an estimate against a reference over the selected samples.
struct AreaError {
  double mean_abs = 0;  // mean |estimate - reference| over the compared samples (NaN if none)
  double rmse = 0;      // sqrt(mean (estimate - reference)^2) (NaN if none)
  double bias = 0;      // mean (estimate - reference) (NaN if none)
  long samples = 0;     // compared samples: selected, reference finite, estimate finite
  long selected = 0;    // selected samples where the reference is finite
  double coverage = 0;  // samples / selected (NaN if nothing is selected)
};

// estimate, reference, select: the same length (select non-zero = in the area). Throws
// whvs::Error when the lengths differ.
AreaError CompareOver(const std::vector<float>& estimate, const std::vector<float>& reference,
                      const std::vector<uint8_t>& select);

// Fills the NaN nodes of `field` (ny x nx) that lie in `domain` (ny x nx, non-zero = inside)
// with the discrete harmonic interpolant of the finite nodes: each filled node is the mean
// of its 4-neighbours inside the domain (5-point Laplace equation; the finite nodes are
// fixed, the domain's edge is zero-flux), solved by successive over-relaxation to a change
// below `tolerance` (m) per sweep. So a hole enclosed by finite nodes of a linear surface is
// filled with that plane exactly, and a hole at the domain's edge is extended smoothly from
// its finite side. Nodes of a part of the domain that holds no finite node stay NaN; nodes
// outside the domain are not touched. Returns the number of nodes filled.
long FillHolesHarmonic(float* field, int ny, int nx, const uint8_t* domain, double tolerance = 1e-5,
                       int max_sweeps = 20000);

}  // namespace whvs
