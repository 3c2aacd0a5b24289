// Fig. 6a-style figure: U_z colour-mapped over the (X, Y) grid, with contours of eta, a
// colourbar with labelled ticks (m s-1), axes in metres and the time in the title. OpenCV only
// (self-contained; the project's general plotting module may replace it later).
#pragma once

#include <filesystem>
#include <vector>

namespace whvs {

struct UzFigureInput {
  int nx = 0, ny = 0;
  std::vector<double> x, y;     // m, ascending
  std::vector<float> uz;        // ny * nx, m/s, NaN = no data (drawn grey)
  std::vector<float> eta;       // ny * nx, m (contours every eta_step)
  double uz_limit = 0.5;        // colour range [-limit, +limit], m/s
  double eta_step = 0.1;        // m between contours (solid > 0, dashed <= 0... drawn dark/light)
  double time = 0;              // s
};

// Writes a PNG (atomic, io/image.h).
void WriteUzFigure(const std::filesystem::path& path, const UzFigureInput& in);

}  // namespace whvs
