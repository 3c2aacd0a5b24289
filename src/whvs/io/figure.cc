// Figures drawn with OpenCV (see figure.h).
#include "whvs/io/figure.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>

#include <opencv2/imgproc.hpp>

#include "whvs/core/error.h"

namespace whvs {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr int kShift = 4;  // sub-pixel bits for cv::line
const cv::Scalar kBlack(0, 0, 0), kGrid(225, 225, 225), kAxisGrey(90, 90, 90);

cv::Point Fixed(const cv::Point2d& p) {
  return cv::Point(int(std::lround(p.x * (1 << kShift))), int(std::lround(p.y * (1 << kShift))));
}

void Text(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.5, int align = 0,
          const cv::Scalar& color = kBlack, int thickness = 1) {
  // align: 0 left, 1 centre, 2 right (horizontal); `at` is the baseline point.
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, kFont, scale, thickness, &base);
  at.x -= align == 1 ? sz.width / 2 : align == 2 ? sz.width : 0;
  cv::putText(img, s, at, kFont, scale, color, thickness, cv::LINE_AA);
}

// Text rotated by 90 degrees (reading upwards), centred at `centre`.
void TextVertical(cv::Mat& img, const std::string& s, cv::Point centre, double scale = 0.55) {
  if (s.empty()) return;
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, kFont, scale, 1, &base);
  cv::Mat t(sz.height + base + 4, sz.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(t, s, cv::Point(2, sz.height + 2), kFont, scale, kBlack, 1, cv::LINE_AA);
  cv::Mat r;
  cv::rotate(t, r, cv::ROTATE_90_COUNTERCLOCKWISE);
  cv::Rect dst(centre.x - r.cols / 2, centre.y - r.rows / 2, r.cols, r.rows);
  dst &= cv::Rect(0, 0, img.cols, img.rows);
  if (dst.area() > 0) {
    cv::Mat roi = img(dst), src = r(cv::Rect(0, 0, dst.width, dst.height));
    cv::min(roi, src, roi);  // dark text over the background
  }
}

std::string FormatTick(double v, double step) {
  char buf[32];
  if (v == 0) return "0";
  const double a = std::abs(v);
  if (a >= 1e5 || a < 1e-3) {
    std::snprintf(buf, sizeof(buf), "%.3g", v);
  } else {
    const int decimals = std::max(0, int(std::ceil(-std::log10(step) - 1e-9)));
    std::snprintf(buf, sizeof(buf), "%.*f", std::min(decimals, 6), v);
  }
  return buf;
}

std::string FormatDecade(int e) {
  if (e >= 0 && e <= 3) return std::to_string(int(std::lround(std::pow(10, e))));
  if (e < 0 && e >= -2) {
    char buf[16];
    std::snprintf(buf, sizeof(buf), "%.*f", -e, std::pow(10, e));
    return buf;
  }
  return "1e" + std::to_string(e);
}

void AutoRange(const std::vector<PlotSeries>& series, bool x_axis, bool log, double* lo, double* hi) {
  double a = INFINITY, b = -INFINITY;
  for (const auto& s : series) {
    const auto& v = x_axis ? s.x : s.y;
    for (double d : v)
      if (std::isfinite(d) && (!log || d > 0)) a = std::min(a, d), b = std::max(b, d);
    if (!x_axis)
      for (const auto* band : {&s.band_lo, &s.band_hi})
        for (double d : *band)
          if (std::isfinite(d) && (!log || d > 0)) a = std::min(a, d), b = std::max(b, d);
  }
  if (!std::isfinite(a)) a = log ? 1 : 0, b = log ? 10 : 1;
  if (log) {
    if (b <= a) a /= 2, b *= 2;
    if (std::isnan(*lo)) *lo = std::pow(10, std::floor(std::log10(a) + 1e-9));
    if (std::isnan(*hi)) *hi = std::pow(10, std::ceil(std::log10(b) - 1e-9));
    if (*hi <= *lo) *hi = *lo * 10;
  } else {
    if (b <= a) a -= 0.5, b += 0.5;
    const double pad = 0.04 * (b - a);
    if (std::isnan(*lo)) *lo = a - pad;
    if (std::isnan(*hi)) *hi = b + pad;
    if (*hi <= *lo) *hi = *lo + 1;
  }
}

