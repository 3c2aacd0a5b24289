// Tests of the plane prior (search about the sea plane's disparity) and of focus matching,
// on textures with a known disparity field.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <random>

#include "whvs/core/error.h"
#include "whvs/stereo/disparity_estimator.h"
#include "whvs/stereo/photometric.h"
#include "whvs/stereo/plane_prior.h"

namespace whvs {
namespace {

cv::Mat Texture(int w, int h, uint64_t seed, double blur = 1.2) {
  cv::RNG rng(seed);
  cv::Mat noise(h, w, CV_32F), out;
  rng.fill(noise, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), blur);
  cv::normalize(noise, noise, 20, 235, cv::NORM_MINMAX);
  noise.convertTo(out, CV_8U);
  return out;
}

// The right view of `left` for the disparity field d = d_p(u, v) (left (u, v) shows the
// point that the right view shows at u - d): right(x, v) = left(u(x), v) with
// x = u - d_p(u, v), i.e. u = (x + b v + c) / (1 - a).
cv::Mat RightView(const cv::Mat& left, const DisparityPlane& p) {
  cv::Mat mx(left.size(), CV_32F), my(left.size(), CV_32F), right;
  for (int v = 0; v < left.rows; ++v)
    for (int x = 0; x < left.cols; ++x) {
      mx.at<float>(v, x) = float((x + p.b * v + p.c) / (1 - p.a));
      my.at<float>(v, x) = float(v);
    }
  cv::remap(left, right, mx, my, cv::INTER_CUBIC, cv::BORDER_CONSTANT, 0);
  return right;
}

TEST(PlanePrior, FitsTheAffineDisparityDespiteOutliers) {
  const DisparityPlane truth{0.012, 0.21, -30.0};
  // std::mt19937 (consecutive cv::RNG uniform and gaussian draws are visibly correlated:
  // they bias a least-squares plane by ~1.5 px here).
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> U(0, 2400), V(300, 2000), D(0, 500);
  std::normal_distribution<double> waves(0, 2.0);
  std::vector<cv::Point3f> m;
  for (int k = 0; k < 2000; ++k) {
    const float u = U(rng), v = V(rng);
    float d = float(truth.At(u, v) + waves(rng));            // waves: +-2 px about the plane
    if (k % 10 < 3) d = D(rng);                              // 30 % gross mismatches
    m.push_back({u, v, d});
  }
  const DisparityPlaneFit fit = FitDisparityPlane(m);
  std::printf("[ plane    ] a %.5f b %.5f c %.3f, %d inliers of %d, rms %.3f px\n", fit.plane.a, fit.plane.b,
              fit.plane.c, fit.inliers, fit.matches, fit.residual_rms);
  // The disparity of the fit over the image is within 0.5 px of the truth (2000 matches of
  // sigma 2 px: the standard error of the plane is ~0.1 px).
  for (double u : {0.0, 1200.0, 2400.0})
    for (double v : {300.0, 2000.0}) EXPECT_NEAR(fit.plane.At(u, v), truth.At(u, v), 0.5) << u << " " << v;
  EXPECT_NEAR(fit.residual_rms, 2.0, 0.3);                   // the inliers' scatter is the waves'
  EXPECT_GE(fit.inliers, 1300);
  EXPECT_LE(fit.inliers, 1450);                              // 1400 true, a few mismatches by chance
  EXPECT_THROW(FitDisparityPlane(std::vector<cv::Point3f>(10, {1, 2, 3})), Error);
  EXPECT_THROW(FitDisparityPlane(std::vector<cv::Point3f>(50, {1, 2, 3})), Error);  // degenerate
}

TEST(PlanePrior, WarpAndResidualSearchRecoverTheDisparity) {
  // A slanted plane whose disparity runs from 20 to ~190 px down the image: a full search
  // would need [0, 208); about the prior the residual is zero.
  const DisparityPlane p{0.02, 0.35, 20.0};
  const cv::Mat left = Texture(640, 480, 3);
  const cv::Mat right = RightView(left, p);
  // The warped right view is the left view wherever it is defined.
  const cv::Mat warped = WarpRightByPlane(right, p);
  cv::Mat diff;
  cv::absdiff(left, warped, diff);
  const cv::Rect inner(240, 20, 380, 440);
  EXPECT_LT(cv::mean(diff(inner))[0], 3.0);  // interpolation only (DN)
  // An exact prior offset by a known residual: shift the prior's c by 5 px; the search
  // finds r = 5 / (1 - a), and AddPlaneDisparity gives back d_p.
  DisparityPlane shifted = p;
  shifted.c -= 5;
  DisparityOptions o;
  o.min_disparity = -16;
  o.num_disparities = 32;
  const cv::Mat r = DisparityEstimator::Create(o)->Compute(left, WarpRightByPlane(right, shifted));
  const cv::Mat d = AddPlaneDisparity(r, shifted);
  long n = 0, good = 0;
  for (int v = inner.y; v < inner.br().y; ++v)
    for (int u = inner.x; u < inner.br().x; ++u) {
      const float x = d.at<float>(v, u);
      ++n;
      good += std::isfinite(x) && std::fabs(x - p.At(u, v)) < 0.25;
    }
  std::printf("[ plane    ] residual search: %.4f of the pixels within 0.25 px of d_p\n", double(good) / n);
  EXPECT_GT(double(good) / n, 0.97);
}

TEST(FocusMatch, FindsTheBlurOfTheSofterView) {
  const cv::Mat sharp = Texture(900, 700, 11, 0.8);
  for (double sigma : {1.0, 2.0}) {
    cv::Mat soft;
    cv::GaussianBlur(sharp, soft, cv::Size(0, 0), sigma);
    cv::Mat l = soft.clone(), r = sharp.clone();
    const FocusMatch m = MatchFocus(&l, &r);
    std::printf("[ focus    ] true sigma %.2f: estimated %.3f px (left %.4f, right %.4f)\n", sigma, m.sigma,
                m.sharpness_left, m.sharpness_right);
    EXPECT_FALSE(m.blurred_left);
    EXPECT_NEAR(m.sigma, sigma, 0.15 * sigma);
    // After matching, the two views are equally sharp within 5 %.
    const cv::Rect w(100, 100, 700, 500);
    EXPECT_NEAR(NormalizedSharpness(l, w) / NormalizedSharpness(r, w), 1.0, 0.05);
    EXPECT_EQ(cv::norm(l, soft, cv::NORM_INF), 0);  // the softer view is untouched
  }
  // Equal focus: nothing changes.
  cv::Mat a = sharp.clone(), b = sharp.clone();
  const FocusMatch same = MatchFocus(&a, &b);
  EXPECT_EQ(same.sigma, 0);
  EXPECT_EQ(cv::norm(a, sharp, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(b, sharp, cv::NORM_INF), 0);
  cv::Mat small(10, 10, CV_8U, cv::Scalar(0));
  cv::Mat small2 = small.clone();
  EXPECT_THROW(MatchFocus(&small, &small2), Error);
}

// FillMaskedPixels: kept pixels unchanged; a hole in a linear ramp filled close to the ramp
// (push-pull averages of the surrounding ring, symmetric about the hole); a constant image
// filled with the constant; everything masked -> mid-grey; a wrong-sized mask is refused.
TEST(MaskFill, FillsHolesSmoothlyAndKeepsTheRest) {
  cv::Mat ramp(120, 160, CV_8UC1);
  for (int v = 0; v < ramp.rows; ++v)
    for (int u = 0; u < ramp.cols; ++u) ramp.at<uint8_t>(v, u) = uint8_t(40 + u);  // 1 DN per px
  cv::Mat keep(ramp.size(), CV_8UC1, cv::Scalar(255));
  keep(cv::Rect(60, 40, 30, 30)).setTo(0);
  const cv::Mat f = FillMaskedPixels(ramp, keep);
  double worst = 0;
  for (int v = 0; v < ramp.rows; ++v)
    for (int u = 0; u < ramp.cols; ++u) {
      const double e = std::abs(double(f.at<uint8_t>(v, u)) - ramp.at<uint8_t>(v, u));
      if (keep.at<uint8_t>(v, u)) {
        ASSERT_EQ(e, 0.0) << u << "," << v;
      } else {
        worst = std::max(worst, e);
      }
    }
  EXPECT_LT(worst, 8.0);  // a 30-px hole in a 1 DN/px ramp: within a quarter of its span
  EXPECT_GT(worst, 0.0);  // (it is a fill, not the truth)
  const cv::Mat flat(ramp.size(), CV_8UC1, cv::Scalar(77));
  EXPECT_EQ(cv::countNonZero(FillMaskedPixels(flat, keep) != 77), 0);
  EXPECT_EQ(cv::countNonZero(FillMaskedPixels(ramp, cv::Mat::zeros(ramp.size(), CV_8UC1)) != 128), 0);
  EXPECT_THROW(FillMaskedPixels(ramp, cv::Mat(10, 10, CV_8UC1, cv::Scalar(255))), Error);
}

// PrepareMaskedPixels: a speckle (3 px radius) is filled as FillMaskedPixels fills it; a disc of
// 20 px radius and a 12-px band at the image's edge, both wider than the paint radius (8 px),
// are painted with the DN (but for a few rim pixels); kept pixels are unchanged; radius 0 is
// FillMaskedPixels exactly.
TEST(MaskFill, PaintsLargeRegionsAndFillsSpeckles) {
  cv::Mat ramp(120, 160, CV_8UC1);
  for (int v = 0; v < ramp.rows; ++v)
    for (int u = 0; u < ramp.cols; ++u) ramp.at<uint8_t>(v, u) = uint8_t(40 + u);
  cv::Mat keep(ramp.size(), CV_8UC1, cv::Scalar(255));
  cv::circle(keep, {40, 40}, 3, cv::Scalar(0), cv::FILLED);     // speckle
  cv::circle(keep, {100, 60}, 20, cv::Scalar(0), cv::FILLED);   // blob
  keep(cv::Rect(0, 108, 160, 12)).setTo(0);                      // band at the bottom edge
  const cv::Mat smooth = FillMaskedPixels(ramp, keep);
  const cv::Mat p = PrepareMaskedPixels(ramp, keep, 8, 235);
  EXPECT_EQ(cv::countNonZero((p != ramp) & (keep != 0)), 0);    // kept pixels unchanged
  cv::Mat speckle = cv::Mat::zeros(ramp.size(), CV_8UC1), blob = speckle.clone();
  cv::circle(speckle, {40, 40}, 3, cv::Scalar(255), cv::FILLED);
  cv::circle(blob, {100, 60}, 20, cv::Scalar(255), cv::FILLED);
  EXPECT_EQ(cv::countNonZero((p != smooth) & speckle), 0);      // the speckle: the smooth fill
  EXPECT_LT(cv::countNonZero((p != 235) & blob), 0.02 * cv::countNonZero(blob));  // the blob: painted
  // (but for a few rim pixels the digital disc of the opening misses)
  EXPECT_EQ(cv::countNonZero(p(cv::Rect(0, 108, 160, 12)) != 235), 0);  // the edge band too
  EXPECT_EQ(cv::countNonZero(PrepareMaskedPixels(ramp, keep, 0, 235) != smooth), 0);
  EXPECT_THROW(PrepareMaskedPixels(ramp, keep, -1, 235), Error);
  EXPECT_THROW(PrepareMaskedPixels(ramp, keep, 8, 300), Error);
}

TEST(MaskFill, DropMarginGrowsWideRegionsOnly) {
  cv::Mat keep(120, 160, CV_8UC1, cv::Scalar(255));
  cv::circle(keep, {40, 40}, 3, cv::Scalar(0), cv::FILLED);    // speckle, narrower than 2 x 8 px
  cv::circle(keep, {100, 60}, 20, cv::Scalar(0), cv::FILLED);  // blob
  const cv::Mat g = GrowLargeMaskedRegions(keep, 8);
  cv::Mat speckle_box = cv::Mat::zeros(keep.size(), CV_8UC1);
  speckle_box(cv::Rect(30, 30, 21, 21)).setTo(255);
  EXPECT_EQ(cv::countNonZero((g != keep) & speckle_box), 0);  // the speckle keeps no margin
  EXPECT_EQ(cv::countNonZero(g & (keep == 0)), 0);            // masked stays masked
  // The blob: a disk of radius 20 + 8 (digital discs: within a pixel of the rim).
  cv::Mat r27 = cv::Mat::zeros(keep.size(), CV_8UC1), r29 = r27.clone();
  cv::circle(r27, {100, 60}, 27, cv::Scalar(255), cv::FILLED);
  cv::circle(r29, {100, 60}, 29, cv::Scalar(255), cv::FILLED);
  EXPECT_EQ(cv::countNonZero(g & r27 & ~speckle_box), 0);
  EXPECT_EQ(cv::countNonZero((g == 0) & ~r29 & ~speckle_box), 0);
  EXPECT_EQ(cv::countNonZero(GrowLargeMaskedRegions(keep, 0) != keep), 0);
  EXPECT_TRUE(GrowLargeMaskedRegions(cv::Mat(), 8).empty());
}

TEST(MaskFill, CrossFillShowsTheOtherViewThroughThePlane) {
  // A pair of an exact plane disparity: a blob masked in each view is filled from the other
  // view where that view sees the point; where both views lose it, it stays masked.
  const DisparityPlane p{0.02, 0.35, 20.0};
  const cv::Mat left = Texture(640, 480, 5);
  const cv::Mat right = RightView(left, p);
  cv::Mat keep_l(left.size(), CV_8UC1, cv::Scalar(255)), keep_r = keep_l.clone();
  cv::circle(keep_l, {420, 200}, 30, cv::Scalar(0), cv::FILLED);  // left blob: visible in the right view
  cv::circle(keep_r, {300, 330}, 30, cv::Scalar(0), cv::FILLED);  // right blob: visible in the left view
  // A left blob whose match is masked in the right view too: (u, v) = (440, 330) matches
  // right u = 440 - d_p = 440 - (8.8 + 115.5 + 20) = 295.7, inside the right blob.
  cv::circle(keep_l, {440, 330}, 10, cv::Scalar(0), cv::FILLED);
  cv::Mat l = left.clone(), r = right.clone();
  l.setTo(235, keep_l == 0), r.setTo(235, keep_r == 0);  // occluders painted
  const CrossFilledPair c = CrossFillMaskedPixels(l, r, keep_l, keep_r, p);
  EXPECT_EQ(cv::countNonZero((c.left != l) & (keep_l != 0)), 0);   // kept pixels unchanged
  EXPECT_EQ(cv::countNonZero((c.right != r) & (keep_r != 0)), 0);
  cv::Mat dl, dr;
  cv::absdiff(c.left, left, dl);
  cv::absdiff(c.right, right, dr);
  cv::Mat blob_l = cv::Mat::zeros(left.size(), CV_8UC1), blob_r = blob_l.clone(), both = blob_l.clone();
  cv::circle(blob_l, {420, 200}, 30, cv::Scalar(255), cv::FILLED);
  cv::circle(blob_r, {300, 330}, 30, cv::Scalar(255), cv::FILLED);
  cv::circle(both, {440, 330}, 10, cv::Scalar(255), cv::FILLED);
  // The filled blobs are the true views (bilinear against the cubic of RightView: a few DN).
  EXPECT_LT(cv::mean(dl, blob_l)[0], 4.0);
  EXPECT_LT(cv::mean(dr, blob_r & c.keep_right)[0], 4.0);
  EXPECT_EQ(cv::countNonZero(c.keep_left(cv::Rect(390, 170, 61, 61)) == 0), 0);
  // The right blob: filled but where its left match is the small left blob (~ pi 10^2 (1 - a) px).
  const int unfilled_r = cv::countNonZero(c.keep_right == 0);
  EXPECT_EQ(c.filled_right + unfilled_r, cv::countNonZero(blob_r));
  EXPECT_NEAR(unfilled_r, 3.14159 * 100 * 0.98, 0.35 * 3.14159 * 100);
  // The doubly occluded blob: not filled, still masked, its painted value kept.
  EXPECT_EQ(cv::countNonZero(c.keep_left & both), 0);
  EXPECT_EQ(cv::countNonZero((c.left != 235) & both), 0);
  EXPECT_EQ(c.filled_left, cv::countNonZero(blob_l));
  // PrepareMaskedPair: cross fill, then the smooth fill of the rest; without a plane the fill only.
  cv::Mat pl = l.clone(), pr = r.clone();
  PrepareMaskedPair(&pl, &pr, keep_l, keep_r, MaskFillOptions{true, 0, 235}, &p);
  EXPECT_EQ(cv::countNonZero((pl != c.left) & blob_l), 0);
  EXPECT_EQ(cv::countNonZero((pl != FillMaskedPixels(c.left, c.keep_left)) & both), 0);
  cv::Mat sl = l.clone(), sr = r.clone();
  PrepareMaskedPair(&sl, &sr, keep_l, keep_r, MaskFillOptions{true, 0, 235}, nullptr);
  EXPECT_EQ(cv::countNonZero(sl != FillMaskedPixels(l, keep_l)), 0);
  EXPECT_THROW(CrossFillMaskedPixels(l, r, keep_l(cv::Rect(0, 0, 10, 10)), keep_r, p), Error);
}

}  // namespace

// The window form of the warp (WHVS-Net's input) is the full warp's sub-image, bit for bit,
// with the same interpolation, also where the window reaches outside the image (replicated
// edges); bicubic at integer disparities is an exact shift; and a bicubic warp by the true
// plane reproduces the left view more closely than the bilinear one (less smoothing).
TEST(PlanePrior, WindowWarpIsTheFullWarpsSubImage) {
  const DisparityPlane p{0.02, 0.35, 20.0};
  const cv::Mat left = Texture(640, 480, 3);
  const cv::Mat right = RightView(left, p);
  const cv::Mat full = WarpRightByPlane(right, p);
  const cv::Rect w(200, 100, 256, 128);
  const cv::Mat win = WarpRightByPlane(right, p, w, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  ASSERT_EQ(win.size(), w.size());
  EXPECT_EQ(cv::norm(win, full(w), cv::NORM_INF), 0.0);
  // Integer plane: right'(u) = right(u - 7) exactly; left of the image: the edge pixel.
  const cv::Mat shifted = WarpRightByPlane(right, {0, 0, 7}, {-20, 10, 100, 50}, cv::INTER_CUBIC, cv::BORDER_REPLICATE);
  for (int y = 0; y < 50; ++y)
    for (int x = 0; x < 100; ++x)
      ASSERT_EQ(shifted.at<uint8_t>(y, x), right.at<uint8_t>(10 + y, std::max(0, x - 20 - 7))) << x << "," << y;
  const cv::Rect inner(240, 20, 380, 440);
  const cv::Mat cubic = WarpRightByPlane(right, p, inner, cv::INTER_CUBIC, cv::BORDER_REPLICATE);
  cv::Mat d1, d3;
  cv::absdiff(left(inner), full(inner), d1);
  cv::absdiff(left(inner), cubic, d3);
  std::printf("[ plane    ] warp by the true plane: mean |left - right'| bilinear %.2f, bicubic %.2f DN\n",
              cv::mean(d1)[0], cv::mean(d3)[0]);
  EXPECT_LT(cv::mean(d3)[0], cv::mean(d1)[0]);
}

}  // namespace whvs
