// Gridding scattered sea-frame points onto a regular (X, Y) grid (gridding.h).
//
// mean: each point goes to the cell of its nearest grid point (cells of size dx centred on
//   the grid points, half-open [x_i - dx/2, x_i + dx/2)); per-thread sums, reduced per cell.
// idw:  the points are bucketed by nearest grid point (counting sort, with a margin of
//   ceil(radius / dx) cells around the grid), and each grid point averages the points within
//   `radius` with weights 1 / max(r, 1e-6 dx)^p.
// Hole filling (max_fill > 0, and "linear"): an empty cell is filled when, along the row, the
//   column or one of the two diagonals, it lies in a run of at most max_fill empty cells with
//   valid cells at both ends: the estimate along that line is the linear interpolation
//   between the two ends, and the lines found are averaged with weights 1 / (run length in
//   metres). Only cells valid before filling are used, so filling never extrapolates beyond
//   the footprint's edge and never chains.
#include "whvs/geometry/gridding.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>
#include <omp.h>

#include "whvs/core/error.h"

namespace whvs {

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Index of the nearest grid point along one axis, or -1 outside [-margin, n + margin).
inline long NearestIndex(double x, double x0, double dx, long n, long margin) {
  const double f = std::floor((x - x0) / dx + 0.5);
  if (!(f >= -double(margin) && f < double(n + margin))) return std::numeric_limits<long>::min();
  return long(f);
}

// The variance of a weighted mean of points whose errors are correlated in groups of
// points_per_error (gridding.h PointErrors): mean sigma^2 / max(1, N_eff / points_per_error).
float MeanSigma(double sum_w, double sum_w2, double sum_w_var, double points_per_error) {
  if (!(sum_w > 0)) return kNaN;
  const double n_eff = sum_w * sum_w / sum_w2;
  return float(std::sqrt(sum_w_var / sum_w / std::max(1.0, n_eff / points_per_error)));
}

void MeanBinning(const std::vector<Eigen::Vector3f>& points, const GridSpec& g, int min_points,
                 const PointErrors* errors, GriddedSurface* out) {
  const size_t cells = size_t(g.nx) * g.ny;
  const int threads = omp_get_max_threads();
  std::vector<std::vector<double>> sums(threads), var_sums(threads);
  std::vector<std::vector<int>> counts(threads), var_counts(threads);
  const long n = long(points.size());
  int used = 1;
#pragma omp parallel
  {
    const int tid = omp_get_thread_num();
#pragma omp single
    used = omp_get_num_threads();
    std::vector<double>& s = sums[tid];
    std::vector<int>& c = counts[tid];
    s.assign(cells, 0.0);
    c.assign(cells, 0);
    if (errors) var_sums[tid].assign(cells, 0.0), var_counts[tid].assign(cells, 0);
#pragma omp for schedule(static)
    for (long k = 0; k < n; ++k) {
      const Eigen::Vector3f& p = points[k];
      if (!p.allFinite()) continue;
      const long i = NearestIndex(p.x(), g.x0, g.dx, g.nx, 0);
      const long j = NearestIndex(p.y(), g.y0, g.dx, g.ny, 0);
      if (i < 0 || j < 0) continue;
      const size_t q = size_t(j) * g.nx + i;
      s[q] += p.z();
      c[q] += 1;
      if (errors && std::isfinite(errors->sigma[size_t(k)]))
        var_sums[tid][q] += double(errors->sigma[size_t(k)]) * errors->sigma[size_t(k)], var_counts[tid][q] += 1;
    }
  }
  out->eta.assign(cells, kNaN);
  out->count.assign(cells, 0);
  if (errors) out->eta_std.assign(cells, kNaN);
#pragma omp parallel for schedule(static)
  for (long q = 0; q < long(cells); ++q) {
    double s = 0, sv = 0;
    int c = 0, cv = 0;
    for (int t = 0; t < used; ++t) {
      s += sums[t][q];
      c += counts[t][q];
      if (errors) sv += var_sums[t][q], cv += var_counts[t][q];
    }
    out->count[q] = c;
    if (c >= min_points && c > 0) {
      out->eta[q] = float(s / c);
      if (errors) out->eta_std[q] = MeanSigma(cv, cv, sv, errors->points_per_error);
    }
  }
}

void InverseDistance(const std::vector<Eigen::Vector3f>& points, const GridSpec& g, double radius, double power,
                     int min_points, const PointErrors* errors, GriddedSurface* out) {
  const long m = long(std::ceil(radius / g.dx));
  const long bw = g.nx + 2 * m, bh = g.ny + 2 * m;
  WHVS_CHECK(double(bw) * double(bh) < double(1L << 31), "gridding: the idw radius ", radius,
             " m is too large for the grid");
  const size_t buckets = size_t(bw) * bh;
  // Counting sort of the points into buckets (by nearest grid point, margin m).
  std::vector<int> bucket_of(points.size());
  std::vector<int> start(buckets + 1, 0);
  for (size_t k = 0; k < points.size(); ++k) {
    const Eigen::Vector3f& p = points[k];
    int b = -1;
    if (p.allFinite()) {
      const long i = NearestIndex(p.x(), g.x0, g.dx, g.nx, m);
      const long j = NearestIndex(p.y(), g.y0, g.dx, g.ny, m);
      if (i != std::numeric_limits<long>::min() && j != std::numeric_limits<long>::min())
        b = int((j + m) * bw + (i + m));
    }
    bucket_of[k] = b;
    if (b >= 0) ++start[b + 1];
  }
  for (size_t b = 0; b < buckets; ++b) start[b + 1] += start[b];
  std::vector<float> sx(start[buckets]), sy(start[buckets]), sz(start[buckets]), ss(errors ? start[buckets] : 0);
  {
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (size_t k = 0; k < points.size(); ++k) {
      const int b = bucket_of[k];
      if (b < 0) continue;
      const int q = fill[b]++;
      sx[q] = points[k].x();
      sy[q] = points[k].y();
      sz[q] = points[k].z();
      if (errors) ss[q] = errors->sigma[k];
    }
  }
  const size_t cells = size_t(g.nx) * g.ny;
  out->eta.assign(cells, kNaN);
  out->count.assign(cells, 0);
  if (errors) out->eta_std.assign(cells, kNaN);
  const double r2 = radius * radius;
  const double eps = 1e-6 * g.dx;
  const bool square = power == 2.0;
#pragma omp parallel for schedule(dynamic, 4)
  for (long j = 0; j < g.ny; ++j) {
    const double gy = g.y(int(j));
    for (long i = 0; i < g.nx; ++i) {
      const double gx = g.x(int(i));
      double sw = 0, swz = 0, vw = 0, vw2 = 0, vwv = 0;
      int count = 0;
      // Grid point (i, j) is bucket (i + m, j + m); its neighbours within m buckets.
      for (long bj = j; bj <= j + 2 * m; ++bj) {
        const size_t row = size_t(bj) * bw;
        const int q0 = start[row + i], q1 = start[row + i + 2 * m + 1];
        for (int q = q0; q < q1; ++q) {
          const double ddx = sx[q] - gx, ddy = sy[q] - gy;
          const double d2 = ddx * ddx + ddy * ddy;
          if (d2 > r2) continue;
          const double w = square ? 1.0 / std::max(d2, eps * eps)
                                  : std::pow(std::max(std::sqrt(d2), eps), -power);
          sw += w;
          swz += w * sz[q];
          ++count;
          if (errors && std::isfinite(ss[q])) vw += w, vw2 += w * w, vwv += w * double(ss[q]) * ss[q];
        }
      }
      const size_t c = size_t(j) * g.nx + i;
      out->count[c] = count;
      if (count >= min_points && count > 0) {
        out->eta[c] = float(swz / sw);
        if (errors) out->eta_std[c] = MeanSigma(vw, vw2, vwv, errors->points_per_error);
      }
    }
  }
}

// Fills the holes of `eta` (the cells found from the heights) in `field` (eta itself, or
// another field valid where eta is: its sigmas).
void FillHoles(const GridSpec& g, int max_fill, const std::vector<float>& eta, std::vector<float>* field) {
  const std::vector<float> src = eta, values = *field;
  const int nx = g.nx, ny = g.ny;
  static const int kDir[4][2] = {{1, 0}, {0, 1}, {1, 1}, {1, -1}};
  static const double kLen[4] = {1.0, 1.0, std::sqrt(2.0), std::sqrt(2.0)};
  auto at = [&](int i, int j) -> float {
    if (i < 0 || j < 0 || i >= nx || j >= ny) return kNaN;
    return src[size_t(j) * nx + i];
  };
#pragma omp parallel for schedule(dynamic, 8)
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      if (std::isfinite(src[size_t(j) * nx + i])) continue;
      double sw = 0, swz = 0;
      for (int k = 0; k < 4; ++k) {
        const int di = kDir[k][0], dj = kDir[k][1];
        int a = 0, b = 0;
        float va = kNaN, vb = kNaN;
        for (int s = 1; s <= max_fill; ++s) {  // forward: at most max_fill - 1 empty cells before
          const float v = at(i + s * di, j + s * dj);
          if (std::isfinite(v)) {
            a = s;
            va = values[size_t(j + s * dj) * nx + (i + s * di)];
            break;
          }
        }
        if (a == 0) continue;
        for (int s = 1; s + a - 1 <= max_fill; ++s) {  // run length a + s - 1 <= max_fill
          const float v = at(i - s * di, j - s * dj);
          if (std::isfinite(v)) {
            b = s;
            vb = values[size_t(j - s * dj) * nx + (i - s * di)];
            break;
          }
        }
        if (b == 0) continue;
        const double z = (double(va) * b + double(vb) * a) / (a + b);
        const double w = 1.0 / ((a + b) * kLen[k]);
        sw += w;
        swz += w * z;
      }
      if (sw > 0) (*field)[size_t(j) * nx + i] = float(swz / sw);
    }
}

}  // namespace

