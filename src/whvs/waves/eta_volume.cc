// eta(X, Y, t) volumes and point series (see eta_volume.h).
#include "whvs/waves/eta_volume.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "whvs/core/error.h"
#include "whvs/io/netcdf.h"

namespace whvs {
namespace {

// Checks that an axis is strictly increasing and evenly spaced (1e-3 relative tolerance:
// the files store double coordinates computed as x0 + i dx) and returns the spacing.
double EvenSpacing(const std::vector<double>& v, const std::string& what) {
  WHVS_CHECK(v.size() >= 2, what, ": needs at least 2 values, got ", v.size());
  const double d = (v.back() - v.front()) / double(v.size() - 1);
  WHVS_CHECK(std::isfinite(d) && d > 0, what, ": must be increasing");
  for (size_t i = 1; i < v.size(); ++i)
    WHVS_CHECK(std::abs(v[i] - v[i - 1] - d) <= 1e-3 * d, what, ": must be evenly spaced (step ",
               v[i] - v[i - 1], " at index ", i, ", mean step ", d, ")");
  return d;
}

}  // namespace

EtaVolume ReadEtaVolume(const std::filesystem::path& path) {
  WHVS_CHECK(std::filesystem::exists(path), path.string(), ": file not found");
  NetcdfReader r(path);
  const std::string f = path.string();
  for (const char* v : {"eta", "time", "x", "y"})
    WHVS_CHECK(r.HasVariable(v), f, ": no variable '", v, "' (expected an eta(time, y, x) file from whvs reconstruct or whvs synth)");
  const std::vector<std::string> dims = r.Dimensions("eta");
  WHVS_CHECK(dims == std::vector<std::string>({"time", "y", "x"}), f,
             ": variable 'eta' must have dimensions (time, y, x)");
  EtaVolume v;
  v.source = f;
  v.t = r.ReadDouble("time");
  v.x = r.ReadDouble("x");
  v.y = r.ReadDouble("y");
  const std::vector<size_t> shape = r.Shape("eta");
  v.nt = int(shape[0]);
  v.ny = int(shape[1]);
  v.nx = int(shape[2]);
  WHVS_CHECK(v.nt == int(v.t.size()) && v.ny == int(v.y.size()) && v.nx == int(v.x.size()), f,
             ": eta's shape does not match the time/y/x variables");
  WHVS_CHECK(v.nt >= 2, f, ": variable 'time' has ", v.nt, " frame(s); a spectrum needs a record");
  v.dt = EvenSpacing(v.t, f + ": variable 'time'");
  v.dx = EvenSpacing(v.x, f + ": variable 'x'");
  v.dy = EvenSpacing(v.y, f + ": variable 'y'");
  if (r.HasAttribute("", "fps")) {
    const double fps = r.AttributeDouble("", "fps");
    WHVS_CHECK(std::abs(fps * v.dt - 1) < 1e-3, f, ": global attribute fps = ", fps,
               " disagrees with the time variable (step ", v.dt, " s)");
  }
  v.eta = r.ReadFloat("eta");
  if (r.HasVariable("valid")) {
    WHVS_CHECK(r.Shape("valid") == std::vector<size_t>({size_t(v.ny), size_t(v.nx)}), f,
               ": variable 'valid' must have shape (y, x)");
    const std::vector<double> m = r.ReadDouble("valid");
    v.mask.resize(m.size());
    for (size_t i = 0; i < m.size(); ++i) v.mask[i] = m[i] != 0;
  }
  return v;
}

void DefineEtaDimensions(NetcdfWriter& w, size_t ny, size_t nx) {
  w.AddDimension("time", 0);
  w.AddDimension("y", ny);
  w.AddDimension("x", nx);
}

void DefineEtaCoordinates(NetcdfWriter& w, const std::string& unit) {
  w.AddVariable("time", NcType::kDouble, {"time"});
  w.SetAttribute("time", "units", "s");
  w.SetAttribute("time", "long_name", "time since the first frame");
  w.SetAttribute("time", "axis", "T");
  w.AddVariable("x", NcType::kDouble, {"x"});
  w.SetAttribute("x", "units", unit);
  w.SetAttribute("x", "long_name", "sea-frame X (horizontal projection of cam0's optical axis)");
  w.SetAttribute("x", "axis", "X");
  w.AddVariable("y", NcType::kDouble, {"y"});
  w.SetAttribute("y", "units", unit);
  w.SetAttribute("y", "long_name", "sea-frame Y (Z x X, to the left of the view)");
  w.SetAttribute("y", "axis", "Y");
}

void DefineEtaVariable(NetcdfWriter& w, const std::string& unit, const std::string& long_name, bool nan_fill) {
  w.AddVariable("eta", NcType::kFloat, {"time", "y", "x"});
  if (nan_fill) w.SetFillValue("eta", std::numeric_limits<float>::quiet_NaN());
  w.SetAttribute("eta", "units", unit);
  w.SetAttribute("eta", "long_name", long_name);
  w.SetAttribute("eta", "standard_name", "sea_surface_height_above_mean_sea_level");
}

void WriteEtaAxes(NetcdfWriter& w, const std::vector<double>& x, const std::vector<double>& y) {
  w.Write("x", x);
  w.Write("y", y);
}

void WriteEtaFrame(NetcdfWriter& w, size_t frame, double time, size_t ny, size_t nx, const float* eta) {
  const std::vector<double> tv{time};
  w.WriteSlab("time", {frame}, {1}, tv.data());
  w.WriteSlab("eta", {frame, 0, 0}, {1, ny, nx}, eta);
}

void GridCentre(const EtaVolume& v, double* x, double* y) {
  *x = 0.5 * (v.x.front() + v.x.back());
  *y = 0.5 * (v.y.front() + v.y.back());
}

PointSeries ExtractPointSeries(const EtaVolume& v, double x, double y, double radius,
                               double max_gap_fraction) {
  WHVS_CHECK(std::isfinite(x) && std::isfinite(y), "--point: coordinates must be finite");
  WHVS_CHECK(std::isfinite(radius) && radius >= 0, "--neighbourhood: must be >= 0 m, got ", radius);
  const double hx = 0.5 * v.dx, hy = 0.5 * v.dy;
  WHVS_CHECK(x >= v.x.front() - hx && x <= v.x.back() + hx && y >= v.y.front() - hy && y <= v.y.back() + hy,
             "--point (", x, ", ", y, ") m: outside the grid of ", v.source, " (x ", v.x.front(), " .. ",
             v.x.back(), " m, y ", v.y.front(), " .. ", v.y.back(), " m)");
  PointSeries p;
  p.x = x, p.y = y, p.radius = radius;
  const int ix0 = std::clamp(int(std::lround((x - v.x.front()) / v.dx)), 0, v.nx - 1);
  const int iy0 = std::clamp(int(std::lround((y - v.y.front()) / v.dy)), 0, v.ny - 1);
  p.node_x = v.x[ix0], p.node_y = v.y[iy0];
  WHVS_CHECK(v.inside(iy0, ix0), "--point (", x, ", ", y, ") m: outside the camera footprint of ", v.source,
             " (variable 'valid' is 0 there)");
  std::vector<std::pair<int, int>> nodes;
  const int rx = int(std::floor(radius / v.dx)), ry = int(std::floor(radius / v.dy));
  for (int iy = std::max(0, iy0 - ry); iy <= std::min(v.ny - 1, iy0 + ry); ++iy)
    for (int ix = std::max(0, ix0 - rx); ix <= std::min(v.nx - 1, ix0 + rx); ++ix) {
      const double ddx = v.x[ix] - v.x[ix0], ddy = v.y[iy] - v.y[iy0];
      if (ddx * ddx + ddy * ddy <= radius * radius + 1e-12 && v.inside(iy, ix)) nodes.emplace_back(iy, ix);
    }
  p.nodes = int(nodes.size());
  p.eta.assign(v.nt, NAN);
  std::vector<char> have(v.nt, 0);
  int n_have = 0;
  for (int it = 0; it < v.nt; ++it) {
    double s = 0;
    int n = 0;
    for (const auto& [iy, ix] : nodes) {
      const float e = v.at(it, iy, ix);
      if (std::isfinite(e)) s += e, ++n;
    }
    if (n > 0) p.eta[it] = s / n, have[it] = 1, ++n_have;
  }
  WHVS_CHECK(n_have > 0, v.source, ": variable 'eta' has no data (all NaN) at the point (", x, ", ", y, ") m");
  p.filled = v.nt - n_have;
  WHVS_CHECK(p.filled <= max_gap_fraction * v.nt, v.source, ": variable 'eta' is missing (NaN) in ", p.filled,
             " of ", v.nt, " frames at the point (", x, ", ", y, ") m (at most ", 100 * max_gap_fraction,
             "% can be filled; choose another --point or a --neighbourhood)");
  // Fill gaps: linear between the neighbouring samples with data, nearest at the ends.
  int prev = -1;
  for (int it = 0; it <= v.nt; ++it) {
    if (it < v.nt && !have[it]) continue;
    for (int j = prev + 1; j < it; ++j) {
      if (prev < 0) p.eta[j] = p.eta[it];
      else if (it == v.nt) p.eta[j] = p.eta[prev];
      else p.eta[j] = p.eta[prev] + (p.eta[it] - p.eta[prev]) * double(j - prev) / double(it - prev);
    }
    prev = it;
  }
  return p;
}

}  // namespace whvs