// One segment a-b in pixels, solid or dashed (dash_pos carries the dash phase along a
// polyline), clipped to `clip`.
void DrawSegment(cv::Mat& img, cv::Point2d a, cv::Point2d b, const cv::Rect& clip, const cv::Scalar& color,
                 int thickness, bool dashed, double* dash_pos) {
  if (std::abs(a.x) > 1e6 || std::abs(a.y) > 1e6 || std::abs(b.x) > 1e6 || std::abs(b.y) > 1e6) return;
  cv::Point ia(int(std::lround(a.x)), int(std::lround(a.y))), ib(int(std::lround(b.x)), int(std::lround(b.y)));
  const bool a_in = clip.contains(ia), b_in = clip.contains(ib);
  if (!cv::clipLine(clip, ia, ib)) return;
  if (!a_in) a = cv::Point2d(ia);  // clipped ends to the integer pixels of cv::clipLine
  if (!b_in) b = cv::Point2d(ib);
  if (!dashed) {
    cv::line(img, Fixed(a), Fixed(b), color, thickness, cv::LINE_AA, kShift);
    return;
  }
  const double on = 12, period = 20, len = cv::norm(b - a);
  double t = 0;
  while (t < len) {
    const double phase = std::fmod(*dash_pos, period);
    const double seg = std::min((phase < on ? on : period) - phase, len - t);
    if (phase < on) cv::line(img, Fixed(a + (b - a) * (t / len)), Fixed(a + (b - a) * ((t + seg) / len)), color,
                             thickness, cv::LINE_AA, kShift);
    t += seg, *dash_pos += seg;
  }
}

// A series as a polyline, broken at non-finite / non-positive (log axis) points.
void DrawSeriesLine(cv::Mat& img, const PlotFrame& fr, const PlotSeries& s) {
  const int thickness = std::max(1, int(std::lround(s.width)));
  const cv::Rect clip(fr.area.x - 2, fr.area.y - 2, fr.area.width + 4, fr.area.height + 4);
  double dash_pos = 0;
  bool have_prev = false;
  cv::Point2d prev;
  for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
    const bool ok = std::isfinite(s.x[i]) && std::isfinite(s.y[i]) && (!fr.xlog || s.x[i] > 0) &&
                    (!fr.ylog || s.y[i] > 0);
    if (!ok) {
      have_prev = false;
      continue;
    }
    const cv::Point2d p = fr.ToPixel(s.x[i], s.y[i]);
    if (have_prev) DrawSegment(img, prev, p, clip, s.color, thickness, s.dashed, &dash_pos);
    prev = p, have_prev = true;
  }
}

void DrawBand(cv::Mat& img, const PlotFrame& fr, const PlotSeries& s) {
  if (s.band_lo.size() != s.x.size() || s.band_hi.size() != s.x.size() || s.x.empty()) return;
  cv::Mat overlay = img.clone();
  auto clampy = [&](double y) { return std::clamp(y, double(fr.area.y), double(fr.area.y + fr.area.height)); };
  // One quadrilateral per interval (robust to gaps).
  for (size_t i = 0; i + 1 < s.x.size(); ++i) {
    bool ok = true;
    for (size_t j : {i, i + 1})
      ok = ok && std::isfinite(s.x[j]) && std::isfinite(s.band_lo[j]) && std::isfinite(s.band_hi[j]) &&
           (!fr.xlog || s.x[j] > 0) && (!fr.ylog || (s.band_lo[j] > 0 && s.band_hi[j] > 0));
    if (!ok) continue;
    cv::Point2d a = fr.ToPixel(s.x[i], s.band_lo[i]), b = fr.ToPixel(s.x[i + 1], s.band_lo[i + 1]);
    cv::Point2d c = fr.ToPixel(s.x[i + 1], s.band_hi[i + 1]), d = fr.ToPixel(s.x[i], s.band_hi[i]);
    if (std::max(a.x, b.x) < fr.area.x || std::min(a.x, b.x) > fr.area.x + fr.area.width) continue;
    std::vector<cv::Point> poly;
    for (const cv::Point2d& q : {a, b, c, d})
      poly.push_back(Fixed(cv::Point2d(std::clamp(q.x, double(fr.area.x), double(fr.area.x + fr.area.width)), clampy(q.y))));
    cv::fillConvexPoly(overlay, poly, s.color, cv::LINE_AA, kShift);
  }
  cv::addWeighted(overlay, 0.25, img, 0.75, 0, img);
}

