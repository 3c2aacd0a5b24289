// Tests of the disparity estimators (SGBM, BM), their factory, registry and options, and the search
// range from sparse matches, against the exact ground truth of the synthetic renderer.
//
// Measured on the A1 sea at half resolution (1228x1029, t = 1 s; 2-core VM, OpenCV 4.6), the
// numbers the bounds below are set from (printed by the tests on every run):
//   range (ORB, whole image)  [16, 208) px, 2093 matches, ~0.2-0.5 s; GT of the region
//                             75.1..167.5 px, all inside; sparse-match median error 1.4 px
//   SGBM 5-path   EPE 1.05 px, far-field 0.71 px, bias -0.58 px, coverage 0.982, ~0.3-0.8 s
//   SGBM 8-path   EPE 0.84 px, bias -0.05 px, coverage 0.959, ~1.8-3.5 s
//   SGBM + CLAHE  EPE 1.56 px, coverage 0.952
//   BM            EPE 15.6 px (gross mismatches), median |error| 0.79 px, coverage 0.904
// The 5-path SGBM is biased low on this slanted surface: its vertical path comes only from
// the rows above, where the sea is farther (smaller d), so the smoothness term drags d down
// (-0.3 px at the top of the region, -1.2 px at the bottom); the 8-path mode is unbiased.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <set>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "whvs/core/error.h"
#include "whvs/stereo/bm_estimator.h"
#include "whvs/stereo/disparity_estimator.h"
#include "whvs/stereo/disparity_method.h"
#include "whvs/stereo/sgbm_estimator.h"
#include "whvs/stereo/test_pairs.h"
#include "whvs/synth/test_scenes.h"

