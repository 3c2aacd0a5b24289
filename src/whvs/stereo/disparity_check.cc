// The photometric check of a disparity map (disparity_check.h).
#include "whvs/stereo/disparity_check.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "whvs/core/error.h"
#include "whvs/stereo/disparity_estimator.h"

namespace whvs {

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

cv::Mat FineTexture(const cv::Mat& image8, double sigma) {
  cv::Mat f, blurred;
  image8.convertTo(f, CV_64F);
  cv::GaussianBlur(f, blurred, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT);
  return f - blurred;
}

// Unnormalized box sums over w x w (zero outside the image).
cv::Mat BoxSum(const cv::Mat& m, int w) {
  cv::Mat out;
  cv::boxFilter(m, out, CV_64F, cv::Size(w, w), cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
  return out;
}

// The working area: the region grown by the widest window used, clipped to the image.
cv::Rect WorkArea(const cv::Rect& region, const cv::Size& size, const DisparityCheckOptions& o) {
  const cv::Rect image(0, 0, size.width, size.height);
  const cv::Rect r = region.area() > 0 ? (region & image) : image;
  const int margin = 3 * o.window / 2 + o.zncc_window / 2 + int(std::ceil(3 * o.texture_sigma)) + 1;
  return cv::Rect(r.x - margin, r.y - margin, r.width + 2 * margin, r.height + 2 * margin) & image;
}

// The right view's fine texture sampled at (u - d, v) over `area` (rows of `right_texture` are
// the area's), and the pixels where that sample exists (CV_64F 0/1).
void WarpRight(const cv::Mat& right_texture, const cv::Mat& disparity, const cv::Rect& area, cv::Mat* warped,
               cv::Mat* valid) {
  cv::Mat map_x(area.size(), CV_32F), map_y(area.size(), CV_32F);
  *valid = cv::Mat::zeros(area.size(), CV_64F);
  const float umax = float(right_texture.cols - 1);
  for (int v = 0; v < area.height; ++v) {
    const float* d = disparity.ptr<float>(v + area.y) + area.x;
    float* mx = map_x.ptr<float>(v);
    float* my = map_y.ptr<float>(v);
    double* ok = valid->ptr<double>(v);
    for (int u = 0; u < area.width; ++u) {
      const float x = float(u + area.x) - d[u];
      const bool inside = std::isfinite(x) && x >= 0 && x <= umax;
      mx[u] = inside ? x : -1.f;
      my[u] = float(v);
      ok[u] = inside ? 1.0 : 0.0;
    }
  }
  cv::remap(right_texture, *warped, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
}

// The map's own noise (disparity_check.h): the mean over W x W of the squared second
// differences r = d - (d(-lag) + d(+lag)) / 2 along rows and columns, over 1.5 (the variance
// of r for white noise of unit variance); 0 where no r exists.
cv::Mat MapNoiseSquared(const cv::Mat& d, int lag, int W) {
  cv::Mat r2 = cv::Mat::zeros(d.size(), CV_64F), n = cv::Mat::zeros(d.size(), CV_64F);
  for (int v = 0; v < d.rows; ++v)
    for (int u = 0; u < d.cols; ++u) {
      const float c = d.at<float>(v, u);
      if (!std::isfinite(c)) continue;
      if (u >= lag && u + lag < d.cols) {
        const double r = c - 0.5 * (double(d.at<float>(v, u - lag)) + d.at<float>(v, u + lag));
        if (std::isfinite(r)) r2.at<double>(v, u) += r * r, n.at<double>(v, u) += 1;
      }
      if (v >= lag && v + lag < d.rows) {
        const double r = c - 0.5 * (double(d.at<float>(v - lag, u)) + d.at<float>(v + lag, u));
        if (std::isfinite(r)) r2.at<double>(v, u) += r * r, n.at<double>(v, u) += 1;
      }
    }
  const cv::Mat sr = BoxSum(r2, W), sn = BoxSum(n, W);
  cv::Mat out(d.size(), CV_64F);
  for (int v = 0; v < d.rows; ++v)
    for (int u = 0; u < d.cols; ++u)
      out.at<double>(v, u) = sn.at<double>(v, u) > 0 ? sr.at<double>(v, u) / sn.at<double>(v, u) / 1.5 : 0.0;
  return out;
}

// sigma_d over the area from the texture residual e, the left texture's gradient g, the valid
// pixels w and the map's noise (disparity_check.h).
cv::Mat SigmaFromResidual(const cv::Mat& e, const cv::Mat& g, const cv::Mat& w, const cv::Mat& map_noise2,
                          const DisparityCheckOptions& o) {
  const int W = o.window;
  const cv::Mat n = BoxSum(w, W), see = BoxSum(e.mul(e), W), seg = BoxSum(e.mul(g), W),
                sgg = BoxSum(g.mul(g).mul(w), W);
  cv::Mat var(e.size(), CV_64F), step2(e.size(), CV_64F), has(e.size(), CV_64F);
  const double min_n = 0.5 * W * W;
  for (int v = 0; v < e.rows; ++v)
    for (int u = 0; u < e.cols; ++u) {
      const double nn = n.at<double>(v, u), gg = sgg.at<double>(v, u), eg = seg.at<double>(v, u);
      const bool ok = nn >= min_n && gg > 1e-6 * nn;
      const double residual = ok ? std::max(see.at<double>(v, u) - eg * eg / gg, 0.0) : 0.0;
      var.at<double>(v, u) = ok ? residual / (nn - 1) / gg : 0.0;
      step2.at<double>(v, u) = ok ? (eg / gg) * (eg / gg) : 0.0;
      has.at<double>(v, u) = ok ? 1.0 : 0.0;
    }
  const cv::Mat ns = BoxSum(has, 3 * W), ss = BoxSum(step2, 3 * W), sv = BoxSum(var, 3 * W);
  cv::Mat sigma(e.size(), CV_32F, kNaN);
  const double s2 = o.scale * o.scale;
  for (int v = 0; v < e.rows; ++v)
    for (int u = 0; u < e.cols; ++u)
      if (has.at<double>(v, u) > 0 && w.at<double>(v, u) > 0) {
        const double k = ns.at<double>(v, u), mean_var = sv.at<double>(v, u) / k;
        const double excess = ss.at<double>(v, u) / k - mean_var;
        const double noise2 = o.map_noise_weight * o.map_noise_weight * map_noise2.at<double>(v, u);
        sigma.at<float>(v, u) = float(std::sqrt(s2 * (std::max(excess, mean_var) + noise2)));
      }
  return sigma;
}

// Fine-texture ZNCC of a and b over the valid pixels w of each window.
cv::Mat WindowZncc(const cv::Mat& a, const cv::Mat& b, const cv::Mat& w, int window) {
  const cv::Mat aw = a.mul(w), bw = b.mul(w);
  const cv::Mat n = BoxSum(w, window), sa = BoxSum(aw, window), sb = BoxSum(bw, window),
                saa = BoxSum(aw.mul(a), window), sbb = BoxSum(bw.mul(b), window), sab = BoxSum(aw.mul(b), window);
  cv::Mat z(a.size(), CV_32F, kNaN);
  const double min_n = 0.5 * window * window;
  constexpr double kMinVariance = 0.25;  // DN^2: below, the window holds no texture to correlate
  for (int v = 0; v < a.rows; ++v)
    for (int u = 0; u < a.cols; ++u) {
      const double nn = n.at<double>(v, u);
      if (w.at<double>(v, u) <= 0 || nn < min_n) continue;
      const double ma = sa.at<double>(v, u) / nn, mb = sb.at<double>(v, u) / nn;
      const double va = saa.at<double>(v, u) / nn - ma * ma, vb = sbb.at<double>(v, u) / nn - mb * mb;
      if (va < kMinVariance || vb < kMinVariance) continue;
      z.at<float>(v, u) = float((sab.at<double>(v, u) / nn - ma * mb) / std::sqrt(va * vb));
    }
  return z;
}

double Median(std::vector<float>* v) {
  if (v->empty()) return std::numeric_limits<double>::quiet_NaN();
  std::nth_element(v->begin(), v->begin() + v->size() / 2, v->end());
  return (*v)[v->size() / 2];
}

}  // namespace

void DisparityCheckOptions::Check() const {
  WHVS_CHECK(window >= 3 && window % 2 == 1, "disparity check window: must be odd and >= 3 px, got ", window);
  WHVS_CHECK(zncc_window >= 3 && zncc_window % 2 == 1, "disparity check zncc_window: must be odd and >= 3 px, got ",
             zncc_window);
  WHVS_CHECK(std::isfinite(texture_sigma) && texture_sigma > 0, "disparity check texture_sigma: must be > 0 px, got ",
             texture_sigma);
  WHVS_CHECK(std::isfinite(scale) && scale > 0, "uncertainty scale: must be > 0, got ", scale);
  WHVS_CHECK(std::isfinite(map_noise_weight) && map_noise_weight >= 0,
             "disparity check map_noise_weight: must be >= 0, got ", map_noise_weight);
  WHVS_CHECK(map_noise_lag >= 1, "disparity check map_noise_lag: must be >= 1 px, got ", map_noise_lag);
}

DisparityCheck CheckDisparity(const cv::Mat& left, const cv::Mat& right, const cv::Mat& disparity,
                              const cv::Rect& region, const DisparityCheckOptions& options) {
  options.Check();
  CheckStereoPair(left, right, "disparity check");
  WHVS_CHECK(disparity.type() == CV_32FC1 && disparity.size() == left.size(),
             "disparity check: the disparity must be CV_32FC1 of the images' size ", left.cols, "x", left.rows,
             ", got ", disparity.cols, "x", disparity.rows);
  const cv::Rect area = WorkArea(region, left.size(), options);
  DisparityCheck out;
  out.sigma_d = cv::Mat(left.size(), CV_32F, kNaN);
  out.zncc = cv::Mat(left.size(), CV_32F, kNaN);
  if (area.area() == 0) return out;
  const cv::Mat tl = FineTexture(left(area), options.texture_sigma);
  const cv::Mat tr = FineTexture(right(cv::Rect(0, area.y, right.cols, area.height)), options.texture_sigma);
  cv::Mat warped, valid, g;
  WarpRight(tr, disparity, area, &warped, &valid);
  cv::Sobel(tl, g, CV_64F, 1, 0, 1, 0.5, 0, cv::BORDER_REFLECT);
  const cv::Mat e = (tl - warped).mul(valid);
  const cv::Mat noise2 = MapNoiseSquared(disparity(area), options.map_noise_lag, options.window);
  const cv::Mat sigma = SigmaFromResidual(e, g, valid, noise2, options);
  const cv::Mat zncc = WindowZncc(tl, warped, valid, options.zncc_window);
  const cv::Rect judged = region.area() > 0 ? (region & cv::Rect(0, 0, left.cols, left.rows))
                                            : cv::Rect(0, 0, left.cols, left.rows);
  const cv::Rect in_area(judged.x - area.x, judged.y - area.y, judged.width, judged.height);
  sigma(in_area).copyTo(out.sigma_d(judged));
  zncc(in_area).copyTo(out.zncc(judged));
  return out;
}

DisparityCheckSummary SummarizeCheck(const DisparityCheck& check) {
  std::vector<float> z, s;
  long low = 0;
  for (int v = 0; v < check.zncc.rows; ++v) {
    const float* zr = check.zncc.ptr<float>(v);
    const float* sr = check.sigma_d.ptr<float>(v);
    for (int u = 0; u < check.zncc.cols; ++u) {
      if (!std::isfinite(zr[u]) || !std::isfinite(sr[u])) continue;
      z.push_back(zr[u]);
      s.push_back(sr[u]);
      if (zr[u] < 0.5f) ++low;
    }
  }
  DisparityCheckSummary out;
  out.pixels = long(z.size());
  out.zncc_low_fraction = z.empty() ? 0.0 : double(low) / double(z.size());
  out.zncc_median = Median(&z);
  out.sigma_d_median = Median(&s);
  return out;
}

}  // namespace whvs