void DrawColorbar(cv::Mat& img, cv::Rect bar, Colormap map, double vmin, double vmax, const std::string& label) {
  for (int r = 0; r < bar.height; ++r) {
    const cv::Vec3b c = ColormapColor(map, 1.0 - double(r) / std::max(1, bar.height - 1));
    cv::line(img, cv::Point(bar.x, bar.y + r), cv::Point(bar.x + bar.width - 1, bar.y + r), cv::Scalar(c[0], c[1], c[2]));
  }
  cv::rectangle(img, bar, kAxisGrey, 1);
  const std::vector<double> ticks = NiceTicks(vmin, vmax, 6);
  const double step = ticks.size() > 1 ? ticks[1] - ticks[0] : 1;
  for (double t : ticks) {
    if (t < vmin - 1e-12 * std::abs(vmax - vmin) || t > vmax + 1e-12 * std::abs(vmax - vmin)) continue;
    const int y = bar.y + int(std::lround((vmax - t) / (vmax - vmin) * (bar.height - 1)));
    cv::line(img, cv::Point(bar.x + bar.width, y), cv::Point(bar.x + bar.width + 5, y), kBlack, 1);
    Text(img, FormatTick(t, step), cv::Point(bar.x + bar.width + 8, y + 5), 0.45);
  }
  TextVertical(img, label, cv::Point(bar.x + bar.width + 78, bar.y + bar.height / 2));
}

void ValueRange(const std::vector<double>& v, Colormap map, double* vmin, double* vmax) {
  double a = INFINITY, b = -INFINITY;
  for (double d : v)
    if (std::isfinite(d)) a = std::min(a, d), b = std::max(b, d);
  if (!std::isfinite(a)) a = 0, b = 1;
  if (map == Colormap::kDiverging) {
    const double m = std::max(std::abs(a), std::abs(b));
    a = -m, b = m;
  }
  if (std::isnan(*vmin)) *vmin = a;
  if (std::isnan(*vmax)) *vmax = b;
  if (!(*vmax > *vmin)) *vmax = *vmin + (*vmin == 0 ? 1 : std::abs(*vmin));
}

void DrawAxes(cv::Mat& img, const PlotFrame& fr, const std::string& xlabel, const std::string& ylabel, bool grid) {
  const cv::Rect& A = fr.area;
  auto xtick = [&](double v, bool major, const std::string& label) {
    const int x = int(std::lround(fr.ToPixel(v, fr.ylog ? fr.y0 : 0).x));
    if (x < A.x - 1 || x > A.x + A.width + 1) return;
    if (grid && major) cv::line(img, cv::Point(x, A.y), cv::Point(x, A.y + A.height), kGrid, 1);
    cv::line(img, cv::Point(x, A.y + A.height), cv::Point(x, A.y + A.height + (major ? 6 : 3)), kBlack, 1);
    if (!label.empty()) Text(img, label, cv::Point(x, A.y + A.height + 22), 0.45, 1);
  };
  auto ytick = [&](double v, bool major, const std::string& label) {
    const int y = int(std::lround(fr.ToPixel(fr.xlog ? fr.x0 : 0, v).y));
    if (y < A.y - 1 || y > A.y + A.height + 1) return;
    if (grid && major) cv::line(img, cv::Point(A.x, y), cv::Point(A.x + A.width, y), kGrid, 1);
    cv::line(img, cv::Point(A.x - (major ? 6 : 3), y), cv::Point(A.x, y), kBlack, 1);
    if (!label.empty()) Text(img, label, cv::Point(A.x - 9, y + 5), 0.45, 2);
  };
  auto ticks = [&](bool log, double lo, double hi, const std::function<void(double, bool, const std::string&)>& put) {
    if (!log) {
      const std::vector<double> t = NiceTicks(lo, hi, 7);
      const double step = t.size() > 1 ? t[1] - t[0] : 1;
      for (double v : t) put(v, true, FormatTick(v, step));
      return;
    }
    const int e0 = int(std::floor(std::log10(lo) + 1e-9)), e1 = int(std::ceil(std::log10(hi) - 1e-9));
    const bool few = e1 - e0 <= 2;
    const int every = std::max(1, (e1 - e0) / 8);
    for (int e = e0; e <= e1; ++e) {
      put(std::pow(10, e), true, (e - e0) % every == 0 ? FormatDecade(e) : "");
      for (int m = 2; m <= 9; ++m) {
        const double v = m * std::pow(10, e);
        if (v < lo || v > hi) continue;
        char buf[32];
        std::snprintf(buf, sizeof(buf), "%g", v);
        put(v, false, few && (m == 2 || m == 5) ? buf : "");
      }
    }
  };
  ticks(fr.xlog, fr.x0, fr.x1, xtick);
  ticks(fr.ylog, fr.y0, fr.y1, ytick);
  cv::rectangle(img, A, kBlack, 1);
  Text(img, xlabel, cv::Point(A.x + A.width / 2, A.y + A.height + 48), 0.55, 1);
  TextVertical(img, ylabel, cv::Point(A.x - 70, A.y + A.height / 2));
}

}  // namespace

