#include "whvs/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <utility>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "whvs/core/error.h"

namespace whvs {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Returns a CV_32F or CV_64F single-channel image as CV_64F (a view when already CV_64F).
cv::Mat AsDouble(const cv::Mat& m, const char* name) {
  WHVS_CHECK(!m.empty(), name, ": empty image");
  WHVS_CHECK(m.channels() == 1, name, ": expected a single-channel image, got ", m.channels(),
             " channels");
  WHVS_CHECK(m.depth() == CV_32F || m.depth() == CV_64F, name,
             ": expected a float image (CV_32F or CV_64F)");
  if (m.depth() == CV_64F) return m;
  cv::Mat out;
  m.convertTo(out, CV_64F);
  return out;
}

void CheckRegion(const cv::Rect& region, const cv::Size& size, const char* what) {
  WHVS_CHECK(region.width > 0 && region.height > 0, what, ": region ", region.width, "x",
             region.height, " is empty");
  WHVS_CHECK(region.x >= 0 && region.y >= 0 && region.x + region.width <= size.width &&
                 region.y + region.height <= size.height,
             what, ": region x [", region.x, ", ", region.x + region.width, "), y [", region.y,
             ", ", region.y + region.height, ") is not inside the ", size.width, "x",
             size.height, " image");
}

}  // namespace

DisparityMetrics CompareDisparity(const cv::Mat& d_in, const cv::Mat& d_gt_in,
                                  const cv::Mat& gt_valid, const cv::Rect& region) {
  const cv::Mat d = AsDouble(d_in, "CompareDisparity d");
  const cv::Mat gt = AsDouble(d_gt_in, "CompareDisparity d_gt");
  WHVS_CHECK(d.size() == gt.size(), "CompareDisparity: d is ", d.cols, "x", d.rows,
             " but d_gt is ", gt.cols, "x", gt.rows);
  if (!gt_valid.empty()) {
    WHVS_CHECK(gt_valid.type() == CV_8UC1, "CompareDisparity gt_valid: expected CV_8UC1");
    WHVS_CHECK(gt_valid.size() == gt.size(), "CompareDisparity gt_valid: is ", gt_valid.cols,
               "x", gt_valid.rows, " but d_gt is ", gt.cols, "x", gt.rows);
  }
  CheckRegion(region, gt.size(), "CompareDisparity");

  // GT-valid pixels in raster order: d_gt, |error| (NaN where d is not finite), position.
  struct Valid {
    double g, e;
    long idx;
  };
  std::vector<Valid> valid;
  valid.reserve(static_cast<size_t>(region.area()));
  double sum = 0;
  long n = 0, bad1 = 0, d1 = 0;
  for (int v = region.y; v < region.y + region.height; ++v) {
    const double* dr = d.ptr<double>(v);
    const double* gr = gt.ptr<double>(v);
    const uint8_t* mr = gt_valid.empty() ? nullptr : gt_valid.ptr<uint8_t>(v);
    for (int u = region.x; u < region.x + region.width; ++u) {
      const double g = gr[u];
      if (!std::isfinite(g) || (mr && mr[u] == 0)) continue;
      double e = kNaN;
      if (std::isfinite(dr[u])) {
        e = std::abs(dr[u] - g);
        sum += e;
        ++n;
        if (e > 1.0) ++bad1;
        if (e > 3.0 && e > 0.05 * std::abs(g)) ++d1;
      }
      valid.push_back({g, e, static_cast<long>(valid.size())});
    }
  }
  WHVS_CHECK(!valid.empty(), "CompareDisparity: no valid ground-truth pixel in the region x [",
             region.x, ", ", region.x + region.width, "), y [", region.y, ", ",
             region.y + region.height, ")");

  DisparityMetrics m;
  m.pixels = n;
  m.coverage = static_cast<double>(n) / static_cast<double>(valid.size());
  if (n == 0) {
    m.epe = m.far_epe = m.bad1_pct = m.d1_pct = kNaN;
    return m;
  }
  m.epe = sum / n;
  m.bad1_pct = 100.0 * bad1 / n;
  m.d1_pct = 100.0 * d1 / n;

  // Far field: the ceil(N/3) smallest d_gt; equal d_gt are taken in raster order, so the
  // selection depends on the ground truth only.
  const size_t k = (valid.size() + 2) / 3;
  auto less = [](const Valid& a, const Valid& b) {
    return a.g != b.g ? a.g < b.g : a.idx < b.idx;
  };
  std::nth_element(valid.begin(), valid.begin() + static_cast<std::ptrdiff_t>(k - 1),
                   valid.end(), less);
  double far_sum = 0;
  long far_n = 0;
  for (size_t i = 0; i < k; ++i) {
    if (std::isnan(valid[i].e)) continue;
    far_sum += valid[i].e;
    ++far_n;
  }
  m.far_epe = far_n > 0 ? far_sum / far_n : kNaN;
  return m;
}

