// Gridding scattered sea-frame points onto a regular (X, Y) grid.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace whvs {

struct GridSpec {
  double x0 = 0, y0 = 0;   // first grid point, m
  double dx = 0.1;         // spacing, m (same in X and Y)
  int nx = 0, ny = 0;
  double x(int i) const { return x0 + i * dx; }
  double y(int j) const { return y0 + j * dx; }
  // Throws whvs::Error unless dx > 0, nx, ny >= 1 and the values are finite.
  void Check() const;
};

struct GriddingOptions {
  // "mean": average of the points within each cell (cells of size dx centred on the grid
  // points); "idw": inverse-distance weighting of points within `radius` of the grid point;
  // both leave NaN where no point contributes; "linear": Delaunay-free linear
  // interpolation via mean binning followed by hole filling of gaps up to max_fill cells.
  std::string interpolator = "mean";
  double radius = 0;       // for idw, m; <= 0: 1.5 dx
  int min_points = 1;      // minimum points per cell (mean) or within radius (idw)
  int max_fill = 0;        // fill holes up to this many cells wide by neighbour averaging
                           // (any interpolator; "linear" uses 2 when this is 0). A hole cell is
                           // filled when along the row, column or a diagonal it lies in a run
                           // of <= max_fill empty cells between two valid ones: the linear
                           // interpolations along those lines, averaged (weights 1 / run
                           // length); no extrapolation past the footprint's edge.
  double idw_power = 2;    // idw weights 1 / distance^idw_power
  // Throws whvs::Error naming the field (unknown interpolator, min_points < 1, ...).
  void Check() const;
};

struct GriddedSurface {
  std::vector<float> eta;      // (ny, nx) row-major, m, NaN where invalid
  std::vector<uint8_t> valid;  // (ny, nx), 1 where eta is finite
  std::vector<int> count;      // points per cell (mean) / within radius (idw)
  std::vector<float> eta_std;  // (ny, nx), m, 1 sigma of eta; only when PointErrors were given
};

// The height errors of the points: each point's 1-sigma error (m), and how many points share
// one error (points closer than the errors' correlation length: a cell's mean of N points has
// the variance mean(sigma^2) / max(1, N / points_per_error), N weighted as N_eff =
// (sum w)^2 / sum w^2 for idw). Filled cells take the same linear interpolation of the sigmas
// as of the heights.
struct PointErrors {
  std::vector<float> sigma;      // one per point, m (non-finite: left out of eta_std)
  double points_per_error = 1;   // >= 1
};

// points: (X, Y, Z) in the sea frame. Non-finite points are ignored; an empty cloud, a bad
// GridSpec or bad options are whvs::Error. count is filled before hole filling (filled cells
// keep count 0). errors (optional, one sigma per point): fills eta_std.
GriddedSurface GridPoints(const std::vector<Eigen::Vector3f>& points, const GridSpec& grid,
                          const GriddingOptions& options, const PointErrors* errors = nullptr);

// The mean square slopes of a gridded surface along X and Y (returned as (s_x^2, s_y^2)), from
// the differences of cells `lag` apart with the noise their eta_std claims removed:
// s^2 = mean((eta_b - eta_a)^2 - std_a^2 - std_b^2) / (lag dx)^2, clamped at 0, over the pairs
// whose eta_std are both at most the median (the better half of the surface: the slope
// statistics of a sea are the same everywhere, its noise is not). Without eta_std: the raw
// differences. No pair: 0.
Eigen::Vector2d MeanSquareSlopes(const GriddedSurface& surface, const GridSpec& grid, int lag);

// A grid covering the points' XY extent (percentiles 0.5..99.5) at spacing dx.
// Grid points lie on multiples of dx (x0 = floor(p0.5 / dx) dx, last >= p99.5), so grids
// of different frames line up. Throws for dx <= 0 or no finite point.
GridSpec GridAround(const std::vector<Eigen::Vector3f>& points, double dx);

// GridAround, its far end in X (the range direction of the sea frame) cut where the grid stops
// being resolved: at the first column beyond the densest one whose cells (from its first to
// its last occupied cell in Y; averaged over 5 columns) receive fewer than
// min_points_per_cell points on average. Each of `points` stands for
// points_per_sample points of one frame (a sample of every k-th point of n frames: k / n).
// min_points_per_cell <= 0: GridAround. *x_cut (when given): the cut's X, or NaN when none.
GridSpec GridAroundResolved(const std::vector<Eigen::Vector3f>& points, double dx, double points_per_sample,
                            double min_points_per_cell, double* x_cut = nullptr);

}  // namespace whvs