std::vector<double> NiceTicks(double lo, double hi, int target) {
  std::vector<double> t;
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi)) return t;
  const double raw = (hi - lo) / std::max(1, target);
  const double mag = std::pow(10, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  for (double v = std::ceil(lo / step - 1e-9) * step; v <= hi + 1e-9 * step; v += step)
    t.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
  return t;
}

cv::Point2d PlotFrame::ToPixel(double x, double y) const {
  const double tx = xlog ? (std::log10(x) - std::log10(x0)) / (std::log10(x1) - std::log10(x0)) : (x - x0) / (x1 - x0);
  const double ty = ylog ? (std::log10(y) - std::log10(y0)) / (std::log10(y1) - std::log10(y0)) : (y - y0) / (y1 - y0);
  return {area.x + tx * area.width, area.y + (1 - ty) * area.height};
}

PlotFrame ComputePlotFrame(const PlotOptions& o, const std::vector<PlotSeries>& series) {
  WHVS_CHECK(o.width >= 200 && o.height >= 150, "figure: size must be at least 200 x 150 px, got ", o.width, " x ",
             o.height);
  PlotFrame f;
  f.xlog = o.x.log, f.ylog = o.y.log;
  f.x0 = o.x.min, f.x1 = o.x.max, f.y0 = o.y.min, f.y1 = o.y.max;
  WHVS_CHECK(!(f.xlog && f.x0 <= 0) && !(f.ylog && f.y0 <= 0), "figure: log axis limits must be > 0");
  AutoRange(series, true, f.xlog, &f.x0, &f.x1);
  AutoRange(series, false, f.ylog, &f.y0, &f.y1);
  const int left = 100, right = 30, top = o.title.empty() ? 25 : 50, bottom = 70;
  f.area = cv::Rect(left, top, o.width - left - right, o.height - top - bottom);
  return f;
}

cv::Mat RenderLinePlot(const PlotOptions& o, const std::vector<PlotSeries>& series) {
  const PlotFrame fr = ComputePlotFrame(o, series);
  cv::Mat img(o.height, o.width, CV_8UC3, cv::Scalar(255, 255, 255));
  DrawAxes(img, fr, o.x.label, o.y.label, true);
  {
    cv::Mat plot = img.clone();
    for (const auto& s : series) DrawBand(plot, fr, s);
    for (const auto& s : series) DrawSeriesLine(plot, fr, s);
    plot(fr.area).copyTo(img(fr.area));  // everything clipped to the plot area
  }
  cv::rectangle(img, fr.area, kBlack, 1);
  if (!o.title.empty()) Text(img, o.title, cv::Point(o.width / 2, 32), 0.65, 1, kBlack, 1);
  if (o.legend) {
    std::vector<const PlotSeries*> items;
    for (const auto& s : series)
      if (!s.label.empty()) items.push_back(&s);
    if (!items.empty()) {
      int wmax = 0, base = 0;
      for (const auto* s : items) wmax = std::max(wmax, cv::getTextSize(s->label, kFont, 0.45, 1, &base).width);
      const int bw = wmax + 62, bh = 22 * int(items.size()) + 8;
      const bool left = o.legend_corner == 1 || o.legend_corner == 2, bottom = o.legend_corner >= 2;
      const cv::Rect box(left ? fr.area.x + 8 : fr.area.x + fr.area.width - bw - 8,
                         bottom ? fr.area.y + fr.area.height - bh - 8 : fr.area.y + 8, bw, bh);
      cv::rectangle(img, box, cv::Scalar(255, 255, 255), cv::FILLED);
      cv::rectangle(img, box, kAxisGrey, 1);
      for (size_t i = 0; i < items.size(); ++i) {
        const int y = box.y + 18 + 22 * int(i);
        double dash = 0;
        DrawSegment(img, cv::Point2d(box.x + 8, y - 5), cv::Point2d(box.x + 44, y - 5), cv::Rect(0, 0, img.cols, img.rows),
                    items[i]->color, std::max(1, int(std::lround(items[i]->width))), items[i]->dashed, &dash);
        Text(img, items[i]->label, cv::Point(box.x + 52, y), 0.45);
      }
    }
  }
  return img;
}

