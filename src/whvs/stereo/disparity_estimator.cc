#include "whvs/stereo/disparity_estimator.h"

#include <algorithm>
#include <cmath>
#include <opencv2/core/hal/hal.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "whvs/core/error.h"
#include "whvs/core/logging.h"
#include "whvs/stereo/disparity_method.h"

namespace whvs {

namespace {

std::string TypeName(int type) {
  return cv::typeToString(type);
}

// Floor/ceil to a multiple of 16 (also for negative values).
int FloorTo16(double x) { return int(std::floor(x / 16.0)) * 16; }
int CeilTo16(double x) { return int(std::ceil(x / 16.0)) * 16; }

// Linear-interpolated percentile (0..100) of sorted values.
double Percentile(const std::vector<double>& sorted, double p) {
  const double pos = p / 100.0 * double(sorted.size() - 1);
  const size_t i = size_t(std::floor(pos));
  if (i + 1 >= sorted.size()) return sorted.back();
  const double f = pos - double(i);
  return sorted[i] * (1 - f) + sorted[i + 1] * f;
}

// For each left feature, the nearest (Hamming) right feature among those on its row
// (|dv| <= row_tolerance, d > 0 unless negative disparities are allowed), kept when it is
// clearly better than the second nearest there (ratio test) and the left feature is also
// the nearest to it among the left features on its row (mutual).
std::vector<std::pair<int, int>> MatchAlongRows(const std::vector<cv::KeyPoint>& kl, const cv::Mat& dl,
                                                const std::vector<cv::KeyPoint>& kr, const cv::Mat& dr,
                                                const DisparityRangeOptions& o) {
  // Features sorted by row.
  auto by_row = [](const std::vector<cv::KeyPoint>& k) {
    std::vector<int> idx(k.size());
    for (size_t i = 0; i < k.size(); ++i) idx[i] = int(i);
    std::sort(idx.begin(), idx.end(), [&](int a, int b) { return k[size_t(a)].pt.y < k[size_t(b)].pt.y; });
    return idx;
  };
  const std::vector<int> rows_l = by_row(kl), rows_r = by_row(kr);
  struct Best {
    int first = -1;
    int d1 = 1 << 30, d2 = 1 << 30;
  };
  // Nearest of `others` (sorted by row) on the row of each of `k`; sign = +1 when k is the
  // left image (d = x_k - x_other), -1 when it is the right image.
  auto search = [&](const std::vector<cv::KeyPoint>& k, const cv::Mat& dk, const std::vector<cv::KeyPoint>& other,
                    const cv::Mat& dother, const std::vector<int>& other_rows, double sign) {
    std::vector<Best> best(k.size());
    for (size_t i = 0; i < k.size(); ++i) {
      const float y = k[i].pt.y;
      auto lo = std::lower_bound(other_rows.begin(), other_rows.end(), y - float(o.row_tolerance),
                                 [&](int j, float v) { return other[size_t(j)].pt.y < v; });
      const uchar* a = dk.ptr<uchar>(int(i));
      for (auto it = lo; it != other_rows.end() && other[size_t(*it)].pt.y <= y + float(o.row_tolerance); ++it) {
        const double disp = sign * double(k[i].pt.x - other[size_t(*it)].pt.x);
        if (!o.allow_negative && disp <= 0) continue;
        const int dist = int(cv::hal::normHamming(a, dother.ptr<uchar>(*it), dk.cols));
        Best& b = best[i];
        if (dist < b.d1) {
          b.d2 = b.d1;
          b.d1 = dist;
          b.first = *it;
        } else if (dist < b.d2) {
          b.d2 = dist;
        }
      }
    }
    return best;
  };
  const std::vector<Best> left_best = search(kl, dl, kr, dr, rows_r, +1.0);
  const std::vector<Best> right_best = search(kr, dr, kl, dl, rows_l, -1.0);
  std::vector<std::pair<int, int>> pairs;
  for (size_t i = 0; i < kl.size(); ++i) {
    const Best& b = left_best[i];
    // A single candidate on the row (d2 unset) cannot pass a ratio test: dropped.
    if (b.first < 0 || b.d2 == (1 << 30) || double(b.d1) >= o.ratio * double(b.d2)) continue;
    if (right_best[size_t(b.first)].first != int(i)) continue;
    pairs.emplace_back(int(i), b.first);
  }
  return pairs;
}

// Keeps the matches (u, v, d) whose disparity agrees with the median of their neighbours
// within `radius` px: |d - median| <= max(min_tolerance, tolerance * |median|). Isolated matches
// (fewer than 3 neighbours) are dropped. Disparity varies smoothly over a sea surface, a
// mismatch does not.
std::vector<cv::Point3f> ConsistentMatches(std::vector<cv::Point3f> m, double radius, double tolerance,
                                           double min_tolerance) {
  std::sort(m.begin(), m.end(), [](const cv::Point3f& a, const cv::Point3f& b) { return a.y < b.y; });
  std::vector<cv::Point3f> kept;
  std::vector<float> nd;
  const float r = float(radius), r2 = r * r;
  for (size_t i = 0; i < m.size(); ++i) {
    nd.clear();
    auto lo = std::lower_bound(m.begin(), m.end(), m[i].y - r, [](const cv::Point3f& a, float v) { return a.y < v; });
    for (auto it = lo; it != m.end() && it->y <= m[i].y + r; ++it) {
      const float du = it->x - m[i].x, dv = it->y - m[i].y;
      if (size_t(it - m.begin()) != i && du * du + dv * dv <= r2) nd.push_back(it->z);
    }
    if (nd.size() < 3) continue;
    std::nth_element(nd.begin(), nd.begin() + nd.size() / 2, nd.end());
    const double med = nd[nd.size() / 2];
    if (std::fabs(m[i].z - med) <= std::max(min_tolerance, tolerance * std::fabs(med))) kept.push_back(m[i]);
  }
  return kept;
}

}  // namespace

void BlockMatchingOptions::Check() const {
  WHVS_CHECK(block_size >= 1 && block_size <= 255 && block_size % 2 == 1,
             "disparity.block_size: must be odd and in [1, 255] px, got ", block_size);
  WHVS_CHECK(uniqueness_ratio >= 0 && uniqueness_ratio < 100,
             "disparity.uniqueness_ratio: must be in [0, 100) percent, got ", uniqueness_ratio);
  WHVS_CHECK(prefilter_cap >= 1 && prefilter_cap <= 255, "disparity.prefilter_cap: must be in [1, 255], got ",
             prefilter_cap);
  WHVS_CHECK(speckle_window >= 0, "disparity.speckle_window: must be >= 0 px (0 disables), got ", speckle_window);
  WHVS_CHECK(speckle_range >= 0, "disparity.speckle_range: must be >= 0 px, got ", speckle_range);
  WHVS_CHECK(speckle_window == 0 || speckle_range > 0,
             "disparity.speckle_range: must be > 0 px when speckle filtering is on (speckle_window = ",
             speckle_window, ")");
}

void SgbmOptions::Check(const BlockMatchingOptions& block) const {
  WHVS_CHECK(p1 >= 0, "disparity.p1: must be >= 0 (0 = 2 w^2), got ", p1);
  WHVS_CHECK(p2 >= 0, "disparity.p2: must be >= 0 (0 = 64 w^2), got ", p2);
  const int w2 = block.block_size * block.block_size;
  const int P1 = p1 > 0 ? p1 : 2 * w2, P2 = p2 > 0 ? p2 : 64 * w2;
  WHVS_CHECK(P2 > P1, "disparity.p2: must be > p1 (", P1, "), got ", P2);
}

void BmOptions::Check(const BlockMatchingOptions& block) const {
  WHVS_CHECK(block.block_size >= 5, "disparity.block_size: BM needs an odd block size in [5, 255] px, got ",
             block.block_size);
  WHVS_CHECK(block.prefilter_cap <= 63, "disparity.prefilter_cap: BM needs a value in [1, 63], got ",
             block.prefilter_cap);
  WHVS_CHECK(prefilter == "normalized" || prefilter == "xsobel",
             "disparity.bm_prefilter: must be normalized or xsobel, got '", prefilter, "'");
  WHVS_CHECK(texture_threshold >= 0, "disparity.bm_texture_threshold: must be >= 0, got ", texture_threshold);
  WHVS_CHECK(prefilter_size >= 5 && prefilter_size <= 255 && prefilter_size % 2 == 1,
             "disparity.bm_prefilter_size: must be odd and in [5, 255], got ", prefilter_size);
}

void WhvsNetOptions::Check() const {
  WHVS_CHECK(device == "cpu" || device == "cuda", "disparity.device: expected cpu or cuda, got '", device, "'");
  WHVS_CHECK(precision == "auto" || precision == "fp32" || precision == "bf16",
             "disparity.precision: expected auto, fp32 or bf16, got '", precision, "'");
  WHVS_CHECK(precision != "bf16" || device == "cpu", "disparity.precision: bf16 is for the cpu device only");
  WHVS_CHECK(parallel == "auto" || parallel == "strips" || parallel == "ops",
             "disparity.parallel: expected auto, strips or ops, got '",
             parallel, "'");
  WHVS_CHECK(strip_rows >= 64 && strip_overlap >= 0 && 2 * strip_overlap < strip_rows,
             "disparity.strip_rows/strip_overlap: need strip_rows >= 64 and 0 <= 2 x overlap < strip_rows, got ",
             strip_rows, ", ", strip_overlap);
  WHVS_CHECK(key_mask_margin >= 0 && key_mask_margin <= 256, "disparity.key_mask_margin: expected 0..256 px, got ",
             key_mask_margin);
  WHVS_CHECK(key_prior_radius >= 0 && key_prior_radius <= 256, "disparity.key_prior_radius: expected 0..256 px, got ",
             key_prior_radius);
}

void DisparityOptions::Check() const {
  const DisparityMethod& m = FindDisparityMethod(method);  // unknown: the methods of this build
  WHVS_CHECK(!clahe || (std::isfinite(clahe_clip) && clahe_clip > 0),
             "disparity.clahe_clip: must be > 0 when clahe is on, got ", clahe_clip);
  WHVS_CHECK(threads >= 0, "disparity.threads: must be >= 0 (0 = all cores), got ", threads);
  WHVS_CHECK(extrinsics.empty() || extrinsics.size() == 12, "disparity.extrinsics: expected 12 values, got ",
             extrinsics.size());
  if (num_disparities > 0) {
    WHVS_CHECK(num_disparities <= 4096, "disparity.num_disparities: at most 4096, got ", num_disparities);
    WHVS_CHECK(std::abs(min_disparity) <= 100000, "disparity.min_disparity: out of range, got ", min_disparity);
  }
  m.check(*this);
}

int RoundedNumDisparities(int num_disparities) { return std::max(16, CeilTo16(num_disparities)); }

void CheckStereoPair(const cv::Mat& left, const cv::Mat& right, const std::string& who) {
  WHVS_CHECK(!left.empty(), who, ": the left image is empty");
  WHVS_CHECK(!right.empty(), who, ": the right image is empty");
  WHVS_CHECK(left.type() == CV_8UC1, who, ": the left image must be 8-bit grayscale (CV_8UC1), got ",
             TypeName(left.type()));
  WHVS_CHECK(right.type() == CV_8UC1, who, ": the right image must be 8-bit grayscale (CV_8UC1), got ",
             TypeName(right.type()));
  WHVS_CHECK(left.size() == right.size(), who, ": the images differ in size: left ", left.cols, "x", left.rows,
             ", right ", right.cols, "x", right.rows, " (a rectified pair has one size)");
}

std::vector<std::string> DisparityEstimator::Methods() { return DisparityMethodNames(); }

std::unique_ptr<DisparityEstimator> DisparityEstimator::Create(const DisparityOptions& options) {
  options.Check();
  WHVS_CHECK(options.num_disparities > 0,
             "disparity.num_disparities: the search range is not set (got ", options.num_disparities,
             "); set min_disparity/num_disparities from the geometry or with EstimateDisparityRange");
  return FindDisparityMethod(options.method).create(options);
}

void DisparityRangeOptions::Check() const {
  WHVS_CHECK(detector == "orb" || detector == "akaze", "disparity range: detector must be orb or akaze, got '",
             detector, "'");
  WHVS_CHECK(max_features >= 100, "disparity range: max_features must be >= 100, got ", max_features);
  WHVS_CHECK(ratio > 0 && ratio <= 1, "disparity range: ratio must be in (0, 1], got ", ratio);
  WHVS_CHECK(row_tolerance >= 0, "disparity range: row_tolerance must be >= 0 px, got ", row_tolerance);
  WHVS_CHECK(low_percentile >= 0 && low_percentile < high_percentile && high_percentile <= 100,
             "disparity range: percentiles must satisfy 0 <= low < high <= 100, got ", low_percentile, ", ",
             high_percentile);
  WHVS_CHECK(std::isfinite(margin) && margin >= 0, "disparity range: margin must be >= 0, got ", margin);
  WHVS_CHECK(working_width == 0 || working_width >= 64,
             "disparity range: working_width must be 0 (off) or >= 64 px, got ", working_width);
  WHVS_CHECK(grid >= 1 && grid <= 64, "disparity range: grid must be in [1, 64], got ", grid);
  WHVS_CHECK(consistency >= 0, "disparity range: consistency must be >= 0 (0 disables), got ", consistency);
  WHVS_CHECK(neighbour_radius > 0 && neighbour_radius <= 1,
             "disparity range: neighbour_radius must be in (0, 1], got ", neighbour_radius);
  WHVS_CHECK(min_matches >= 2, "disparity range: min_matches must be >= 2, got ", min_matches);
}

DisparityRange EstimateDisparityRange(const cv::Mat& left, const cv::Mat& right, double margin) {
  DisparityRangeOptions options;
  options.margin = margin;
  return EstimateDisparityRange(left, right, options);
}

DisparityRange EstimateDisparityRange(const cv::Mat& left, const cv::Mat& right,
                                      const DisparityRangeOptions& options) {
  options.Check();
  CheckStereoPair(left, right, "disparity range");
  WHVS_CHECK(options.region.area() == 0 || (options.region & cv::Rect(0, 0, left.cols, left.rows)) == options.region,
             "disparity range: the region (", options.region.x, ", ", options.region.y, ", ", options.region.width,
             "x", options.region.height, ") lies outside the ", left.cols, "x", left.rows, " image");

  cv::Mat image[2] = {left, right};
  // Working resolution: coordinates and disparities there are `scale` times the input's.
  double scale = 1.0;
  if (options.working_width > 0 && left.cols > options.working_width) {
    scale = double(options.working_width) / double(left.cols);
    const cv::Size size(options.working_width, std::max(1, int(std::lround(left.rows * scale))));
    for (cv::Mat& im : image) {
      cv::Mat small;
      cv::resize(im, small, size, 0, 0, cv::INTER_AREA);
      im = small;
    }
  }
  if (options.equalize) {
    const cv::Ptr<cv::CLAHE> clahe = cv::createCLAHE(2.0, cv::Size(8, 8));
    for (cv::Mat& im : image) {
      cv::Mat eq;
      clahe->apply(im, eq);
      im = eq;
    }
  }
  cv::Ptr<cv::Feature2D> detector;
  if (options.detector == "orb") {
    // Many candidates at a low FAST threshold, thinned by the grid below.
    detector = cv::ORB::create(4 * options.max_features, 1.2f, 8, 31, 0, 2, cv::ORB::HARRIS_SCORE, 31, 5);
  } else {
    detector = cv::AKAZE::create(cv::AKAZE::DESCRIPTOR_MLDB, 0, 3, 0.0002f);
  }
  std::vector<cv::KeyPoint> kp[2];
  cv::Mat desc[2];
  const int cells = options.grid * options.grid;
  const size_t per_cell = size_t(std::max(1, options.max_features / cells));
  for (int i = 0; i < 2; ++i) {
    std::vector<cv::KeyPoint> all;
    detector->detect(image[i], all);
    std::vector<std::vector<cv::KeyPoint>> bucket(static_cast<size_t>(cells));
    for (const cv::KeyPoint& k : all) {
      const int cx = std::clamp(int(k.pt.x * options.grid / image[i].cols), 0, options.grid - 1);
      const int cy = std::clamp(int(k.pt.y * options.grid / image[i].rows), 0, options.grid - 1);
      bucket[size_t(cy * options.grid + cx)].push_back(k);
    }
    for (auto& b : bucket) {
      cv::KeyPointsFilter::retainBest(b, int(per_cell));
      kp[i].insert(kp[i].end(), b.begin(), b.end());
    }
    if (!kp[i].empty()) detector->compute(image[i], kp[i], desc[i]);
  }
  WHVS_CHECK(kp[0].size() >= 2 && kp[1].size() >= 2, "disparity range: too few features (", kp[0].size(), " left, ",
             kp[1].size(), " right) to estimate the search range; is the pair textured and rectified?");

  // (left index, right index) pairs that pass the ratio test and lie on the same row.
  std::vector<std::pair<int, int>> pairs;
  if (options.row_search) {
    pairs = MatchAlongRows(kp[0], desc[0], kp[1], desc[1], options);
  } else {
    cv::BFMatcher matcher(cv::NORM_HAMMING);
    std::vector<std::vector<cv::DMatch>> knn;
    matcher.knnMatch(desc[0], desc[1], knn, 2);
    for (const auto& m : knn)
      if (m.size() == 2 && m[0].distance < options.ratio * m[1].distance) pairs.emplace_back(m[0].queryIdx, m[0].trainIdx);
  }

  DisparityRange r;
  for (const auto& [il, ir] : pairs) {
    const cv::Point2f& pl = kp[0][size_t(il)].pt;
    const cv::Point2f& pr = kp[1][size_t(ir)].pt;
    if (std::fabs(pl.y - pr.y) > options.row_tolerance) continue;
    const double disp = pl.x - pr.x;
    if (!options.allow_negative && disp <= 0) continue;
    // Back to input pixels (the centre of working pixel x is at (x + 0.5) / scale - 0.5).
    const cv::Point3f m(float((pl.x + 0.5) / scale - 0.5), float((pl.y + 0.5) / scale - 0.5), float(disp / scale));
    if (options.region.area() > 0 && !options.region.contains(cv::Point(int(m.x), int(m.y)))) continue;
    r.sparse.push_back(m);
  }
  const size_t row_consistent = r.sparse.size();
  if (options.consistency > 0)
    r.sparse = ConsistentMatches(std::move(r.sparse), options.neighbour_radius * std::max(left.cols, left.rows),
                                 options.consistency, 2.0 / scale);
  std::vector<double> d;
  d.reserve(r.sparse.size());
  for (const cv::Point3f& m : r.sparse) d.push_back(m.z);
  WHVS_CHECK(int(d.size()) >= options.min_matches, "disparity range: only ", d.size(), " consistent of ",
             row_consistent, " row-consistent feature matches (", kp[0].size(), " and ", kp[1].size(),
             " features), need ",
             options.min_matches, "; is the pair rectified (left image first) and textured? Set the range by hand.");
  std::sort(d.begin(), d.end());

  r.matches = int(d.size());
  r.low = Percentile(d, options.low_percentile);
  r.high = Percentile(d, options.high_percentile);
  const double span = r.high - r.low;
  double lo = r.low - options.margin * span, hi = r.high + options.margin * span;
  if (!options.allow_negative || r.low >= 0) lo = std::max(lo, 0.0);
  r.min_disparity = FloorTo16(lo);
  // OpenCV searches [min, min + num - 1]; +1 so that `hi` itself is inside.
  r.num_disparities = RoundedNumDisparities(CeilTo16(hi + 1) - r.min_disparity);
  WHVS_LOG_DEBUG("disparity range: ", r.matches, " matches, p", options.low_percentile, " = ", r.low, " px, p",
                 options.high_percentile, " = ", r.high, " px -> [", r.min_disparity, ", ",
                 r.min_disparity + r.num_disparities, ")");
  return r;
}

}  // namespace whvs
