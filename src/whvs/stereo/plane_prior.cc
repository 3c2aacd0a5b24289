#include "whvs/stereo/plane_prior.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "whvs/core/error.h"
#include "whvs/stereo/disparity_estimator.h"
#include "whvs/stereo/photometric.h"

namespace whvs {
namespace {

bool Solve3(const cv::Point3f& p, const cv::Point3f& q, const cv::Point3f& r, DisparityPlane* out) {
  Eigen::Matrix3d A;
  A << p.x, p.y, 1, q.x, q.y, 1, r.x, r.y, 1;
  const double det = A.determinant();
  // Degenerate (nearly collinear) triples: the area of the triangle in px^2.
  if (std::fabs(det) < 100.0) return false;
  const Eigen::Vector3d s = A.partialPivLu().solve(Eigen::Vector3d(p.z, q.z, r.z));
  *out = {s[0], s[1], s[2]};
  return true;
}

DisparityPlane LeastSquares(const std::vector<cv::Point3f>& m, const std::vector<uint8_t>& use) {
  // Centred and scaled coordinates keep the normal equations well conditioned (u, v ~ 10^3).
  double mu = 0, mv = 0, n = 0;
  for (size_t k = 0; k < m.size(); ++k)
    if (use[k]) mu += m[k].x, mv += m[k].y, ++n;
  mu /= n, mv /= n;
  const double s = 1e-3;
  Eigen::Matrix3d AtA = Eigen::Matrix3d::Zero();
  Eigen::Vector3d Atb = Eigen::Vector3d::Zero();
  for (size_t k = 0; k < m.size(); ++k) {
    if (!use[k]) continue;
    const Eigen::Vector3d row(s * (m[k].x - mu), s * (m[k].y - mv), 1);
    AtA += row * row.transpose();
    Atb += row * double(m[k].z);
  }
  const Eigen::Vector3d x = AtA.colPivHouseholderQr().solve(Atb);
  // d = x0 s (u - mu) + x1 s (v - mv) + x2
  return {x[0] * s, x[1] * s, x[2] - x[0] * s * mu - x[1] * s * mv};
}

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

DisparityPlaneFit FitDisparityPlane(const std::vector<cv::Point3f>& m, double min_threshold_px, uint64_t seed) {
  WHVS_CHECK(m.size() >= 20, "disparity plane: needs >= 20 sparse matches, got ", m.size());
  WHVS_CHECK(std::isfinite(min_threshold_px) && min_threshold_px > 0,
             "disparity plane: min_threshold_px must be > 0, got ", min_threshold_px);
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, m.size() - 1);
  DisparityPlane best;
  double best_med = 1e300;
  std::vector<double> r2(m.size());
  for (int it = 0, tried = 0; it < 300 && tried < 3000; ++tried) {
    DisparityPlane p;
    if (!Solve3(m[pick(rng)], m[pick(rng)], m[pick(rng)], &p)) continue;
    ++it;
    for (size_t k = 0; k < m.size(); ++k) {
      const double e = m[k].z - p.At(m[k].x, m[k].y);
      r2[k] = e * e;
    }
    const double med = Median(r2);
    if (med < best_med) best_med = med, best = p;
  }
  WHVS_CHECK(best_med < 1e300, "disparity plane: the ", m.size(), " sparse matches are degenerate (collinear)");
  DisparityPlaneFit fit;
  fit.matches = int(m.size());
  fit.plane = best;
  std::vector<uint8_t> use(m.size());
  // The first threshold comes from the LMedS residuals of all matches (mismatches included,
  // so it is generous); the next ones from the inliers' own MAD.
  std::fill(use.begin(), use.end(), 1);
  for (int pass = 0; pass < 4; ++pass) {
    std::vector<double> abs_r(m.size()), in_r;
    for (size_t k = 0; k < m.size(); ++k) {
      abs_r[k] = std::fabs(m[k].z - fit.plane.At(m[k].x, m[k].y));
      if (use[k]) in_r.push_back(abs_r[k]);
    }
    const double threshold = std::max(min_threshold_px, (pass == 0 ? 4.0 : 3.0) * 1.4826 * Median(in_r));
    int n = 0;
    for (size_t k = 0; k < m.size(); ++k) n += use[k] = abs_r[k] < threshold;
    WHVS_CHECK(n >= 3, "disparity plane: fewer than 3 inliers among ", m.size(), " matches");
    fit.plane = LeastSquares(m, use);
  }
  std::vector<double> res;
  for (size_t k = 0; k < m.size(); ++k) {
    const double e = m[k].z - fit.plane.At(m[k].x, m[k].y);
    if (use[k]) res.push_back(e);
  }
  fit.inliers = int(res.size());
  double s2 = 0;
  for (double e : res) s2 += e * e;
  fit.residual_rms = std::sqrt(s2 / res.size());
  std::sort(res.begin(), res.end());
  fit.residual_low = res[size_t(0.01 * (res.size() - 1))];
  fit.residual_high = res[size_t(0.99 * (res.size() - 1))];
  return fit;
}

DisparityPlaneFit EstimateDisparityPlane(const cv::Mat& left, const cv::Mat& right, const cv::Rect& band) {
  const cv::Rect b = band.area() > 0 ? band : cv::Rect(0, 0, left.cols, left.rows);
  DisparityRange sparse = EstimateDisparityRange(left(b), right(b), 0.6);
  for (auto& m : sparse.sparse) m.x += float(b.x), m.y += float(b.y);
  return FitDisparityPlane(sparse.sparse);
}

cv::Mat WarpRightByPlane(const cv::Mat& right, const DisparityPlane& p) {
  WHVS_CHECK(!right.empty() && right.type() == CV_8UC1, "plane warp: expected an 8-bit gray image");
  cv::Mat mx(right.size(), CV_32FC1), my(right.size(), CV_32FC1);
  for (int v = 0; v < right.rows; ++v) {
    float* x = mx.ptr<float>(v);
    float* y = my.ptr<float>(v);
    for (int u = 0; u < right.cols; ++u) {
      x[u] = float(u - p.At(u, v));
      y[u] = float(v);
    }
  }
  cv::Mat out;
  cv::remap(right, out, mx, my, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  return out;
}

cv::Mat WarpRightByPlane(const cv::Mat& right, const DisparityPlane& p, const cv::Rect& window, int interpolation,
                         int border) {
  WHVS_CHECK(!right.empty() && right.type() == CV_8UC1, "plane warp: expected an 8-bit gray image");
  WHVS_CHECK(window.width > 0 && window.height > 0, "plane warp: empty window");
  cv::Mat mx(window.size(), CV_32FC1), my(window.size(), CV_32FC1);
  for (int y = 0; y < window.height; ++y) {
    float* x = mx.ptr<float>(y);
    float* yy = my.ptr<float>(y);
    const int v = window.y + y;
    for (int k = 0; k < window.width; ++k) {
      const int u = window.x + k;
      x[k] = float(u - p.At(u, v));
      yy[k] = float(v);
    }
  }
  cv::Mat out;
  cv::remap(right, out, mx, my, interpolation, border, 0);
  return out;
}

cv::Mat AddPlaneDisparity(const cv::Mat& residual, const DisparityPlane& p) {
  WHVS_CHECK(!residual.empty() && residual.type() == CV_32FC1, "plane disparity: expected a CV_32FC1 disparity");
  cv::Mat d(residual.size(), CV_32FC1);
  const double scale = 1 - p.a;
  for (int v = 0; v < d.rows; ++v) {
    const float* r = residual.ptr<float>(v);
    float* o = d.ptr<float>(v);
    for (int u = 0; u < d.cols; ++u) o[u] = float(p.At(u, v) + scale * r[u]);  // NaN stays NaN
  }
  return d;
}

CrossFilledPair CrossFillMaskedPixels(const cv::Mat& left, const cv::Mat& right, const cv::Mat& keep_left,
                                      const cv::Mat& keep_right, const DisparityPlane& p) {
  WHVS_CHECK(!left.empty() && left.type() == CV_8UC1 && right.size() == left.size() && right.type() == CV_8UC1,
             "cross fill: expected two 8-bit gray images of the same size");
  for (const cv::Mat* k : {&keep_left, &keep_right})
    WHVS_CHECK(k->empty() || (k->size() == left.size() && k->type() == CV_8UC1), "cross fill: a mask is ",
               k->cols, "x", k->rows, " (type ", k->type(), "), expected ", left.cols, "x", left.rows, " CV_8UC1");
  WHVS_CHECK(std::abs(1 - p.a) > 1e-6, "cross fill: degenerate sea plane (a = ", p.a, ")");
  CrossFilledPair out{left.clone(), right.clone(), keep_left.empty() ? cv::Mat() : keep_left.clone(),
                      keep_right.empty() ? cv::Mat() : keep_right.clone()};
  const int w = left.cols;
  // Fills `dst`'s masked pixels of row v from `src` at column x(u) where src is kept.
  auto fill_row = [&](int v, const cv::Mat& src, const cv::Mat& src_keep, const cv::Mat& dst_keep, cv::Mat* dst,
                      cv::Mat* new_keep, auto&& column, int64_t* count) {
    const uint8_t* km = dst_keep.ptr<uint8_t>(v);
    const uint8_t* s = src.ptr<uint8_t>(v);
    const uint8_t* ks = src_keep.empty() ? nullptr : src_keep.ptr<uint8_t>(v);
    uint8_t* o = dst->ptr<uint8_t>(v);
    uint8_t* nk = new_keep->ptr<uint8_t>(v);
    for (int u = 0; u < w; ++u) {
      if (km[u] != 0) continue;
      const double x = column(u);
      if (!(x >= 0 && x <= w - 1)) continue;
      const int i0 = std::min(int(x), w - 2), i1 = i0 + 1;
      if (ks && (ks[i0] == 0 || ks[i1] == 0)) continue;
      const double f = x - i0;
      o[u] = cv::saturate_cast<uint8_t>((1 - f) * s[i0] + f * s[i1]);
      nk[u] = 255;
      ++*count;
    }
  };
  for (int v = 0; v < left.rows; ++v) {
    if (!keep_left.empty())
      fill_row(v, right, keep_right, keep_left, &out.left, &out.keep_left, [&](int u) { return u - p.At(u, v); },
               &out.filled_left);
    if (!keep_right.empty())  // u - (a u + b v + c) = u'  =>  u = (u' + b v + c) / (1 - a)
      fill_row(v, left, keep_left, keep_right, &out.right, &out.keep_right,
               [&](int u) { return (u + p.b * v + p.c) / (1 - p.a); }, &out.filled_right);
  }
  return out;
}

void PrepareMaskedPair(cv::Mat* left, cv::Mat* right, const cv::Mat& keep_left, const cv::Mat& keep_right,
                       const MaskFillOptions& o, const DisparityPlane* plane) {
  cv::Mat kl = keep_left, kr = keep_right;
  if (o.cross && plane && (!kl.empty() || !kr.empty())) {
    CrossFilledPair c = CrossFillMaskedPixels(*left, *right, kl, kr, *plane);
    *left = c.left, *right = c.right, kl = c.keep_left, kr = c.keep_right;
  }
  if (!kl.empty()) *left = PrepareMaskedPixels(*left, kl, o.paint_radius, o.paint_dn);
  if (!kr.empty()) *right = PrepareMaskedPixels(*right, kr, o.paint_radius, o.paint_dn);
}

}  // namespace whvs