cv::Vec3b ColormapColor(Colormap map, double t) {
  t = std::isfinite(t) ? std::clamp(t, 0.0, 1.0) : 0.0;
  if (map == Colormap::kDiverging) {
    // Blue (0) -> white (0.5) -> red (1), linear in RGB.
    const double u = 2 * t - 1;
    const cv::Vec3d blue(180, 90, 30), white(255, 255, 255), red(30, 40, 190);
    const cv::Vec3d c = u < 0 ? white + (blue - white) * (-u) : white + (red - white) * u;
    return cv::Vec3b(cv::saturate_cast<uchar>(c[0]), cv::saturate_cast<uchar>(c[1]), cv::saturate_cast<uchar>(c[2]));
  }
  static const cv::Mat lut = [] {
    cv::Mat ramp(256, 1, CV_8UC1), out;
    for (int i = 0; i < 256; ++i) ramp.at<uchar>(i) = uchar(i);
    cv::applyColorMap(ramp, out, cv::COLORMAP_VIRIDIS);
    return out;
  }();
  return lut.at<cv::Vec3b>(int(std::lround(t * 255)));
}

cv::Point2d PolarFrame::ToPixel(double theta, double r) const {
  const double rp = r / r_max * radius_px;
  return {centre.x + rp * std::cos(theta), centre.y - rp * std::sin(theta)};
}

cv::Mat RenderPolarHeatmap(const PolarHeatmapOptions& o, const std::vector<double>& theta, const std::vector<double>& r,
                           const std::vector<double>& values, PolarFrame* frame_out) {
  WHVS_CHECK(theta.size() >= 2 && r.size() >= 2 && values.size() == theta.size() * r.size(),
             "polar heat map: need theta x r values (", theta.size(), " x ", r.size(), "), got ", values.size());
  WHVS_CHECK(o.size >= 300, "polar heat map: size must be >= 300 px");
  const int H = o.size, W = o.size + 170;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  PolarFrame fr;
  const int top = o.title.empty() ? 40 : 75;  // room for the 90-degree label (and the title)
  fr.radius_px = (H - top - 60) / 2.0;
  fr.centre = cv::Point2d(fr.radius_px + 60, top + fr.radius_px + 10);
  const double dr = r[1] - r[0], dth = 2 * kPi / theta.size();
  fr.r_max = std::isfinite(o.r_max) ? o.r_max : r.back() + 0.5 * dr;
  double vmin = o.vmin, vmax = o.vmax;
  ValueRange(values, o.colormap, &vmin, &vmax);
  const int nth = int(theta.size()), nr = int(r.size());
  for (int py = int(fr.centre.y - fr.radius_px) - 1; py <= int(fr.centre.y + fr.radius_px) + 1; ++py) {
    if (py < 0 || py >= H) continue;
    for (int px = int(fr.centre.x - fr.radius_px) - 1; px <= int(fr.centre.x + fr.radius_px) + 1; ++px) {
      const double dx = px - fr.centre.x, dy = fr.centre.y - py;
      const double rp = std::hypot(dx, dy);
      if (rp > fr.radius_px) continue;
      const double rv = rp / fr.radius_px * fr.r_max;
      const int ir = int(std::floor((rv - (r[0] - 0.5 * dr)) / dr));
      if (ir < 0 || ir >= nr) continue;
      double th = std::atan2(dy, dx) - (theta[0] - 0.5 * dth);
      th = std::fmod(th, 2 * kPi);
      if (th < 0) th += 2 * kPi;
      const int it = std::min(nth - 1, int(th / dth));
      const double v = values[size_t(it) * nr + ir];
      img.at<cv::Vec3b>(py, px) = std::isfinite(v) ? ColormapColor(o.colormap, (v - vmin) / (vmax - vmin))
                                                   : cv::Vec3b(200, 200, 200);
    }
  }
  // Rings at nice radii, spokes every 30 degrees.
  for (double rr : NiceTicks(0, fr.r_max, 4)) {
    if (rr <= 0 || rr > fr.r_max * 1.0001) continue;
    cv::circle(img, Fixed(fr.centre), int(std::lround(rr / fr.r_max * fr.radius_px * (1 << kShift))),
               cv::Scalar(255, 255, 255), 1, cv::LINE_AA, kShift);
    const cv::Point2d p = fr.ToPixel(-kPi / 2 + 0.08, rr);
    Text(img, FormatTick(rr, fr.r_max / 4), cv::Point(int(p.x) + 3, int(p.y) - 3), 0.4, 0, cv::Scalar(255, 255, 255));
  }
  cv::circle(img, Fixed(fr.centre), int(std::lround(fr.radius_px * (1 << kShift))), kBlack, 1, cv::LINE_AA, kShift);
  for (int deg = 0; deg < 360; deg += 30) {
    const double a = deg * kPi / 180;
    cv::line(img, Fixed(fr.centre), Fixed(fr.ToPixel(a, fr.r_max)), cv::Scalar(255, 255, 255), 1, cv::LINE_AA, kShift);
    const cv::Point2d p = fr.ToPixel(a, fr.r_max * 1.07);
    Text(img, std::to_string(deg), cv::Point(int(p.x), int(p.y) + 5), 0.45, 1);
  }
  if (!o.radius_label.empty())
    Text(img, "radius: " + o.radius_label + ", angle: direction (deg, going to, from +X counter-clockwise)",
         cv::Point(10, H - 12), 0.42);
  if (!o.title.empty()) Text(img, o.title, cv::Point(W / 2, 30), 0.6, 1);
  DrawColorbar(img, cv::Rect(W - 150, top + 20, 22, H - top - 100), o.colormap, vmin, vmax, o.colorbar_label);
  if (frame_out) *frame_out = fr;
  return img;
}

