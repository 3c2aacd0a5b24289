// The elevation record eta(X, Y, t) in memory, read from the NetCDF files WHVS writes
// (`whvs reconstruct` -> OUT/eta.nc, `whvs synth` -> OUT/gt/eta.nc), and point time series
// taken out of it.
//
// File layout expected (both writers follow it): dimensions time, y, x; variables
// time(time) in s, x(x) and y(y) in m (evenly spaced), eta(time, y, x) in m with NaN where
// there is no data. Optional: valid(y, x) (0 = outside the camera footprint; synth writes it),
// valid_fraction(time) and status(time) (reconstruct) are not needed here.
// The sampling rate is taken from the time variable (a global `fps` attribute, when present,
// must agree with it).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace whvs {

struct EtaVolume {
  std::string source;            // file name, for messages
  int nt = 0, ny = 0, nx = 0;
  std::vector<double> t, x, y;   // s, m, m (ascending, evenly spaced)
  double dt = 0, dx = 0, dy = 0; // s, m, m
  std::vector<float> eta;        // (t, y, x) row-major, m; NaN = no data
  std::vector<uint8_t> mask;     // (y, x), 1 = inside the footprint; empty = everywhere
  double fs() const { return 1.0 / dt; }
  float at(int it, int iy, int ix) const { return eta[(size_t(it) * ny + iy) * nx + ix]; }
  bool inside(int iy, int ix) const { return mask.empty() || mask[size_t(iy) * nx + ix] != 0; }
};

// ---- writing (the one writer of that layout; reconstruct's eta.nc, synth's gt/eta.nc) ----
class NetcdfWriter;

// The dimensions time (unlimited), y, x.
void DefineEtaDimensions(NetcdfWriter& w, size_t ny, size_t nx);
// The coordinate variables time (s), x, y (length_unit: "m", or "1" for baseline units) with
// their CF attributes.
void DefineEtaCoordinates(NetcdfWriter& w, const std::string& length_unit);
// The variable eta(time, y, x), float, with a NaN fill value when nan_fill.
void DefineEtaVariable(NetcdfWriter& w, const std::string& length_unit, const std::string& long_name,
                       bool nan_fill);
// After EndDefine: the x and y axes; one frame of eta (ny * nx values) and its time.
void WriteEtaAxes(NetcdfWriter& w, const std::vector<double>& x, const std::vector<double>& y);
void WriteEtaFrame(NetcdfWriter& w, size_t frame, double time, size_t ny, size_t nx, const float* eta);

// Reads an eta NetCDF file. Throws whvs::Error naming the file and the field for a missing
// file, a missing variable, wrong dimensions, an uneven or non-increasing time/x/y axis.
EtaVolume ReadEtaVolume(const std::filesystem::path& path);

// A point series: eta at the grid node nearest (x, y), or the mean over the nodes within
// `radius` m of it (a spatial neighbourhood average, which damps waves shorter than ~4 radius).
// Samples where no node has data are filled by linear interpolation in time from the
// neighbouring samples (the ends by the nearest sample); `filled` counts them. Throws
// whvs::Error when the point is outside the grid or masked, when no node lies within the
// radius, when the series has no data at all, or when more than max_gap_fraction of it is
// missing (a spectrum of mostly invented data would be meaningless).
struct PointSeries {
  double x = 0, y = 0;            // requested point, m
  double node_x = 0, node_y = 0;  // nearest grid node, m
  double radius = 0;              // m; 0 = the single node
  int nodes = 0;                  // grid nodes averaged
  int filled = 0;                 // samples filled by interpolation
  std::vector<double> eta;        // m, nt samples at the volume's times
};
PointSeries ExtractPointSeries(const EtaVolume& volume, double x, double y, double radius = 0,
                               double max_gap_fraction = 0.2);

// Grid centre (the middle of the x and y axes), the default analysis point.
void GridCentre(const EtaVolume& volume, double* x, double* y);

}  // namespace whvs
