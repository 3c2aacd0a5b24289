#include "whvs/pipeline/velocity_figure.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "whvs/core/error.h"
#include "whvs/io/image.h"

namespace whvs {
namespace {

// Diverging blue - white - red, v in [-1, 1]; BGR.
cv::Vec3b Diverging(double v) {
  v = std::clamp(v, -1.0, 1.0);
  const double a = std::abs(v);
  const cv::Vec3d white(255, 255, 255), red(40, 40, 200), blue(190, 80, 30);
  const cv::Vec3d c = v >= 0 ? white * (1 - a) + red * a : white * (1 - a) + blue * a;
  return cv::Vec3b(uchar(c[0]), uchar(c[1]), uchar(c[2]));
}

double NiceStep(double range, int target) {
  const double raw = range / std::max(1, target);
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= raw) return m * p;
  return 10 * p;
}

void Text(cv::Mat& img, const std::string& s, cv::Point p, double scale = 0.45, int align = 0) {
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &base);
  if (align == 1) p.x -= sz.width / 2;
  if (align == 2) p.x -= sz.width;
  cv::putText(img, s, p, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
}

std::string Fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", std::abs(v) < 1e-12 ? 0.0 : v);
  return b;
}

}  // namespace

void WriteUzFigure(const std::filesystem::path& path, const UzFigureInput& in) {
  WHVS_CHECK(in.nx >= 2 && in.ny >= 2 && in.uz.size() == size_t(in.nx) * in.ny && in.eta.size() == in.uz.size() &&
                 in.x.size() == size_t(in.nx) && in.y.size() == size_t(in.ny),
             path.string(), ": figure input has inconsistent sizes");
  const int s = std::clamp(640 / std::max(in.nx, in.ny), 1, 8);
  const int W = in.nx * s, H = in.ny * s;
  const int left = 70, right = 120, top = 40, bottom = 55;
  cv::Mat img(H + top + bottom, W + left + right, CV_8UC3, cv::Scalar(255, 255, 255));
  const double lim = in.uz_limit > 0 ? in.uz_limit : 1;
  // eta upsampled for contours (Y up: row 0 of the plot is the largest y)
  cv::Mat eta(in.ny, in.nx, CV_32F);
  for (int j = 0; j < in.ny; ++j)
    for (int i = 0; i < in.nx; ++i) eta.at<float>(in.ny - 1 - j, i) = in.eta[size_t(j) * in.nx + i];
  cv::Mat eta_up;
  cv::resize(eta, eta_up, cv::Size(W, H), 0, 0, cv::INTER_LINEAR);
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c) {
      const int j = in.ny - 1 - r / s, i = c / s;
      const float u = in.uz[size_t(j) * in.nx + i];
      img.at<cv::Vec3b>(top + r, left + c) = std::isfinite(u) ? Diverging(u / lim) : cv::Vec3b(170, 170, 170);
    }
  const double step = in.eta_step > 0 ? in.eta_step : 0.1;
  for (int r = 0; r + 1 < H; ++r)
    for (int c = 0; c + 1 < W; ++c) {
      const float e = eta_up.at<float>(r, c);
      if (!std::isfinite(e)) continue;
      const int l0 = int(std::floor(e / step));
      const float er = eta_up.at<float>(r, c + 1), ed = eta_up.at<float>(r + 1, c);
      if ((std::isfinite(er) && int(std::floor(er / step)) != l0) || (std::isfinite(ed) && int(std::floor(ed / step)) != l0)) {
        const int level = std::max(l0, std::isfinite(er) ? int(std::floor(er / step)) : l0);
        img.at<cv::Vec3b>(top + r, left + c) = level > 0 ? cv::Vec3b(0, 0, 0) : cv::Vec3b(110, 110, 110);
      }
    }
  cv::rectangle(img, cv::Rect(left - 1, top - 1, W + 2, H + 2), cv::Scalar(0, 0, 0), 1);
  // axes
  const double x0 = in.x.front() - 0.5 * (in.x[1] - in.x[0]), x1 = in.x.back() + 0.5 * (in.x[1] - in.x[0]);
  const double y0 = in.y.front() - 0.5 * (in.y[1] - in.y[0]), y1 = in.y.back() + 0.5 * (in.y[1] - in.y[0]);
  const double xs = NiceStep(x1 - x0, 5), ys = NiceStep(y1 - y0, 5);
  for (double v = std::ceil(x0 / xs) * xs; v <= x1 + 1e-9; v += xs) {
    const int c = left + int(std::lround((v - x0) / (x1 - x0) * W));
    cv::line(img, {c, top + H}, {c, top + H + 5}, cv::Scalar(0, 0, 0));
    Text(img, Fmt(v), {c, top + H + 20}, 0.4, 1);
  }
  for (double v = std::ceil(y0 / ys) * ys; v <= y1 + 1e-9; v += ys) {
    const int r = top + H - int(std::lround((v - y0) / (y1 - y0) * H));
    cv::line(img, {left - 5, r}, {left, r}, cv::Scalar(0, 0, 0));
    Text(img, Fmt(v), {left - 8, r + 4}, 0.4, 2);
  }
  Text(img, "X (m)", {left + W / 2, top + H + 42}, 0.5, 1);
  cv::Mat ylab(20, 60, CV_8UC3, cv::Scalar(255, 255, 255));
  Text(ylab, "Y (m)", {30, 15}, 0.5, 1);
  cv::rotate(ylab, ylab, cv::ROTATE_90_COUNTERCLOCKWISE);
  if (top + H / 2 - 30 >= 0 && top + H / 2 + 30 <= img.rows) ylab.copyTo(img(cv::Rect(2, top + H / 2 - 30, 20, 60)));
  char title[160];
  std::snprintf(title, sizeof title, "U_z over eta, t = %.2f s (contours every %.2g m; black > 0)", in.time, step);
  Text(img, title, {left, 25}, 0.5, 0);
  // colourbar
  const int bx = left + W + 25, bw = 18;
  for (int r = 0; r < H; ++r) {
    const double v = 1 - 2.0 * r / std::max(1, H - 1);
    cv::line(img, {bx, top + r}, {bx + bw, top + r}, cv::Scalar(Diverging(v)[0], Diverging(v)[1], Diverging(v)[2]));
  }
  cv::rectangle(img, cv::Rect(bx, top, bw, H), cv::Scalar(0, 0, 0), 1);
  const double cs = NiceStep(2 * lim, 4);
  for (double v = -std::floor(lim / cs) * cs; v <= lim + 1e-12; v += cs) {
    const int r = top + int(std::lround((lim - v) / (2 * lim) * (H - 1)));
    cv::line(img, {bx + bw, r}, {bx + bw + 4, r}, cv::Scalar(0, 0, 0));
    Text(img, Fmt(v), {bx + bw + 7, r + 4}, 0.4, 0);
  }
  Text(img, "U_z (m/s)", {bx + bw / 2, top + H + 20}, 0.4, 1);
  WriteImage(path, img);
}

}  // namespace whvs
