#include "whvs/stereo/left_right_check.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "whvs/core/error.h"

namespace whvs {

MirroredPair MirrorPair(const cv::Mat& left, const cv::Mat& right) {
  MirroredPair m;
  cv::flip(right, m.left, 1);
  cv::flip(left, m.right, 1);
  return m;
}

DisparityPlane MirrorPlane(const DisparityPlane& p, int width) {
  WHVS_CHECK(p.a < 1, "mirrored plane: the disparity plane's slope along rows a = ", p.a,
             " must be below 1 (the right view has no such plane)");
  const double k = 1 / (1 - p.a);
  return {-p.a * k, p.b * k, (p.a * (width - 1) + p.c) * k};
}

cv::Mat RightFromMirrored(const cv::Mat& mirrored) {
  cv::Mat r;
  cv::flip(mirrored, r, 1);
  return r;
}

namespace {

// The right map at the real column x of row `row` (linear between its two neighbours; NaN when
// either has no value or x is outside).
float RightAt(const float* row, int width, double x) {
  if (!(x >= 0) || x > width - 1) return NAN;
  const int x0 = std::min(int(x), std::max(0, width - 2));  // x = width - 1 interpolates to b
  const double w = x - x0;
  const float a = row[x0], b = width > 1 ? row[x0 + 1] : a;
  if (!std::isfinite(a) || (w > 0 && !std::isfinite(b))) return NAN;
  return float(a + w * (b - a));
}

}  // namespace

LeftRightSummary CompareLeftRight(const cv::Mat& dl, const cv::Mat& dr, const cv::Rect& region, double tolerance) {
  WHVS_CHECK(!dl.empty() && dl.type() == CV_32FC1, "left-right check: the left disparity must be CV_32FC1");
  WHVS_CHECK(dr.type() == CV_32FC1 && dr.size() == dl.size(), "left-right check: the right disparity must be CV_32FC1 of ",
             dl.cols, "x", dl.rows, ", got ", dr.cols, "x", dr.rows);
  WHVS_CHECK(tolerance > 0, "left-right check: tolerance_px must be > 0, got ", tolerance);
  const cv::Rect r = region.empty() ? cv::Rect(0, 0, dl.cols, dl.rows) : (region & cv::Rect(0, 0, dl.cols, dl.rows));
  LeftRightSummary s;
  std::vector<float> err;
  long within = 0;
  for (int v = r.y; v < r.y + r.height; ++v) {
    const float* L = dl.ptr<float>(v);
    const float* R = dr.ptr<float>(v);
    for (int u = r.x; u < r.x + r.width; ++u) {
      if (!std::isfinite(L[u])) continue;
      ++s.pixels;
      const float d = RightAt(R, dr.cols, u - double(L[u]));
      if (!std::isfinite(d)) continue;
      const float e = std::fabs(L[u] - d);
      err.push_back(e);
      within += e <= tolerance;
    }
  }
  s.compared = long(err.size());
  if (s.pixels > 0) s.unmatched_fraction = 1.0 - double(s.compared) / s.pixels;
  if (err.empty()) return s;
  std::nth_element(err.begin(), err.begin() + err.size() / 2, err.end());
  s.median_abs_px = err[err.size() / 2];
  s.consistent_fraction = double(within) / s.compared;
  return s;
}

}  // namespace whvs