namespace whvs {
namespace {

using testing::SyntheticPair;

// Bounds: the measured values above with ~30 % margin (EPE) or about twice the measured
// miss (coverage), so that small changes of OpenCV or the renderer do not trip them while a
// real regression (a wrong sign, a lost sub-pixel step, a shifted range) does.
constexpr double kSgbmEpe = 1.35;        // px (measured 1.05)
constexpr double kSgbmCoverage = 0.96;   // (measured 0.982)
constexpr double kSgbm8Epe = 1.1;        // px (measured 0.84)
constexpr double kSgbm8Bias = 0.2;       // |mean d - d_gt|, px (measured 0.05)
constexpr double kSgbm8Coverage = 0.92;  // (measured 0.959)
constexpr double kClaheEpe = 2.0;        // px (measured 1.56)
constexpr double kClaheCoverage = 0.9;   // (measured 0.952)
// BM has no smoothness term: on the soft sea texture a fifth of its pixels are gross
// mismatches anywhere in the range, so only sanity is asserted: mostly right (median) and
// mostly covered, mean error bounded.
constexpr double kBmMedian = 1.0;        // px, median |d - d_gt| (measured 0.79)
constexpr double kBmEpe = 20.0;          // px (measured 15.6)
constexpr double kBmCoverage = 0.8;      // (measured 0.904)
// Sparse matches of the range estimate against the ground truth.
constexpr double kSparseMedian = 2.0;    // px, median |d - d_gt| (measured 1.41)
constexpr double kSparseGross = 0.05;    // fraction with |d - d_gt| > 10 px (measured 0.016)

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The A1 sea at half resolution, frame 4 at t = 1.0 s (rendered once for all tests).
const SyntheticPair& HalfResA1() {
  static const SyntheticPair pair = [] {
    const auto t0 = std::chrono::steady_clock::now();
    SyntheticPair p = testing::RenderSyntheticPair(testing::ScaledScene("A1", 0.5), 1.0, 4);
    std::printf("[ stereo   ] rendered A1 at half resolution (%dx%d) in %.1f s\n", p.left.cols, p.left.rows,
                Seconds(t0));
    return p;
  }();
  return pair;
}

// Finite ground-truth disparities of the region, sorted.
std::vector<float> RegionGroundTruth(const SyntheticPair& p) {
  std::vector<float> d;
  for (int v = p.region.y; v < p.region.y + p.region.height; ++v)
    for (int u = p.region.x; u < p.region.x + p.region.width; ++u) {
      const float g = p.gt.at<float>(v, u);
      if (std::isfinite(g)) d.push_back(g);
    }
  std::sort(d.begin(), d.end());
  return d;
}

// Fraction of `gt` inside the search range of `r` ([min, min + num - 1], what OpenCV searches).
double FractionInside(const std::vector<float>& gt, const DisparityRange& r) {
  long inside = 0;
  for (float g : gt) inside += (g >= r.min_disparity && g <= r.min_disparity + r.num_disparities - 1);
  return double(inside) / double(gt.size());
}

// DESIGN.md's disparity metrics over the GT-valid pixels of a region (the eval module has the
// reference implementation; this local copy keeps the stereo test independent of it).
struct Errors {
  double epe = 0, far_epe = 0, bias = 0, bad1 = 0, median = 0, coverage = 0;
};

Errors Compare(const cv::Mat& d, const SyntheticPair& p) {
  struct Px {
    float gt, err;  // err NaN where d has no value
  };
  std::vector<Px> px;
  std::vector<float> abs_err;
  double sum_abs = 0, sum = 0;
  long bad1 = 0;
  for (int v = p.region.y; v < p.region.y + p.region.height; ++v)
    for (int u = p.region.x; u < p.region.x + p.region.width; ++u) {
      const float g = p.gt.at<float>(v, u), x = d.at<float>(v, u);
      if (!std::isfinite(g)) continue;
      px.push_back({g, x - g});
      if (!std::isfinite(x)) continue;
      abs_err.push_back(std::fabs(x - g));
      sum_abs += std::fabs(x - g);
      sum += x - g;
      bad1 += std::fabs(x - g) > 1;
    }
  Errors e;
  const double n = double(abs_err.size());
  e.coverage = n / double(px.size());
  e.epe = sum_abs / n;
  e.bias = sum / n;
  e.bad1 = 100.0 * double(bad1) / n;
  std::nth_element(abs_err.begin(), abs_err.begin() + abs_err.size() / 2, abs_err.end());
  e.median = abs_err[abs_err.size() / 2];
  // Far field: the third of the GT-valid pixels with the smallest d_gt.
  const size_t third = (px.size() + 2) / 3;
  std::nth_element(px.begin(), px.begin() + (third - 1), px.end(), [](const Px& a, const Px& b) { return a.gt < b.gt; });
  double s = 0;
  long m = 0;
  for (size_t i = 0; i < third; ++i)
    if (std::isfinite(px[i].err)) {
      s += std::fabs(px[i].err);
      ++m;
    }
  e.far_epe = s / double(m);
  return e;
}

void Print(const char* what, const Errors& e, double seconds) {
  std::printf("[ stereo   ] %-11s EPE %.3f px, far-field %.3f px, median %.3f px, bias %+.3f px, bad1 %.1f %%, "
              "coverage %.4f, %.2f s\n",
              what, e.epe, e.far_epe, e.median, e.bias, e.bad1, e.coverage, seconds);
}

DisparityOptions OptionsFor(const std::string& method, const DisparityRange& range) {
  DisparityOptions o;
  o.method = method;
  o.min_disparity = range.min_disparity;
  o.num_disparities = range.num_disparities;
  return o;
}

// Runs `f`, expecting a whvs::Error whose message contains `needle`.
template <class F>
void ExpectError(F f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no whvs::Error thrown (expected one mentioning '" << needle << "')";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << "message: " << e.what();
  }
}

TEST(DisparityRange, ContainsTheGroundTruthOfTheRegion) {
  const SyntheticPair& p = HalfResA1();
  const std::vector<float> gt = RegionGroundTruth(p);
  ASSERT_GT(gt.size(), 0.9 * p.region.area());
  const double gt_span = gt.back() - gt.front();

  const auto t0 = std::chrono::steady_clock::now();
  const DisparityRange r = EstimateDisparityRange(p.left, p.right);
  const double seconds = Seconds(t0);
  const double inside = FractionInside(gt, r);
  std::printf("[ stereo   ] ORB range [%d, %d) from %d matches (p1 %.1f, p99 %.1f px) in %.2f s; GT of the region "
              "%.1f..%.1f px (p1 %.1f, p99 %.1f), %.4f inside\n",
              r.min_disparity, r.min_disparity + r.num_disparities, r.matches, r.low, r.high, seconds, gt.front(),
              gt.back(), gt[gt.size() / 100], gt[gt.size() * 99 / 100], inside);
  EXPECT_EQ(r.min_disparity % 16, 0);
  EXPECT_EQ(r.num_disparities % 16, 0);
  EXPECT_GE(r.min_disparity, 0);
  EXPECT_GE(r.matches, 500);  // measured 2093: features reach every band of the image
  EXPECT_EQ(size_t(r.matches), r.sparse.size());
  EXPECT_GE(inside, 0.99);
  // Not uselessly wide: the whole image spans about twice the region's disparities (the
  // near field below it, the far field above), plus 2 x 25 % margin and rounding to 16.
  EXPECT_LE(r.num_disparities, 2.5 * gt_span + 32) << "GT span of the region " << gt_span << " px";
  // The sparse matches are right where they are (mismatches were filtered): at the
  // precision of ORB's keypoints (pyramid levels up to 1.2^7 = 3.6 px per pixel), with few
  // gross errors left for the 1..99th percentiles to trim.
  std::vector<float> err;
  for (const cv::Point3f& m : r.sparse) {
    const float g = p.gt.at<float>(int(std::lround(m.y)), int(std::lround(m.x)));
    if (std::isfinite(g)) err.push_back(std::fabs(m.z - g));
  }
  ASSERT_GT(err.size(), 0.5 * r.sparse.size());
  std::sort(err.begin(), err.end());
  const double gross = double(err.end() - std::upper_bound(err.begin(), err.end(), 10.0f)) / double(err.size());
  std::printf("[ stereo   ] sparse matches vs GT: median |error| %.2f px, 90th percentile %.2f px, %.2f %% > 10 px\n",
              err[err.size() / 2], err[err.size() * 9 / 10], 100 * gross);
  EXPECT_LT(err[err.size() / 2], kSparseMedian);
  EXPECT_LT(gross, kSparseGross);

  // Restricted to the region: still contains its ground truth, and no wider.
  DisparityRangeOptions ro;
  ro.region = p.region;
  const DisparityRange rr = EstimateDisparityRange(p.left, p.right, ro);
  std::printf("[ stereo   ] ORB range of the region [%d, %d) from %d matches, %.4f inside\n", rr.min_disparity,
              rr.min_disparity + rr.num_disparities, rr.matches, FractionInside(gt, rr));
  EXPECT_GE(FractionInside(gt, rr), 0.99);
  EXPECT_LE(rr.num_disparities, r.num_disparities);

  // AKAZE gives a range too (slower).
  ro = DisparityRangeOptions();
  ro.detector = "akaze";
  const auto t1 = std::chrono::steady_clock::now();
  const DisparityRange ra = EstimateDisparityRange(p.left, p.right, ro);
  std::printf("[ stereo   ] AKAZE range [%d, %d) from %d matches in %.2f s, %.4f inside\n", ra.min_disparity,
              ra.min_disparity + ra.num_disparities, ra.matches, Seconds(t1), FractionInside(gt, ra));
  EXPECT_GE(FractionInside(gt, ra), 0.99);
}

// Images wider than working_width are matched downsampled: the half-resolution pair
// upsampled 2x must give (about) twice the range, in input pixels.
TEST(DisparityRange, ScalesBackFromTheWorkingResolution) {
  const SyntheticPair& p = HalfResA1();
  cv::Mat left2, right2;
  cv::resize(p.left, left2, cv::Size(), 2, 2, cv::INTER_LINEAR);
  cv::resize(p.right, right2, cv::Size(), 2, 2, cv::INTER_LINEAR);
  const DisparityRange r2 = EstimateDisparityRange(left2, right2);
  std::vector<float> gt2 = RegionGroundTruth(p);
  for (float& g : gt2) g *= 2;  // upsampling by 2 about pixel centres: u2 = 2 u + 0.5, d2 = 2 d
  std::printf("[ stereo   ] 2x upsampled pair: range [%d, %d) from %d matches, %.4f of 2 x GT inside\n",
              r2.min_disparity, r2.min_disparity + r2.num_disparities, r2.matches, FractionInside(gt2, r2));
  EXPECT_GE(FractionInside(gt2, r2), 0.99);
  EXPECT_LE(r2.num_disparities, 2.5 * (gt2.back() - gt2.front()) + 64);  // the bound above, doubled
  // The sparse matches are in input pixels: inside the 2x image, with 2x disparities.
  for (const cv::Point3f& m : r2.sparse) {
    ASSERT_GE(m.x, -0.5f);
    ASSERT_LT(m.x, left2.cols);
    ASSERT_LT(m.y, left2.rows);
  }
  const cv::Point3f& m = r2.sparse[r2.sparse.size() / 2];
  const float g = p.gt.at<float>(int(std::lround((m.y - 0.5) / 2)), int(std::lround((m.x - 0.5) / 2)));
  if (std::isfinite(g)) EXPECT_NEAR(m.z, 2 * g, 12.0);  // a few working px of ORB precision
}

TEST(Sgbm, MatchesTheGroundTruthOfTheSyntheticSea) {
  const SyntheticPair& p = HalfResA1();
  const DisparityRange r = EstimateDisparityRange(p.left, p.right);
  auto sgbm = DisparityEstimator::Create(OptionsFor("sgbm", r));
  EXPECT_EQ(sgbm->name(), "sgbm");
  const auto t0 = std::chrono::steady_clock::now();
  const cv::Mat d = sgbm->Compute(p.left, p.right);
  const double seconds = Seconds(t0);
  ASSERT_EQ(d.type(), CV_32FC1);
  ASSERT_EQ(d.size(), p.left.size());
  const Errors e = Compare(d, p);
  Print("SGBM", e, seconds);
  EXPECT_LT(e.epe, kSgbmEpe);
  EXPECT_GT(e.coverage, kSgbmCoverage);
  // Values only inside the search range; invalid pixels are NaN, not OpenCV's marker.
  double lo, hi;
  cv::minMaxIdx(d, &lo, &hi, nullptr, nullptr, d == d);
  EXPECT_GE(lo, r.min_disparity);
  EXPECT_LE(hi, r.min_disparity + r.num_disparities);
  EXPECT_EQ(cv::countNonZero(d == float(r.min_disparity - 1)), 0);

  // 8-path dynamic programming: better and unbiased (see the top of the file).
  DisparityOptions o = OptionsFor("sgbm", r);
  o.sgbm.full_dp = true;
  const auto t1 = std::chrono::steady_clock::now();
  const Errors eh = Compare(DisparityEstimator::Create(o)->Compute(p.left, p.right), p);
  Print("SGBM 8-path", eh, Seconds(t1));
  EXPECT_LT(eh.epe, kSgbm8Epe);
  EXPECT_LT(eh.epe, e.epe);
  EXPECT_LT(std::fabs(eh.bias), kSgbm8Bias);
  EXPECT_GT(eh.coverage, kSgbm8Coverage);

  // CLAHE: runs, stays sane (it amplifies the sensor noise of the soft near field).
  o.sgbm.full_dp = false;
  o.clahe = true;
  const auto t2 = std::chrono::steady_clock::now();
  const Errors ec = Compare(DisparityEstimator::Create(o)->Compute(p.left, p.right), p);
  Print("SGBM CLAHE", ec, Seconds(t2));
  EXPECT_LT(ec.epe, kClaheEpe);
  EXPECT_GT(ec.coverage, kClaheCoverage);

  // Thread count: the same result with one thread.
  o.clahe = false;
  o.threads = 1;
  const auto t3 = std::chrono::steady_clock::now();
  const cv::Mat d1 = DisparityEstimator::Create(o)->Compute(p.left, p.right);
  std::printf("[ stereo   ] SGBM, 1 thread: %.2f s\n", Seconds(t3));
  EXPECT_EQ(cv::countNonZero((d1 != d) & (d == d)), 0);
}

TEST(Bm, IsASaneBaselineOnTheSyntheticSea) {
  const SyntheticPair& p = HalfResA1();
  const DisparityRange r = EstimateDisparityRange(p.left, p.right);
  auto bm = DisparityEstimator::Create(OptionsFor("bm", r));
  EXPECT_EQ(bm->name(), "bm");
  const auto t0 = std::chrono::steady_clock::now();
  const cv::Mat d = bm->Compute(p.left, p.right);
  const double seconds = Seconds(t0);
  const Errors e = Compare(d, p);
  Print("BM", e, seconds);
  EXPECT_LT(e.median, kBmMedian);
  EXPECT_LT(e.epe, kBmEpe);
  EXPECT_GT(e.coverage, kBmCoverage);
}

// A random texture and its copy shifted by exactly 7 px: d = 7 over the interior.
TEST(Estimators, RecoverAConstantShift) {
  cv::RNG rng(42);
  cv::Mat noise(240, 360, CV_32F), left, right;
  rng.fill(noise, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 1.0);
  cv::normalize(noise, noise, 10, 245, cv::NORM_MINMAX);
  noise.convertTo(left, CV_8U);
  // right(u) = left(u + 7)  =>  left(u) = right(u - 7): d = u_left - u_right = 7.
  right = cv::Mat::zeros(left.size(), CV_8U);
  left(cv::Rect(7, 0, left.cols - 7, left.rows)).copyTo(right(cv::Rect(0, 0, left.cols - 7, left.rows)));
  for (const std::string method : {"sgbm", "bm"}) {
    DisparityOptions o;
    o.method = method;
    o.min_disparity = 0;
    o.num_disparities = 32;
    const cv::Mat d = DisparityEstimator::Create(o)->Compute(left, right);
    // Interior: right of the band where the full range cannot be searched, inside the
    // window borders.
    const int m = o.block.block_size;
    long n = 0, valid = 0, within = 0;
    double max_err = 0;
    for (int v = m; v < d.rows - m; ++v)
      for (int u = o.num_disparities + m; u < d.cols - m; ++u) {
        ++n;
        const float x = d.at<float>(v, u);
        if (!std::isfinite(x)) continue;
        ++valid;
        within += std::fabs(x - 7.0) <= 0.1;
        max_err = std::max(max_err, std::fabs(x - 7.0));
      }
    std::printf("[ stereo   ] %s constant shift: %.4f valid, %.4f within 0.1 px, max |d - 7| = %.4f px\n",
                method.c_str(), double(valid) / n, double(within) / n, max_err);
    // The cost is exactly 0 at d = 7 and the texture is unique: every interior pixel is valid.
    EXPECT_EQ(valid, n) << method;
    if (method == "sgbm") {
      // SGBM's parabolic sub-pixel fit is symmetric about an exact integer match.
      EXPECT_LE(max_err, 0.1) << method;
    } else {
      // BM's equiangular fit moves with the asymmetry of the neighbouring costs and rounds
      // 1/16 px up (OpenCV adds 15/16 before the shift): almost all within 0.1 px, none more
      // than two fixed-point steps (0.125 px) away.
      EXPECT_GE(double(within) / n, 0.99) << method;
      EXPECT_LE(max_err, 0.125 + 1e-6) << method;
    }
  }
}

TEST(Estimators, RejectBadInput) {
  DisparityOptions o;
  o.num_disparities = 32;
  auto sgbm = DisparityEstimator::Create(o);
  o.method = "bm";
  auto bm = DisparityEstimator::Create(o);
  const cv::Mat a(64, 96, CV_8U, cv::Scalar(100)), b(64, 80, CV_8U, cv::Scalar(100));
  for (DisparityEstimator* e : {sgbm.get(), bm.get()}) {
    ExpectError([&] { e->Compute(a, b); }, "differ in size");
    ExpectError([&] { e->Compute(cv::Mat(), a); }, "left image is empty");
    ExpectError([&] { e->Compute(a, cv::Mat()); }, "right image is empty");
    ExpectError([&] { e->Compute(cv::Mat(64, 96, CV_16U), a); }, "CV_8UC1");
    ExpectError([&] { e->Compute(a, cv::Mat(64, 96, CV_8UC3)); }, "8-bit grayscale");
    ExpectError([&] { e->Compute(cv::Mat(64, 96, CV_32F), cv::Mat(64, 96, CV_32F)); }, "CV_32F");
  }
  // Options.
  DisparityOptions u;
  u.num_disparities = 32;
  u.method = "magic";
  ExpectError([&] { DisparityEstimator::Create(u); }, "known methods: sgbm, bm");
  DisparityOptions unset;  // num_disparities = 0
  ExpectError([&] { DisparityEstimator::Create(unset); }, "disparity.num_disparities");
  ExpectError([&] { SgbmEstimator x(unset); }, "not set");
  DisparityOptions even;
  even.num_disparities = 32;
  even.block.block_size = 12;
  ExpectError([&] { DisparityEstimator::Create(even); }, "disparity.block_size");
  even.method = "bm";
  ExpectError([&] { DisparityEstimator::Create(even); }, "odd");
  DisparityOptions small_bm;
  small_bm.method = "bm";
  small_bm.num_disparities = 32;
  small_bm.block.block_size = 3;
  ExpectError([&] { DisparityEstimator::Create(small_bm); }, "[5, 255]");
  small_bm.block.block_size = 13;
  small_bm.block.prefilter_cap = 64;
  ExpectError([&] { DisparityEstimator::Create(small_bm); }, "disparity.prefilter_cap");
  small_bm.block.prefilter_cap = 60;  // WASS's default is fine for BM too
  EXPECT_NO_THROW(DisparityEstimator::Create(small_bm));
  DisparityOptions pen;
  pen.num_disparities = 32;
  pen.sgbm.p1 = 100;
  pen.sgbm.p2 = 50;
  ExpectError([&] { DisparityEstimator::Create(pen); }, "disparity.p2");
  DisparityOptions neg;
  neg.num_disparities = 32;
  neg.block.uniqueness_ratio = -1;
  ExpectError([&] { neg.Check(); }, "disparity.uniqueness_ratio");
  neg.block.uniqueness_ratio = 1;
  neg.threads = -2;
  ExpectError([&] { neg.Check(); }, "disparity.threads");
  // An unset range passes Check() (the pipeline fills it in later), only Create rejects it.
  EXPECT_NO_THROW(DisparityOptions().Check());

  // The range estimate: bad pairs and textureless images.
  ExpectError([&] { EstimateDisparityRange(a, b); }, "differ in size");
  ExpectError([&] { EstimateDisparityRange(a, a); }, "disparity range");
}

TEST(Estimators, FactoryAndRounding) {
#ifdef WHVS_HAVE_MODEL
  EXPECT_EQ(DisparityEstimator::Methods(), (std::vector<std::string>{"sgbm", "bm", "whvs"}));
#else
  EXPECT_EQ(DisparityEstimator::Methods(), (std::vector<std::string>{"sgbm", "bm"}));
#endif
  DisparityOptions o;
  o.num_disparities = 40;
  SgbmEstimator s(o);
  EXPECT_EQ(s.options().num_disparities, 48);
  EXPECT_EQ(s.options().sgbm.p1, 2 * 13 * 13);   // WASS defaults when p1 = p2 = 0
  EXPECT_EQ(s.options().sgbm.p2, 64 * 13 * 13);
  EXPECT_EQ(RoundedNumDisparities(1), 16);
  EXPECT_EQ(RoundedNumDisparities(16), 16);
  EXPECT_EQ(RoundedNumDisparities(17), 32);
}

// The registry: this build's methods, how each is searched, its options' tables (every key
// once in the union, in the group of the methods that use it), and a method's options only
// checked when it is the chosen one.
TEST(Estimators, MethodRegistry) {
  const std::vector<std::string> names = DisparityMethodNames();
  EXPECT_EQ(names, DisparityEstimator::Methods());
  ASSERT_GE(names.size(), 2u);
  EXPECT_EQ(names[0], "sgbm");
  EXPECT_EQ(names[1], "bm");
  EXPECT_EQ(FindDisparityMethod("sgbm").search, DisparitySearch::kDense);
  EXPECT_EQ(FindDisparityMethod("bm").search, DisparitySearch::kDense);
  ExpectError([] { FindDisparityMethod("magic"); }, "known methods: sgbm, bm");
  for (const std::string& n : {"sgbm", "bm"})
    EXPECT_EQ(FindDisparityMethod(n).run_identity(DisparityOptions()), nlohmann::json::object()) << n;
  // sgbm and bm share the block options; the SGBM penalties and the BM prefilter are their own.
  EXPECT_EQ(DisparityMethodsUsing("block_size"), (std::vector<std::string>{"sgbm", "bm"}));
  EXPECT_EQ(DisparityMethodsUsing("p1"), (std::vector<std::string>{"sgbm"}));
  EXPECT_EQ(DisparityMethodsUsing("bm_prefilter"), (std::vector<std::string>{"bm"}));
  EXPECT_TRUE(DisparityMethodsUsing("method").empty());
  const OptionTable<DisparityOptions>& all = DisparityOptionTable();
  std::set<std::string> keys;
  for (const auto& o : all.options()) EXPECT_TRUE(keys.insert(o.info.key).second) << o.info.key;
  for (const std::string& n : names)
    for (const auto& o : FindDisparityMethod(n).options.options()) EXPECT_TRUE(keys.count(o.info.key)) << o.info.key;
  for (const auto& o : DisparityCommonOptionTable().options()) {
    EXPECT_TRUE(keys.count(o.info.key)) << o.info.key;
    EXPECT_EQ(all.Find(o.info.key)->info.group, "") << o.info.key;
  }
  EXPECT_EQ(all.Find("block_size")->info.group, "SGBM/BM (--method sgbm or bm)");
  EXPECT_EQ(all.Find("p1")->info.group, "SGBM (--method sgbm)");
  // A table writes the field it names.
  DisparityOptions d;
  *std::get<int*>(all.Find("bm_prefilter_size")->ref(d)) = 11;
  *std::get<int*>(all.Find("disp12_max_diff")->ref(d)) = 2;
  EXPECT_EQ(d.bm.prefilter_size, 11);
  EXPECT_EQ(d.block.disp12_max_diff, 2);
  // Only the chosen method's options are checked.
  DisparityOptions o;
  o.bm.prefilter = "none";
  EXPECT_NO_THROW(o.Check());
  o.method = "bm";
  ExpectError([&] { o.Check(); }, "disparity.bm_prefilter");
  o.bm.prefilter = "xsobel";
  o.whvs.device = "tpu";
  EXPECT_NO_THROW(o.Check());
}

// Timing at the full 2456x2058 resolution (rendering takes a while on 2 cores); run with
//   stereo_test --gtest_also_run_disabled_tests --gtest_filter='*FullResolution*'
TEST(Sgbm, DISABLED_FullResolution) {
  const auto t0 = std::chrono::steady_clock::now();
  const SyntheticPair p = testing::RenderSyntheticPair(testing::ScaledScene("A1", 1.0), 1.0, 4);
  std::printf("[ stereo   ] rendered A1 at full resolution (%dx%d) in %.1f s\n", p.left.cols, p.left.rows,
              Seconds(t0));
  const auto t1 = std::chrono::steady_clock::now();
  const DisparityRange r = EstimateDisparityRange(p.left, p.right);
  std::printf("[ stereo   ] range [%d, %d) from %d matches in %.2f s, %.4f of the region's GT inside\n",
              r.min_disparity, r.min_disparity + r.num_disparities, r.matches, Seconds(t1),
              FractionInside(RegionGroundTruth(p), r));
  for (const std::string method : {"sgbm", "bm"}) {
    auto e = DisparityEstimator::Create(OptionsFor(method, r));
    e->Compute(p.left, p.right);  // warm up (first-touch of OpenCV's buffers)
    const auto t2 = std::chrono::steady_clock::now();
    const cv::Mat d = e->Compute(p.left, p.right);
    Print(method.c_str(), Compare(d, p), Seconds(t2));
  }
}

}  // namespace
}  // namespace whvs