void GridSpec::Check() const {
  WHVS_CHECK(std::isfinite(dx) && dx > 0, "grid.dx: must be > 0 m, got ", dx);
  WHVS_CHECK(std::isfinite(x0) && std::isfinite(y0), "grid: x0, y0 must be finite, got ", x0, ", ", y0);
  WHVS_CHECK(nx >= 1 && ny >= 1, "grid: nx, ny must be >= 1, got ", nx, " x ", ny);
  WHVS_CHECK(double(nx) * double(ny) <= double(1L << 30), "grid: ", nx, " x ", ny, " cells is too many");
}

void GriddingOptions::Check() const {
  WHVS_CHECK(interpolator == "mean" || interpolator == "idw" || interpolator == "linear",
             "gridding.interpolator: unknown '", interpolator, "' (known: mean, idw, linear)");
  WHVS_CHECK(std::isfinite(radius), "gridding.radius: must be finite, got ", radius);
  WHVS_CHECK(min_points >= 1, "gridding.min_points: must be >= 1, got ", min_points);
  WHVS_CHECK(max_fill >= 0, "gridding.max_fill: must be >= 0 cells, got ", max_fill);
  WHVS_CHECK(std::isfinite(idw_power) && idw_power > 0, "gridding.idw_power: must be > 0, got ", idw_power);
}

