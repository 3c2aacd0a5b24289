#include "whvs/stereo/photometric.h"

#include <cmath>
#include <vector>
#include <opencv2/imgproc.hpp>

#include "whvs/core/error.h"

namespace whvs {

void FocusMatchOptions::Check() const {
  WHVS_CHECK(std::isfinite(sigma_floor) && sigma_floor >= 0, "focus match: sigma_floor must be >= 0, got ", sigma_floor);
  WHVS_CHECK(std::isfinite(min_sigma) && min_sigma >= 0, "focus match: min_sigma must be >= 0, got ", min_sigma);
  WHVS_CHECK(std::isfinite(max_sigma) && max_sigma > min_sigma, "focus match: max_sigma must be > min_sigma, got ",
             max_sigma);
  WHVS_CHECK(max_side >= 32, "focus match: max_side must be >= 32, got ", max_side);
}

namespace {

cv::Mat Blur(const cv::Mat& image, double sigma) {
  if (sigma <= 0) return image;
  cv::Mat out;
  cv::GaussianBlur(image, out, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT);
  return out;
}

// Sharpness of a float image (already cropped), after an extra blur of `sigma`.
double Sharpness(const cv::Mat& f, double sigma) {
  const cv::Mat b = Blur(f, sigma);
  cv::Mat gx, gy;
  cv::Sobel(b, gx, CV_32F, 1, 0, 3, 1.0 / 8);
  cv::Sobel(b, gy, CV_32F, 0, 1, 3, 1.0 / 8);
  const cv::Rect inner(4, 4, f.cols - 8, f.rows - 8);  // away from the blur's border
  cv::Scalar mean, stddev;
  cv::meanStdDev(b(inner), mean, stddev);
  const double var = stddev[0] * stddev[0];
  if (!(var > 1e-6)) return 0;
  const double energy = cv::mean(gx(inner).mul(gx(inner)) + gy(inner).mul(gy(inner)))[0];
  return energy / var;
}

cv::Rect Window(const cv::Rect& region, int max_side) {
  const int w = std::min(region.width, max_side), h = std::min(region.height, max_side);
  return cv::Rect(region.x + (region.width - w) / 2, region.y + (region.height - h) / 2, w, h);
}

}  // namespace

double NormalizedSharpness(const cv::Mat& image, const cv::Rect& window, double sigma_floor) {
  WHVS_CHECK(image.type() == CV_8UC1, "sharpness: expected an 8-bit gray image");
  WHVS_CHECK(window.width >= 16 && window.height >= 16 && (window & cv::Rect(0, 0, image.cols, image.rows)) == window,
             "sharpness: the window must lie inside the image and be at least 16 x 16 px");
  cv::Mat f;
  image(window).convertTo(f, CV_32F);
  return Sharpness(f, sigma_floor);
}

FocusMatch MatchFocus(cv::Mat* left, cv::Mat* right, const cv::Rect& region, const FocusMatchOptions& o) {
  o.Check();
  WHVS_CHECK(left && right && !left->empty() && left->type() == CV_8UC1 && right->type() == CV_8UC1 &&
                 left->size() == right->size(),
             "focus match: expected two 8-bit gray images of the same size");
  const cv::Rect full(0, 0, left->cols, left->rows);
  const cv::Rect r = region.area() > 0 ? region & full : full;
  WHVS_CHECK(r.width >= 32 && r.height >= 32, "focus match: the region must be at least 32 x 32 px inside the image");
  const cv::Rect w = Window(r, o.max_side);
  cv::Mat fl, fr;
  (*left)(w).convertTo(fl, CV_32F);
  (*right)(w).convertTo(fr, CV_32F);
  FocusMatch m;
  m.sharpness_left = Sharpness(fl, o.sigma_floor);
  m.sharpness_right = Sharpness(fr, o.sigma_floor);
  if (!(m.sharpness_left > 0 && m.sharpness_right > 0)) return m;  // a blank image: nothing to match
  m.blurred_left = m.sharpness_left > m.sharpness_right;
  const cv::Mat& sharp = m.blurred_left ? fl : fr;
  const double target = std::min(m.sharpness_left, m.sharpness_right);
  // Blurs compose in quadrature: the measurement blur of the sharper image is
  // sqrt(sigma_floor^2 + sigma^2).
  auto excess = [&](double sigma) {
    return std::log(Sharpness(sharp, std::sqrt(o.sigma_floor * o.sigma_floor + sigma * sigma)) / target);
  };
  if (excess(o.min_sigma) <= 0) return m;  // within min_sigma: leave both alone
  double lo = o.min_sigma, hi = o.max_sigma;
  if (excess(hi) > 0) {
    lo = hi;
  } else {
    for (int it = 0; it < 20 && hi - lo > 0.01; ++it) {
      const double mid = 0.5 * (lo + hi);
      (excess(mid) > 0 ? lo : hi) = mid;
    }
  }
  m.sigma = 0.5 * (lo + hi);
  cv::Mat* target_image = m.blurred_left ? left : right;
  *target_image = Blur(*target_image, m.sigma);
  return m;
}

cv::Mat FillMaskedPixels(const cv::Mat& image, const cv::Mat& keep) {
  WHVS_CHECK(!image.empty() && image.type() == CV_8UC1, "mask fill: expected an 8-bit gray image");
  WHVS_CHECK(keep.size() == image.size() && keep.type() == CV_8UC1, "mask fill: the mask is ", keep.cols, "x",
             keep.rows, " (type ", keep.type(), "), expected ", image.cols, "x", image.rows, " CV_8UC1");
  if (cv::countNonZero(keep) == int(keep.total())) return image.clone();
  if (cv::countNonZero(keep) == 0) return cv::Mat(image.size(), CV_8UC1, cv::Scalar(128));
  // Level 0: value x weight and weight.
  std::vector<cv::Mat> val(1), wt(1);
  keep.convertTo(wt[0], CV_32F, 1.0 / 255.0);
  cv::threshold(wt[0], wt[0], 0.0, 1.0, cv::THRESH_BINARY);
  image.convertTo(val[0], CV_32F);
  val[0] = val[0].mul(wt[0]);
  double min_w = 0;
  while (true) {
    cv::minMaxLoc(wt.back(), &min_w);
    if (min_w > 0 || (wt.back().cols <= 1 && wt.back().rows <= 1)) break;
    const cv::Size half((wt.back().cols + 1) / 2, (wt.back().rows + 1) / 2);
    cv::Mat v, w;
    cv::resize(val.back(), v, half, 0, 0, cv::INTER_AREA);
    cv::resize(wt.back(), w, half, 0, 0, cv::INTER_AREA);
    val.push_back(v);
    wt.push_back(w);
  }
  // Pull: the estimate of each level, from the coarsest up.
  cv::Mat est;
  cv::divide(val.back(), cv::max(wt.back(), 1e-12), est);
  for (int k = int(val.size()) - 2; k >= 0; --k) {
    cv::Mat up;
    cv::resize(est, up, val[size_t(k)].size(), 0, 0, cv::INTER_LINEAR);
    cv::Mat here;
    cv::divide(val[size_t(k)], cv::max(wt[size_t(k)], 1e-12), here);
    // Where this level has kept pixels under it, its own average; elsewhere the level above.
    // Level 0 is binary: kept pixels keep their value.
    here.copyTo(up, wt[size_t(k)] > (k == 0 ? 0.5 : 1e-6));
    est = up;
  }
  cv::Mat out;
  est.convertTo(out, CV_8U);  // rounds and saturates
  image.copyTo(out, keep);
  return out;
}

cv::Mat PrepareMaskedPixels(const cv::Mat& image, const cv::Mat& keep, int paint_radius, int paint_dn) {
  WHVS_CHECK(paint_radius >= 0, "mask fill: paint radius must be >= 0, got ", paint_radius);
  WHVS_CHECK(paint_dn >= 0 && paint_dn <= 255, "mask fill: paint DN must be in [0, 255], got ", paint_dn);
  cv::Mat out = FillMaskedPixels(image, keep);
  if (paint_radius == 0) return out;
  out.setTo(paint_dn, LargeMaskedRegions(keep, paint_radius));
  return out;
}

cv::Mat LargeMaskedRegions(const cv::Mat& keep, int radius) {
  WHVS_CHECK(radius >= 0, "masked regions: radius must be >= 0, got ", radius);
  cv::Mat large = keep == 0;
  if (radius == 0) return large;
  const cv::Mat disk = cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * radius + 1, 2 * radius + 1});
  // Opening = erosion then dilation; outside the image counts as masked for the erosion, so
  // a region at the image's edge is judged by its own width, not clipped by the edge.
  cv::erode(large, large, disk, {-1, -1}, 1, cv::BORDER_CONSTANT, cv::Scalar(255));
  cv::dilate(large, large, disk, {-1, -1}, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  return large & (keep == 0);
}

cv::Mat GrowLargeMaskedRegions(const cv::Mat& keep, int margin) {
  if (keep.empty() || margin <= 0) return keep.clone();
  cv::Mat grown;
  const cv::Mat disk = cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * margin + 1, 2 * margin + 1});
  cv::dilate(LargeMaskedRegions(keep, margin), grown, disk);
  return keep & ~grown;
}

}  // namespace whvs
