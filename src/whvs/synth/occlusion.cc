#include "whvs/synth/occlusion.h"

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "whvs/core/error.h"

namespace whvs {
namespace {

// Deterministic uniform numbers in [0, 1) (std::mt19937_64 is specified exactly; the
// distributions are not, so we convert the bits ourselves).
struct Rng {
  explicit Rng(uint64_t seed) : gen(seed) {}
  double Uniform() { return (gen() >> 11) * (1.0 / 9007199254740992.0); }
  double Uniform(double a, double b) { return a + (b - a) * Uniform(); }
  std::mt19937_64 gen;
};

// An irregular blob: a union of a few overlapping ellipses around a centre, scaled by s.
struct Blob {
  cv::Point2d centre;
  double radius;
  double parts[5][5];  // dx, dy (in radii), axis a, axis b (in radii), angle (deg)
  void Draw(cv::Mat* mask, double s) const {
    for (const auto& p : parts) {
      const cv::Point c(cvRound(centre.x + p[0] * radius * s), cvRound(centre.y + p[1] * radius * s));
      const cv::Size axes(std::max(1, cvRound(p[2] * radius * s)), std::max(1, cvRound(p[3] * radius * s)));
      cv::ellipse(*mask, c, axes, p[4], 0, 360, cv::Scalar(255), cv::FILLED, cv::LINE_8);
    }
  }
};

}  // namespace

double MaskRatio(const cv::Mat& mask, const cv::Rect& region) {
  WHVS_CHECK(mask.type() == CV_8UC1, "occlusion mask: expected an 8-bit single-channel image");
  const cv::Rect r = region & cv::Rect(0, 0, mask.cols, mask.rows);
  WHVS_CHECK(r.area() > 0, "occlusion mask: the region is empty or outside the image");
  return double(cv::countNonZero(mask(r))) / r.area();
}

cv::Mat MakeOcclusionMask(cv::Size size, const cv::Rect& region_in, const std::string& pattern, double ratio,
                          uint64_t seed) {
  const cv::Rect region = region_in & cv::Rect(0, 0, size.width, size.height);
  WHVS_CHECK(region.area() > 0, "occlusion: the region is empty or outside the image");
  WHVS_CHECK(ratio >= 0 && ratio <= 0.9, "occlusion ratio: must be in [0, 0.9], got ", ratio);
  cv::Mat mask = cv::Mat::zeros(size, CV_8UC1);
  if (pattern == "none" || ratio == 0) return mask;
  WHVS_CHECK(pattern == "localized" || pattern == "distributed",
             "occlusion pattern: expected none, localized or distributed, got '", pattern, "'");
  Rng rng(seed);
  const double target = ratio;
  const double scale = std::sqrt(double(region.area()));
  const bool localized = pattern == "localized";
  long count = 0;  // occluded pixels inside the region
  for (int guard = 0; guard < 2000000; ++guard) {
    Blob b;
    b.centre = {rng.Uniform(region.x, region.x + region.width), rng.Uniform(region.y, region.y + region.height)};
    b.radius = localized ? rng.Uniform(0.05, 0.11) * scale : rng.Uniform(1.5, 5.0);
    const int nparts = localized ? 5 : 1;
    for (int k = 0; k < 5; ++k) {
      auto& p = b.parts[k];
      if (k < nparts) {
        p[0] = k == 0 ? 0 : rng.Uniform(-0.6, 0.6);
        p[1] = k == 0 ? 0 : rng.Uniform(-0.6, 0.6);
        p[2] = rng.Uniform(0.5, 1.0);
        p[3] = rng.Uniform(0.3, 0.8);
        p[4] = rng.Uniform(0, 180);
      } else {
        for (double& x : p) x = 0;
        p[2] = p[3] = 0.0;
      }
    }
    if (!localized) b.parts[0][2] = b.parts[0][3] = 1.0, b.parts[0][4] = 0;
    // Work on the blob's bounding box only (the region count is kept incrementally).
    const double reach = 1.7 * b.radius + 2;
    const cv::Rect box = cv::Rect(cvFloor(b.centre.x - reach), cvFloor(b.centre.y - reach),
                                  cvCeil(2 * reach) + 1, cvCeil(2 * reach) + 1) &
                         cv::Rect(0, 0, size.width, size.height);
    const cv::Rect box_in_region = (box & region) - box.tl();
    auto draw_tile = [&](double s, cv::Mat* tile) {
      *tile = mask(box).clone();
      Blob local = b;
      local.centre -= cv::Point2d(box.tl());
      local.Draw(tile, s);
      return box_in_region.area() > 0 ? cv::countNonZero((*tile)(box_in_region)) : 0;
    };
    const long before = box_in_region.area() > 0 ? cv::countNonZero(mask(box)(box_in_region)) : 0;
    cv::Mat tile;
    const long after = draw_tile(1.0, &tile);
    if (double(count + after - before) / region.area() < target) {
      tile.copyTo(mask(box));
      count += after - before;
      continue;
    }
    // The last blob overshoots: shrink it (bisection on its scale) to hit the target.
    double lo = 0.0, hi = 1.0;
    cv::Mat best = tile;
    for (int it = 0; it < 30; ++it) {
      const double mid = 0.5 * (lo + hi);
      cv::Mat t;
      const double r = double(count + draw_tile(mid, &t) - before) / region.area();
      if (r < target) {
        lo = mid;
      } else {
        hi = mid;
        best = t;
      }
      if (std::fabs(r - target) < 2e-4) {
        best = t;
        break;
      }
    }
    best.copyTo(mask(box));
    return mask;
  }
  WHVS_THROW("occlusion: could not reach the requested ratio ", ratio);
}

void ApplyOcclusion(cv::Mat* image, const cv::Mat& mask, double fill_dn) {
  WHVS_CHECK(image->size() == mask.size(), "occlusion: mask size ", mask.cols, "x", mask.rows,
             " differs from the image size ", image->cols, "x", image->rows);
  // fill_dn is in 8-bit DN of full scale; a 16-bit image gets the same fraction of 65535.
  const double fill = image->depth() == CV_16U ? std::round(fill_dn * 65535.0 / 255.0) : fill_dn;
  image->setTo(cv::Scalar(fill), mask);
}

}  // namespace whvs