cv::Mat RenderFieldImage(const FieldImageOptions& o, const std::vector<double>& x, const std::vector<double>& y,
                         const std::vector<double>& values, PlotFrame* frame_out) {
  WHVS_CHECK(x.size() >= 2 && y.size() >= 2 && values.size() == x.size() * y.size(),
             "field image: need ny x nx values (", y.size(), " x ", x.size(), "), got ", values.size());
  WHVS_CHECK(o.width >= 300 && o.height >= 200, "field image: size must be at least 300 x 200 px");
  cv::Mat img(o.height, o.width, CV_8UC3, cv::Scalar(255, 255, 255));
  const double dx = (x.back() - x.front()) / (x.size() - 1), dy = (y.back() - y.front()) / (y.size() - 1);
  PlotFrame fr;
  fr.x0 = x.front() - 0.5 * dx, fr.x1 = x.back() + 0.5 * dx;
  fr.y0 = y.front() - 0.5 * dy, fr.y1 = y.back() + 0.5 * dy;
  const int top = o.title.empty() ? 25 : 50;
  // Equal scale on both axes within the available area (left of the colourbar).
  const int aw = o.width - 100 - 190, ah = o.height - top - 70;
  const double scale = std::min(aw / (fr.x1 - fr.x0), ah / (fr.y1 - fr.y0));
  fr.area = cv::Rect(100, top, std::max(2, int((fr.x1 - fr.x0) * scale)), std::max(2, int((fr.y1 - fr.y0) * scale)));
  double vmin = o.vmin, vmax = o.vmax;
  ValueRange(values, o.colormap, &vmin, &vmax);
  const int nx = int(x.size()), ny = int(y.size());
  for (int py = fr.area.y; py < fr.area.y + fr.area.height; ++py)
    for (int px = fr.area.x; px < fr.area.x + fr.area.width; ++px) {
      const double xv = fr.x0 + (px + 0.5 - fr.area.x) / fr.area.width * (fr.x1 - fr.x0);
      const double yv = fr.y1 - (py + 0.5 - fr.area.y) / fr.area.height * (fr.y1 - fr.y0);
      const int ix = std::clamp(int(std::floor((xv - fr.x0) / dx)), 0, nx - 1);
      const int iy = std::clamp(int(std::floor((yv - fr.y0) / dy)), 0, ny - 1);
      const double v = values[size_t(iy) * nx + ix];
      img.at<cv::Vec3b>(py, px) = std::isfinite(v) ? ColormapColor(o.colormap, (v - vmin) / (vmax - vmin))
                                                   : cv::Vec3b(200, 200, 200);
    }
  DrawAxes(img, fr, o.x_label, o.y_label, false);
  if (!o.title.empty()) Text(img, o.title, cv::Point(fr.area.x + fr.area.width / 2, 32), 0.6, 1);
  DrawColorbar(img, cv::Rect(fr.area.x + fr.area.width + 25, fr.area.y, 22, fr.area.height), o.colormap, vmin, vmax,
               o.colorbar_label);
  if (frame_out) *frame_out = fr;
  return img;
}

}  // namespace whvs