double TemporalSigma(const std::vector<cv::Mat>& d, const std::vector<cv::Mat>& d_gt,
                     const cv::Rect& region) {
  WHVS_CHECK(d.size() == d_gt.size(), "TemporalSigma: ", d.size(), " estimates but ",
             d_gt.size(), " ground-truth frames");
  WHVS_CHECK(d.size() >= 2, "TemporalSigma: needs at least 2 frames, got ", d.size());
  std::vector<cv::Mat> e(d.size()), g(d.size());
  for (size_t t = 0; t < d.size(); ++t) {
    e[t] = AsDouble(d[t], "TemporalSigma d");
    g[t] = AsDouble(d_gt[t], "TemporalSigma d_gt");
    WHVS_CHECK(e[t].size() == e[0].size() && g[t].size() == e[0].size(),
               "TemporalSigma: frame ", t, " is not the size of frame 0 (", e[0].cols, "x",
               e[0].rows, ")");
  }
  CheckRegion(region, e[0].size(), "TemporalSigma");
  double sum_rms = 0;
  int steps = 0;
  for (size_t t = 1; t < d.size(); ++t) {
    double ss = 0;
    long n = 0;
    for (int v = region.y; v < region.y + region.height; ++v) {
      const double* e1 = e[t].ptr<double>(v);
      const double* e0 = e[t - 1].ptr<double>(v);
      const double* g1 = g[t].ptr<double>(v);
      const double* g0 = g[t - 1].ptr<double>(v);
      for (int u = region.x; u < region.x + region.width; ++u) {
        const double r = (e1[u] - e0[u]) - (g1[u] - g0[u]);
        if (!std::isfinite(r) || !std::isfinite(e1[u]) || !std::isfinite(e0[u]) ||
            !std::isfinite(g1[u]) || !std::isfinite(g0[u]))
          continue;
        ss += r * r;
        ++n;
      }
    }
    if (n == 0) continue;
    sum_rms += std::sqrt(ss / n);
    ++steps;
  }
  return steps > 0 ? sum_rms / steps : kNaN;
}

namespace {

// eta - gt with each frame's least-squares plane a + b x + c y removed (metrics.h), NaN
// where either is not finite; false when a frame with samples has under 3 or they are
// collinear.
// planes (when given): each frame's a, b, c (about x[0], y[0]; NaN for a frame without samples).
bool ErrorPlaneRemoved(const std::vector<float>& eta, const std::vector<float>& eta_gt, int nt, int ny, int nx,
                       const std::vector<double>& x, const std::vector<double>& y, std::vector<double>* error,
                       std::vector<cv::Vec3d>* planes = nullptr) {
  const size_t plane = static_cast<size_t>(ny) * nx;
  error->assign(static_cast<size_t>(nt) * plane, kNaN);
  if (planes) planes->assign(size_t(nt), cv::Vec3d(kNaN, kNaN, kNaN));
  for (int t = 0; t < nt; ++t) {
    const float* p = eta.data() + static_cast<size_t>(t) * plane;
    const float* g = eta_gt.data() + static_cast<size_t>(t) * plane;
    cv::Matx33d A = cv::Matx33d::zeros();
    cv::Vec3d b(0, 0, 0);
    long k = 0;
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const size_t c = static_cast<size_t>(j) * nx + i;
        if (!std::isfinite(p[c]) || !std::isfinite(g[c])) continue;
        const cv::Vec3d r(1.0, x[i] - x[0], y[j] - y[0]);
        A += r * r.t();
        b += r * (double(p[c]) - g[c]);
        ++k;
      }
    if (k == 0) continue;
    cv::Vec3d q;
    if (k < 3 || !cv::solve(A, b, q, cv::DECOMP_LU) || std::abs(cv::determinant(A)) < 1e-12 * std::pow(cv::trace(A), 3))
      return false;
    if (planes) (*planes)[size_t(t)] = q;
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const size_t c = static_cast<size_t>(j) * nx + i;
        if (!std::isfinite(p[c]) || !std::isfinite(g[c])) continue;
        (*error)[static_cast<size_t>(t) * plane + c] =
            double(p[c]) - g[c] - (q[0] + q[1] * (x[i] - x[0]) + q[2] * (y[j] - y[0]));
      }
  }
  return true;
}

