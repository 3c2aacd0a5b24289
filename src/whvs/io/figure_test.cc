// Figures: the data-to-pixel mappings (linear, log10, polar, field) and that what is drawn
// lands where the mapping says.
#include "whvs/io/figure.h"

#include <gtest/gtest.h>

#include <cmath>

#include "whvs/core/test_support.h"
#include "whvs/io/image.h"

namespace whvs {
namespace {

constexpr double kPi = 3.14159265358979323846;

bool IsRed(const cv::Vec3b& p) { return p[2] > 150 && p[1] < 110 && p[0] < 110; }

TEST(Figure, LinearAndLogMapping) {
  PlotOptions o;
  o.x.min = 0, o.x.max = 10;
  o.y.log = true, o.y.min = 1e-2, o.y.max = 1e2;
  const PlotFrame f = ComputePlotFrame(o, {});
  EXPECT_NEAR(f.ToPixel(0, 1).x, f.area.x, 1e-9);
  EXPECT_NEAR(f.ToPixel(10, 1).x, f.area.x + f.area.width, 1e-9);
  EXPECT_NEAR(f.ToPixel(5, 1).x, f.area.x + 0.5 * f.area.width, 1e-9);
  // Log axis: 1 is half way between 1e-2 and 1e2, 10 three quarters up; 1e2 at the top row.
  EXPECT_NEAR(f.ToPixel(5, 1).y, f.area.y + 0.5 * f.area.height, 1e-9);
  EXPECT_NEAR(f.ToPixel(5, 10).y, f.area.y + 0.25 * f.area.height, 1e-9);
  EXPECT_NEAR(f.ToPixel(5, 1e2).y, f.area.y, 1e-9);
  // Auto range of a log axis: whole decades around the data.
  PlotOptions a;
  a.x.log = a.y.log = true;
  PlotSeries s;
  s.x = {0.03, 0.9}, s.y = {2e-5, 0.4};
  const PlotFrame g = ComputePlotFrame(a, {s});
  EXPECT_DOUBLE_EQ(g.x0, 0.01);
  EXPECT_DOUBLE_EQ(g.x1, 1.0);
  EXPECT_NEAR(g.y0, 1e-5, 1e-18);
  EXPECT_NEAR(g.y1, 1.0, 1e-12);
}

// A horizontal line at y = 1 (log axis) and a vertical line at x = 2.5 in red land on the
// rows / columns the mapping gives (within the 2 px of the line width and antialiasing).
TEST(Figure, LinesLandOnMappedPixels) {
  PlotOptions o;
  o.x.min = 0, o.x.max = 10;
  o.y.log = true, o.y.min = 1e-2, o.y.max = 1e2;
  o.legend = false;
  PlotSeries h, v;
  h.x = {0, 10}, h.y = {1, 1}, h.color = cv::Scalar(0, 0, 255);
  v.x = {2.5, 2.5}, v.y = {1e-2, 1e2}, v.color = cv::Scalar(0, 0, 255);
  const cv::Mat img = RenderLinePlot(o, {h, v});
  const PlotFrame f = ComputePlotFrame(o, {h, v});
  const int row = int(std::lround(f.ToPixel(0, 1).y)), col = int(std::lround(f.ToPixel(2.5, 1).x));
  ASSERT_EQ(img.type(), CV_8UC3);
  // Along the horizontal line, away from the vertical one: red at `row`, not 4 px off it.
  for (int x = f.area.x + 10; x < f.area.x + f.area.width - 10; x += 37) {
    if (std::abs(x - col) < 5) continue;
    EXPECT_TRUE(IsRed(img.at<cv::Vec3b>(row, x))) << "col " << x;
    EXPECT_FALSE(IsRed(img.at<cv::Vec3b>(row - 4, x)));
    EXPECT_FALSE(IsRed(img.at<cv::Vec3b>(row + 4, x)));
  }
  for (int y = f.area.y + 10; y < f.area.y + f.area.height - 10; y += 29) {
    if (std::abs(y - row) < 5) continue;
    EXPECT_TRUE(IsRed(img.at<cv::Vec3b>(y, col))) << "row " << y;
    EXPECT_FALSE(IsRed(img.at<cv::Vec3b>(y, col + 4)));
  }
  // Nothing is drawn outside the plot area (a line beyond the limits is clipped).
  PlotSeries out;
  out.x = {-5, 20}, out.y = {1e3, 1e3}, out.color = cv::Scalar(0, 0, 255);
  const cv::Mat img2 = RenderLinePlot(o, {out});
  int red = 0;
  for (int y = 0; y < img2.rows; ++y)
    for (int x = 0; x < img2.cols; ++x) red += IsRed(img2.at<cv::Vec3b>(y, x));
  EXPECT_EQ(red, 0);
}

TEST(Figure, DashedLineHasGapsAndBandIsShaded) {
  PlotOptions o;
  o.x.min = 0, o.x.max = 1, o.y.min = 0, o.y.max = 1;
  o.legend = false;
  PlotSeries d;
  d.x = {0, 1}, d.y = {0.5, 0.5}, d.dashed = true, d.color = cv::Scalar(0, 0, 255);
  d.band_lo = {0.2, 0.2}, d.band_hi = {0.3, 0.3};
  const cv::Mat img = RenderLinePlot(o, {d});
  const PlotFrame f = ComputePlotFrame(o, {d});
  const int row = int(std::lround(f.ToPixel(0, 0.5).y));
  int on = 0, n = 0;
  for (int x = f.area.x + 5; x < f.area.x + f.area.width - 5; ++x, ++n) on += IsRed(img.at<cv::Vec3b>(row, x));
  EXPECT_GT(on, 0.4 * n);  // 12 px on, 8 off
  EXPECT_LT(on, 0.8 * n);
  // The band is a light tint of the series colour; outside it the background is white.
  const int band_row = int(std::lround(f.ToPixel(0, 0.25).y)), col = f.area.x + f.area.width / 3;
  const cv::Vec3b tint = img.at<cv::Vec3b>(band_row, col);
  EXPECT_GT(tint[2], 230);
  EXPECT_LT(tint[0], 215);
  EXPECT_EQ(img.at<cv::Vec3b>(int(std::lround(f.ToPixel(0, 0.75).y)), col), cv::Vec3b(255, 255, 255));
}

// theta = 0 is to the right of the centre, pi/2 above it (counter-clockwise, +Y up).
TEST(Figure, PolarHeatmapOrientation) {
  std::vector<double> theta, r;
  for (int j = 0; j < 36; ++j) theta.push_back(j * 2 * kPi / 36);
  for (int i = 0; i < 10; ++i) r.push_back(0.05 + 0.1 * i);
  std::vector<double> v(theta.size() * r.size(), 0.0);
  // Bins off the 30-degree spokes drawn over the map: 10 and 100 degrees.
  v[1 * r.size() + 6] = 1.0;   // theta = 10 degrees, r = 0.65
  v[10 * r.size() + 3] = 0.5;  // theta = 100 degrees, r = 0.35
  PolarHeatmapOptions o;
  PolarFrame fr;
  const cv::Mat img = RenderPolarHeatmap(o, theta, r, v, &fr);
  const double deg = kPi / 180;
  const cv::Point2d east = fr.ToPixel(10 * deg, 0.65), north = fr.ToPixel(100 * deg, 0.35),
                    west = fr.ToPixel(190 * deg, 0.65);
  EXPECT_GT(east.x, fr.centre.x + 0.6 * fr.radius_px);  // right of the centre ...
  EXPECT_LT(east.y, fr.centre.y);                        // ... and above it (counter-clockwise)
  EXPECT_LT(north.y, fr.centre.y - 0.3 * fr.radius_px);
  EXPECT_LT(north.x, fr.centre.x);
  const cv::Vec3b top = ColormapColor(Colormap::kViridis, 1.0), mid = ColormapColor(Colormap::kViridis, 0.5),
                  bottom = ColormapColor(Colormap::kViridis, 0.0);
  EXPECT_EQ(img.at<cv::Vec3b>(int(std::lround(east.y)), int(std::lround(east.x))), top);
  EXPECT_EQ(img.at<cv::Vec3b>(int(std::lround(north.y)), int(std::lround(north.x))), mid);
  EXPECT_EQ(img.at<cv::Vec3b>(int(std::lround(west.y)), int(std::lround(west.x))), bottom);
  WriteImage(testing::TestDir() / "polar.png", img);
}

// A field with one hot cell: that cell's pixels get the top colour, the image is y-up, and
// the colourbar runs from the bottom colour (low) to the top one (high).
TEST(Figure, FieldImageHotCellAndColorbar) {
  std::vector<double> x, y;
  for (int i = 0; i < 20; ++i) x.push_back(i * 0.5);
  for (int i = 0; i < 10; ++i) y.push_back(-2 + i * 0.5);
  std::vector<double> v(x.size() * y.size(), 0.0);
  v[8 * 20 + 15] = 3.0;  // x = 7.5, y = 2.0 (near the top)
  v[0] = NAN;
  FieldImageOptions o;
  PlotFrame f;
  const cv::Mat img = RenderFieldImage(o, x, y, v, &f);
  const cv::Point2d hot = f.ToPixel(7.5, 2.0), low = f.ToPixel(2.0, -1.0), nan = f.ToPixel(0.0, -2.0);
  EXPECT_LT(hot.y, f.area.y + 0.25 * f.area.height);  // y up
  EXPECT_EQ(img.at<cv::Vec3b>(int(hot.y), int(hot.x)), ColormapColor(Colormap::kViridis, 1.0));
  EXPECT_EQ(img.at<cv::Vec3b>(int(low.y), int(low.x)), ColormapColor(Colormap::kViridis, 0.0));
  EXPECT_EQ(img.at<cv::Vec3b>(int(nan.y), int(nan.x)), cv::Vec3b(200, 200, 200));
  // Colourbar right of the field: top row = max colour, bottom row = min colour.
  const int bx = f.area.x + f.area.width + 25 + 11;
  const double h1 = f.area.height - 1;  // bar row r has t = 1 - r / (height - 1)
  EXPECT_EQ(img.at<cv::Vec3b>(f.area.y + 1, bx), ColormapColor(Colormap::kViridis, 1 - 1 / h1));
  EXPECT_EQ(img.at<cv::Vec3b>(f.area.y + f.area.height - 2, bx), ColormapColor(Colormap::kViridis, 1 / h1));
  EXPECT_GT(ColormapColor(Colormap::kViridis, 1.0)[1], 200);  // viridis: yellow at the top
  EXPECT_LT(ColormapColor(Colormap::kViridis, 0.0)[1], 20);   // dark purple at the bottom
  // Diverging maps are white at 0.5 and symmetric about it.
  EXPECT_EQ(ColormapColor(Colormap::kDiverging, 0.5), cv::Vec3b(255, 255, 255));
}

TEST(Figure, NiceTicks) {
  const std::vector<double> t = NiceTicks(0.0, 1.0, 5);
  ASSERT_EQ(t.size(), 6u);
  EXPECT_DOUBLE_EQ(t[1], 0.2);
  const std::vector<double> u = NiceTicks(-3.3, 7.1, 6);
  EXPECT_DOUBLE_EQ(u.front(), -2.0);
  EXPECT_DOUBLE_EQ(u.back(), 6.0);
}

}  // namespace
}  // namespace whvs