GriddedSurface GridPoints(const std::vector<Eigen::Vector3f>& points, const GridSpec& grid,
                          const GriddingOptions& options, const PointErrors* errors) {
  grid.Check();
  options.Check();
  WHVS_CHECK(!points.empty(), "gridding: no points given");
  if (errors) {
    WHVS_CHECK(errors->sigma.size() == points.size(), "gridding: ", errors->sigma.size(), " point errors for ",
               points.size(), " points");
    WHVS_CHECK(std::isfinite(errors->points_per_error) && errors->points_per_error >= 1,
               "gridding: points_per_error must be >= 1, got ", errors->points_per_error);
  }
  GriddedSurface out;
  int max_fill = options.max_fill;
  if (options.interpolator == "idw") {
    const double radius = options.radius > 0 ? options.radius : 1.5 * grid.dx;
    InverseDistance(points, grid, radius, options.idw_power, options.min_points, errors, &out);
  } else {
    MeanBinning(points, grid, options.min_points, errors, &out);
    if (options.interpolator == "linear" && max_fill == 0) max_fill = 2;
  }
  if (max_fill > 0) {
    if (errors) FillHoles(grid, max_fill, out.eta, &out.eta_std);
    FillHoles(grid, max_fill, out.eta, &out.eta);
  }
  out.valid.resize(out.eta.size());
  for (size_t q = 0; q < out.eta.size(); ++q) out.valid[q] = std::isfinite(out.eta[q]) ? 1 : 0;
  return out;
}

Eigen::Vector2d MeanSquareSlopes(const GriddedSurface& surface, const GridSpec& g, int lag) {
  WHVS_CHECK(lag >= 1, "MeanSquareSlopes: lag must be >= 1 cell, got ", lag);
  const bool with_std = surface.eta_std.size() == surface.eta.size();
  float limit = std::numeric_limits<float>::infinity();
  if (with_std) {
    std::vector<float> s;
    for (float v : surface.eta_std)
      if (std::isfinite(v)) s.push_back(v);
    if (!s.empty()) {
      std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
      limit = s[s.size() / 2];
    }
  }
  auto good = [&](size_t q) {
    return std::isfinite(surface.eta[q]) && (!with_std || (std::isfinite(surface.eta_std[q]) && surface.eta_std[q] <= limit));
  };
  Eigen::Vector2d out(0, 0);
  const int steps[2][2] = {{lag, 0}, {0, lag}};
  for (int axis = 0; axis < 2; ++axis) {
    double sum = 0;
    long n = 0;
    for (int j = 0; j + steps[axis][1] < g.ny; ++j)
      for (int i = 0; i + steps[axis][0] < g.nx; ++i) {
        const size_t a = size_t(j) * g.nx + i, b = size_t(j + steps[axis][1]) * g.nx + i + steps[axis][0];
        if (!good(a) || !good(b)) continue;
        const double d = double(surface.eta[b]) - surface.eta[a];
        const double noise = with_std ? double(surface.eta_std[a]) * surface.eta_std[a] +
                                            double(surface.eta_std[b]) * surface.eta_std[b]
                                      : 0.0;
        sum += d * d - noise;
        ++n;
      }
    const double len = lag * g.dx;
    out[axis] = n > 0 ? std::max(0.0, sum / double(n)) / (len * len) : 0.0;
  }
  return out;
}