// The gain and correlation of eta against gt with each frame's means removed (metrics.h).
void GainMetrics(const std::vector<float>& eta, const std::vector<float>& eta_gt, int nt, size_t plane,
                 EtaMetrics* m) {
  double spg = 0, spp = 0, sgg = 0;
  for (int t = 0; t < nt; ++t) {
    const float* p = eta.data() + static_cast<size_t>(t) * plane;
    const float* g = eta_gt.data() + static_cast<size_t>(t) * plane;
    double mp = 0, mg = 0;
    long k = 0;
    for (size_t i = 0; i < plane; ++i)
      if (std::isfinite(p[i]) && std::isfinite(g[i])) mp += p[i], mg += g[i], ++k;
    if (k == 0) continue;
    mp /= k, mg /= k;
    for (size_t i = 0; i < plane; ++i) {
      if (!std::isfinite(p[i]) || !std::isfinite(g[i])) continue;
      const double a = p[i] - mp, b = g[i] - mg;
      spg += a * b, spp += a * a, sgg += b * b;
    }
  }
  m->gain = sgg > 0 ? spg / sgg : kNaN;
  m->correlation = sgg > 0 && spp > 0 ? spg / std::sqrt(spp * sgg) : kNaN;
}

// The RMSE with the error planes removed, and the planes' height at (cx, cy) (mean and rms over
// the frames with samples) and their rms tilt, into m.
void PlaneRemovedMetrics(const std::vector<float>& eta, const std::vector<float>& eta_gt, int nt, int ny, int nx,
                         const std::vector<double>& x, const std::vector<double>& y, double cx, double cy,
                         EtaMetrics* m) {
  std::vector<double> error;
  std::vector<cv::Vec3d> planes;
  m->rmse_plane_removed = m->plane_height_mean = m->plane_height_rms = m->plane_tilt_rms_deg = kNaN;
  if (!ErrorPlaneRemoved(eta, eta_gt, nt, ny, nx, x, y, &error, &planes)) return;
  double sum = 0;
  long n = 0;
  for (double e : error)
    if (std::isfinite(e)) sum += e * e, ++n;
  m->rmse_plane_removed = n ? std::sqrt(sum / n) : kNaN;
  double h1 = 0, h2 = 0, t2 = 0;
  long k = 0;
  for (const cv::Vec3d& q : planes) {
    if (!std::isfinite(q[0])) continue;
    const double h = q[0] + q[1] * (cx - x[0]) + q[2] * (cy - y[0]);
    const double tilt = std::atan(std::hypot(q[1], q[2])) * 180 / M_PI;
    h1 += h, h2 += h * h, t2 += tilt * tilt, ++k;
  }
  if (k == 0) return;
  m->plane_height_mean = h1 / k, m->plane_height_rms = std::sqrt(h2 / k), m->plane_tilt_rms_deg = std::sqrt(t2 / k);
}

struct CoverageSample {
  double x, error, sigma;
};

// Within-1/2-sigma fractions, rms z, median sigma and rms error of samples [a, b).
void Coverage(std::vector<CoverageSample>::iterator a, std::vector<CoverageSample>::iterator b, double* w1,
              double* w2, double* rms_z, double* median_std, double* rmse) {
  const double n = double(b - a);
  double k1 = 0, k2 = 0, z2 = 0, e2 = 0;
  std::vector<double> s;
  for (auto it = a; it != b; ++it) {
    const double z = std::fabs(it->error) / it->sigma;
    k1 += z <= 1, k2 += z <= 2, z2 += z * z, e2 += it->error * it->error;
    s.push_back(it->sigma);
  }
  std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
  *w1 = k1 / n, *w2 = k2 / n, *rms_z = std::sqrt(z2 / n), *median_std = s[s.size() / 2], *rmse = std::sqrt(e2 / n);
}

}  // namespace

