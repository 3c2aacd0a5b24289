// Figures for reports, drawn with OpenCV (antialiased lines and Hershey text), written as PNG
// with WriteImage (atomic). Three kinds, enough for the spectra and fields WHVS produces:
//   RenderLinePlot     several x-y series on linear or log10 axes, ticks and tick labels,
//                      axis labels, title, legend, colours, dashes, shaded bands (e.g. a
//                      confidence interval)
//   RenderPolarHeatmap a function of (theta, r) on a disc, e.g. S(theta, f) with f radial;
//                      theta = 0 to the right and counter-clockwise (the cartesian
//                      "going to" convention of DESIGN.md, looked at from above, +X right,
//                      +Y up), with a colourbar
//   RenderFieldImage   a 2D field v(x, y) (y up) with axes and a colourbar, e.g. a velocity
//                      component or an error map
// Colours are BGR (OpenCV). Images are CV_8UC3. The data-to-pixel mappings are exposed
// (PlotFrame, PolarFrame) so that callers can annotate and tests can check where things land.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace whvs {

struct PlotAxis {
  std::string label;
  bool log = false;    // log10 axis (non-positive values are not drawn)
  double min = NAN;    // NaN = from the data
  double max = NAN;
};

struct PlotSeries {
  std::vector<double> x, y;
  cv::Scalar color = cv::Scalar(180, 90, 20);  // BGR
  double width = 2.0;                          // px
  bool dashed = false;
  std::string label;                           // empty = not in the legend
  // Optional shaded band between band_lo and band_hi (same length as x), drawn under the line.
  std::vector<double> band_lo, band_hi;
};

struct PlotOptions {
  int width = 960, height = 640;  // px
  std::string title;
  PlotAxis x, y;
  bool legend = true;
  int legend_corner = 0;  // 0 top-right, 1 top-left, 2 bottom-left, 3 bottom-right
};

// Where the data go: the plot area in pixels and the axis limits (after auto-scaling).
struct PlotFrame {
  cv::Rect area;
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;  // data limits (not logs)
  bool xlog = false, ylog = false;
  // Pixel position (column, row) of a data point; rows grow downwards (y1 at area.y).
  cv::Point2d ToPixel(double x, double y) const;
};

PlotFrame ComputePlotFrame(const PlotOptions& options, const std::vector<PlotSeries>& series);
cv::Mat RenderLinePlot(const PlotOptions& options, const std::vector<PlotSeries>& series);

enum class Colormap {
  kViridis,    // sequential (OpenCV's viridis)
  kDiverging,  // blue - white - red, for signed residuals (centre = white)
};
// Colour (BGR) of t in [0, 1] (clamped).
cv::Vec3b ColormapColor(Colormap map, double t);

struct PolarHeatmapOptions {
  int size = 820;                  // image height, px (width adds the colourbar)
  std::string title;
  std::string radius_label;        // e.g. "f (Hz)"
  std::string colorbar_label;      // e.g. "S (m^2 Hz^-1 rad^-1)"
  Colormap colormap = Colormap::kViridis;
  double vmin = NAN, vmax = NAN;   // NaN = data range (kDiverging: symmetric about 0)
  double r_max = NAN;              // outer radius in data units; NaN = last r bin edge
};

struct PolarFrame {
  cv::Point2d centre;
  double radius_px = 0;
  double r_max = 1;
  // Pixel of (theta, r): theta from the +column axis, counter-clockwise on screen.
  cv::Point2d ToPixel(double theta, double r) const;
};

// values(theta, r) row-major (theta.size() x r.size()); theta = bin centres in rad, evenly
// spaced over 2 pi; r = bin centres, ascending, evenly spaced. NaN values are drawn grey.
cv::Mat RenderPolarHeatmap(const PolarHeatmapOptions& options, const std::vector<double>& theta,
                           const std::vector<double>& r, const std::vector<double>& values,
                           PolarFrame* frame = nullptr);

struct FieldImageOptions {
  int width = 900, height = 700;
  std::string title;
  std::string x_label = "X (m)", y_label = "Y (m)";
  std::string colorbar_label;
  Colormap colormap = Colormap::kViridis;
  double vmin = NAN, vmax = NAN;   // NaN = data range (kDiverging: symmetric about 0)
};

// values(y, x) row-major on the node coordinates x (nx) and y (ny), ascending; drawn with y
// up. NaN = grey. `frame` (optional) receives the mapping of the field area.
cv::Mat RenderFieldImage(const FieldImageOptions& options, const std::vector<double>& x,
                         const std::vector<double>& y, const std::vector<double>& values,
                         PlotFrame* frame = nullptr);

// "Nice" tick positions covering [lo, hi] (steps 1, 2, 5 x 10^k, about `target` of them).
std::vector<double> NiceTicks(double lo, double hi, int target = 6);

}  // namespace whvs