GridSpec GridAround(const std::vector<Eigen::Vector3f>& points, double dx) {
  WHVS_CHECK(std::isfinite(dx) && dx > 0, "GridAround: dx must be > 0 m, got ", dx);
  std::vector<float> xs, ys;
  xs.reserve(points.size());
  ys.reserve(points.size());
  for (const Eigen::Vector3f& p : points)
    if (p.allFinite()) {
      xs.push_back(p.x());
      ys.push_back(p.y());
    }
  WHVS_CHECK(!xs.empty(), "GridAround: no finite points given");
  auto percentile = [](std::vector<float>* v, double q) {
    const size_t k = size_t(std::llround(q * double(v->size() - 1)));
    std::nth_element(v->begin(), v->begin() + k, v->end());
    return double((*v)[k]);
  };
  const double xlo = percentile(&xs, 0.005), xhi = percentile(&xs, 0.995);
  const double ylo = percentile(&ys, 0.005), yhi = percentile(&ys, 0.995);
  GridSpec g;
  g.dx = dx;
  // Grid points on multiples of dx (grids of different frames line up), rounded outwards.
  const double i0 = std::floor(xlo / dx), i1 = std::ceil(xhi / dx);
  const double j0 = std::floor(ylo / dx), j1 = std::ceil(yhi / dx);
  WHVS_CHECK((i1 - i0 + 1) * (j1 - j0 + 1) <= double(1L << 30), "GridAround: spacing ", dx,
             " m gives too many cells for the extent [", xlo, ", ", xhi, "] x [", ylo, ", ", yhi, "] m");
  g.x0 = i0 * dx;
  g.y0 = j0 * dx;
  g.nx = int(i1 - i0) + 1;
  g.ny = int(j1 - j0) + 1;
  return g;
}

GridSpec GridAroundResolved(const std::vector<Eigen::Vector3f>& points, double dx, double points_per_sample,
                            double min_points_per_cell, double* x_cut) {
  GridSpec g = GridAround(points, dx);
  if (x_cut) *x_cut = std::numeric_limits<double>::quiet_NaN();
  if (min_points_per_cell <= 0) return g;
  WHVS_CHECK(std::isfinite(points_per_sample) && points_per_sample > 0,
             "GridAroundResolved: points_per_sample must be > 0, got ", points_per_sample);
  // Points per cell, column by column (X index).
  std::vector<std::unordered_map<int, double>> columns(size_t(g.nx));
  for (const Eigen::Vector3f& p : points) {
    if (!p.allFinite()) continue;
    const long i = std::lround((p.x() - g.x0) / dx), j = std::lround((p.y() - g.y0) / dx);
    if (i < 0 || i >= g.nx || j < 0 || j >= g.ny) continue;
    columns[size_t(i)][int(j)] += points_per_sample;
  }
  // A column's density: its points over the cells between its first and last occupied cell.
  std::vector<double> density(size_t(g.nx), 0), total(size_t(g.nx), 0);
  for (size_t i = 0; i < columns.size(); ++i) {
    int lo = g.ny, hi = -1;
    for (const auto& [j, c] : columns[i]) total[i] += c, lo = std::min(lo, j), hi = std::max(hi, j);
    density[i] = hi >= lo ? total[i] / double(hi - lo + 1) : 0;
  }
  // Smoothed over 5 columns, so that the sampling noise of one column does not cut the grid.
  std::vector<double> smooth(density.size(), 0);
  for (size_t i = 0; i < density.size(); ++i) {
    const size_t a = i < 2 ? 0 : i - 2, b = std::min(density.size(), i + 3);
    for (size_t k = a; k < b; ++k) smooth[i] += density[k] / double(b - a);
  }
  const size_t densest = size_t(std::max_element(total.begin(), total.end()) - total.begin());
  for (size_t i = densest; i < smooth.size(); ++i) {
    if (smooth[i] >= min_points_per_cell) continue;
    if (i == densest) break;  // even the densest column is sparse: keep the whole extent
    g.nx = int(i);            // columns 0 .. i-1
    if (x_cut) *x_cut = g.x(int(i));
    break;
  }
  return g;
}

}  // namespace whvs