EtaMetrics CompareEta(const std::vector<float>& eta, const std::vector<float>& eta_gt, int nt,
                      int ny, int nx, const std::vector<double>& x, const std::vector<double>& y,
                      double centre_x, double centre_y, double ring_width) {
  WHVS_CHECK(nt > 0 && ny > 0 && nx > 0, "CompareEta: expected positive nt, ny, nx, got ", nt,
             ", ", ny, ", ", nx);
  const size_t plane = static_cast<size_t>(ny) * static_cast<size_t>(nx);
  const size_t total = plane * static_cast<size_t>(nt);
  WHVS_CHECK(eta.size() == total, "CompareEta eta: expected nt*ny*nx = ", total,
             " values, got ", eta.size());
  WHVS_CHECK(eta_gt.size() == total, "CompareEta eta_gt: expected nt*ny*nx = ", total,
             " values, got ", eta_gt.size());
  WHVS_CHECK(x.size() == static_cast<size_t>(nx), "CompareEta x: expected nx = ", nx,
             " values, got ", x.size());
  WHVS_CHECK(y.size() == static_cast<size_t>(ny), "CompareEta y: expected ny = ", ny,
             " values, got ", y.size());
  WHVS_CHECK(std::isfinite(ring_width) && ring_width > 0,
             "CompareEta ring_width: expected > 0 m, got ", ring_width);
  WHVS_CHECK(std::isfinite(centre_x) && std::isfinite(centre_y),
             "CompareEta centre: expected finite coordinates");

  // Pass 1: means, extremes, per-cell and per-ring sums.
  long n = 0;
  double sum_p = 0, sum_g = 0, sum_e = 0, sum_ae = 0, sum_e2 = 0;
  double gmin = std::numeric_limits<double>::infinity(), gmax = -gmin;
  std::vector<double> cell_sum(plane, 0.0);
  std::vector<long> cell_n(plane, 0);
  for (int t = 0; t < nt; ++t) {
    const float* p = eta.data() + static_cast<size_t>(t) * plane;
    const float* g = eta_gt.data() + static_cast<size_t>(t) * plane;
    for (size_t i = 0; i < plane; ++i) {
      if (!std::isfinite(p[i]) || !std::isfinite(g[i])) continue;
      const double pv = p[i], gv = g[i], e = pv - gv;
      ++n;
      sum_p += pv;
      sum_g += gv;
      sum_e += e;
      sum_ae += std::abs(e);
      sum_e2 += e * e;
      gmin = std::min(gmin, gv);
      gmax = std::max(gmax, gv);
      cell_sum[i] += std::abs(e);
      ++cell_n[i];
    }
  }
  WHVS_CHECK(n > 0, "CompareEta: no (t, y, x) where both eta and eta_gt are finite");
  const double mean_p = sum_p / n, mean_g = sum_g / n;

  // Pass 2: variances about the means.
  double ss_p = 0, ss_g = 0;
  for (int t = 0; t < nt; ++t) {
    const float* p = eta.data() + static_cast<size_t>(t) * plane;
    const float* g = eta_gt.data() + static_cast<size_t>(t) * plane;
    for (size_t i = 0; i < plane; ++i) {
      if (!std::isfinite(p[i]) || !std::isfinite(g[i])) continue;
      ss_p += (p[i] - mean_p) * (p[i] - mean_p);
      ss_g += (g[i] - mean_g) * (g[i] - mean_g);
    }
  }

  EtaMetrics m;
  m.samples = n;
  m.bias = sum_e / n;
  m.mae = sum_ae / n;
  m.rmse = std::sqrt(sum_e2 / n);
  PlaneRemovedMetrics(eta, eta_gt, nt, ny, nx, x, y, centre_x, centre_y, &m);
  GainMetrics(eta, eta_gt, nt, plane, &m);
  m.r2 = ss_g > 0 ? 1.0 - sum_e2 / ss_g : kNaN;
  m.nrmse = gmax > gmin ? m.rmse / (gmax - gmin) : kNaN;
  m.hs_pred = 4.0 * std::sqrt(ss_p / n);
  m.hs_gt = 4.0 * std::sqrt(ss_g / n);
  m.hs_error_pct = m.hs_gt > 0 ? 100.0 * (m.hs_pred - m.hs_gt) / m.hs_gt : kNaN;

  m.mae_map.assign(plane, std::numeric_limits<float>::quiet_NaN());
  std::map<long, std::pair<double, double>> rings;  // ring -> (sum r, sum |e|) over samples
  std::map<long, long> ring_n;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const size_t c = static_cast<size_t>(j) * nx + i;
      if (cell_n[c] == 0) continue;
      m.mae_map[c] = static_cast<float>(cell_sum[c] / cell_n[c]);
      const double r = std::hypot(x[i] - centre_x, y[j] - centre_y);
      WHVS_CHECK(std::isfinite(r), "CompareEta: grid coordinate x[", i, "] or y[", j,
                 "] is not finite");
      const long k = static_cast<long>(std::floor(r / ring_width));
      auto& acc = rings[k];
      acc.first += r * cell_n[c];
      acc.second += cell_sum[c];
      ring_n[k] += cell_n[c];
    }
  }
  for (const auto& [k, acc] : rings) {
    const long cnt = ring_n[k];
    m.radial_r.push_back(acc.first / cnt);
    m.radial_mae.push_back(acc.second / cnt);
    m.radial_count.push_back(cnt);
  }
  return m;
}

UncertaintyMetrics CompareEtaStd(const std::vector<float>& eta, const std::vector<float>& eta_std,
                                 const std::vector<float>& eta_gt, int nt, int ny, int nx, const std::vector<double>& x,
                                 const std::vector<double>& y) {
  const size_t n = static_cast<size_t>(nt) * ny * nx;
  WHVS_CHECK(eta.size() == n && eta_std.size() == n && eta_gt.size() == n, "CompareEtaStd: eta, eta_std, gt have ",
             eta.size(), ", ", eta_std.size(), ", ", eta_gt.size(), " values, expected ", n);
  UncertaintyMetrics m;
  std::vector<double> error;
  if (!ErrorPlaneRemoved(eta, eta_gt, nt, ny, nx, x, y, &error)) {
    m.within_1sigma = m.within_2sigma = m.rms_z = m.median_std = m.rmse = kNaN;
    return m;
  }
  std::vector<CoverageSample> samples;
  for (size_t k = 0; k < n; ++k)
    if (std::isfinite(error[k]) && std::isfinite(eta_std[k]) && eta_std[k] > 0)
      samples.push_back({x[k % size_t(nx)], error[k], double(eta_std[k])});
  WHVS_CHECK(!samples.empty(), "CompareEtaStd: no cell has eta, eta_std and the truth");
  m.samples = long(samples.size());
  Coverage(samples.begin(), samples.end(), &m.within_1sigma, &m.within_2sigma, &m.rms_z, &m.median_std, &m.rmse);
  std::sort(samples.begin(), samples.end(), [](const CoverageSample& a, const CoverageSample& b) { return a.x < b.x; });
  for (int b = 0; b < 4 && samples.size() >= 4; ++b) {
    const auto lo = samples.begin() + long(samples.size() * b / 4);
    const auto hi = samples.begin() + long(samples.size() * (b + 1) / 4);
    double w1, w2, z, s, e;
    Coverage(lo, hi, &w1, &w2, &z, &s, &e);
    m.bin_x_max.push_back((hi - 1)->x);
    m.bin_within_1sigma.push_back(w1), m.bin_within_2sigma.push_back(w2);
    m.bin_median_std.push_back(s), m.bin_rmse.push_back(e);
  }
  return m;
}

cv::Mat ErrorImage(const cv::Mat& error_in, double max_abs) {
  const cv::Mat e = AsDouble(error_in, "ErrorImage error");
  WHVS_CHECK(!std::isnan(max_abs), "ErrorImage max_abs: expected a number");
  double scale = max_abs;
  if (!(scale > 0)) {
    scale = 0;
    for (int v = 0; v < e.rows; ++v) {
      const double* r = e.ptr<double>(v);
      for (int u = 0; u < e.cols; ++u)
        if (std::isfinite(r[u])) scale = std::max(scale, std::abs(r[u]));
    }
  }
  cv::Mat gray(e.size(), CV_8UC1);
  cv::Mat invalid(e.size(), CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < e.rows; ++v) {
    const double* r = e.ptr<double>(v);
    uint8_t* gr = gray.ptr<uint8_t>(v);
    uint8_t* ir = invalid.ptr<uint8_t>(v);
    for (int u = 0; u < e.cols; ++u) {
      if (!std::isfinite(r[u])) {
        gr[u] = 0;
        ir[u] = 255;
        continue;
      }
      const double a = scale > 0 ? std::min(1.0, std::abs(r[u]) / scale) : 0.0;
      gr[u] = static_cast<uint8_t>(std::lround(255.0 * a));
    }
  }
  cv::Mat colour;
  cv::applyColorMap(gray, colour, cv::COLORMAP_TURBO);
  colour.setTo(cv::Scalar(0, 0, 0), invalid);
  return colour;
}

}  // namespace whvs
