// The left-right check against known answers: the mirrored plane's algebra, exact maps with a
// known inconsistent block, and a block matcher run both ways on a pair of known disparity.
#include "whvs/stereo/left_right_check.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "whvs/core/error.h"
#include "whvs/core/test_support.h"
#include "whvs/stereo/disparity_estimator.h"

namespace whvs {
namespace {

TEST(LeftRightCheck, MirroredPlaneGivesTheRightViewsMatches) {
  const int W = 640;
  const DisparityPlane p{0.05, 0.02, 12};
  const DisparityPlane m = MirrorPlane(p, W);
  for (double u : {30.0, 200.5, 600.0})
    for (double v : {0.0, 100.0, 300.0}) {
      const double d = p.At(u, v);        // left pixel u matches right pixel u - d
      const double u_mirrored = W - 1 - (u - d);
      EXPECT_NEAR(m.At(u_mirrored, v), d, 1e-9) << u << " " << v;
    }
  const DisparityPlane back = MirrorPlane(m, W);  // mirroring twice is the identity
  EXPECT_NEAR(back.a, p.a, 1e-12);
  EXPECT_NEAR(back.b, p.b, 1e-12);
  EXPECT_NEAR(back.c, p.c, 1e-9);
  testing::ExpectError([] { MirrorPlane({1.0, 0, 0}, 100); }, {"a = 1", "below 1"});
}

TEST(LeftRightCheck, ExactMapsWithAWrongBlock) {
  const int W = 200, H = 100;
  cv::Mat dl(H, W, CV_32F, cv::Scalar(6)), dr(H, W, CV_32F, cv::Scalar(6));
  dl(cv::Rect(100, 20, 50, 50)) += 3;          // 2500 pixels 3 px off
  dl(cv::Rect(0, 0, 10, 1)).setTo(NAN);        // no value: not counted
  const LeftRightSummary s = CompareLeftRight(dl, dr, {});
  // Pixels u < 6 of each row match outside the right view (u = 6 lands on column 0).
  const long outside = 6 * H - 6;              // the first row's u < 6 have no value
  EXPECT_EQ(s.pixels, long(W) * H - 10);
  EXPECT_EQ(s.compared, s.pixels - outside);
  EXPECT_DOUBLE_EQ(s.consistent_fraction, 1.0 - 2500.0 / s.compared);
  EXPECT_DOUBLE_EQ(s.median_abs_px, 0.0);
  EXPECT_NEAR(s.unmatched_fraction, double(outside) / s.pixels, 1e-12);
  const LeftRightSummary block = CompareLeftRight(dl, dr, cv::Rect(100, 20, 50, 50));
  EXPECT_EQ(block.compared, 2500);
  EXPECT_DOUBLE_EQ(block.median_abs_px, 3.0);
  EXPECT_DOUBLE_EQ(block.consistent_fraction, 0.0);
}

TEST(LeftRightCheck, TheRightMapIsInterpolatedAtTheMatch) {
  const int W = 300, H = 4;
  cv::Mat dl(H, W, CV_32F), dr(H, W, CV_32F);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      dr.at<float>(v, u) = float(5 + 0.01 * u);              // d_r(u_r)
      dl.at<float>(v, u) = float((5 + 0.01 * u) / 1.01);     // d with d = d_r(u - d)
    }
  const LeftRightSummary s = CompareLeftRight(dl, dr, {});
  EXPECT_LT(s.median_abs_px, 1e-5);
  EXPECT_DOUBLE_EQ(s.consistent_fraction, 1.0);
}

// Band-limited texture; right(u) = T(u + shift): every left pixel has disparity `shift`.
void ShiftedPair(int shift, cv::Mat* left, cv::Mat* right) {
  const int w = 320, h = 160;
  cv::Mat n(h, w + shift, CV_64F);
  cv::RNG rng(5);
  rng.fill(n, cv::RNG::NORMAL, 0, 1);
  cv::GaussianBlur(n, n, cv::Size(0, 0), 1.2);
  cv::Scalar mean, sd;
  cv::meanStdDev(n, mean, sd);
  cv::Mat t = 128 + 25 * (n - mean[0]) / sd[0];
  t(cv::Rect(0, 0, w, h)).convertTo(*left, CV_8U);
  t(cv::Rect(shift, 0, w, h)).convertTo(*right, CV_8U);
}

TEST(LeftRightCheck, ABlockMatcherRunBothWaysAgrees) {
  cv::Mat left, right;
  ShiftedPair(9, &left, &right);
  DisparityOptions o;
  o.method = "sgbm";
  o.num_disparities = 32;
  auto est = DisparityEstimator::Create(o);
  const cv::Mat dl = est->Compute(left, right);
  const MirroredPair m = MirrorPair(left, right);
  const cv::Mat dr = RightFromMirrored(est->Compute(m.left, m.right));
  const cv::Rect inner(60, 20, 220, 120);
  EXPECT_NEAR(dr.at<float>(80, 150), 9.0, 0.25);     // the right view's map has the same disparity
  const LeftRightSummary s = CompareLeftRight(dl, dr, inner);
  EXPECT_GT(s.consistent_fraction, 0.98);
  EXPECT_LT(s.median_abs_px, 0.25);
  // A map shifted by 2 px everywhere is inconsistent everywhere.
  const LeftRightSummary off = CompareLeftRight(cv::Mat(dl + 2), dr, inner);
  EXPECT_LT(off.consistent_fraction, 0.02);
  EXPECT_NEAR(off.median_abs_px, 2.0, 0.25);
}

TEST(LeftRightCheck, BadInputNamesTheField) {
  const cv::Mat a(10, 10, CV_32F, cv::Scalar(1)), b(10, 12, CV_32F, cv::Scalar(1));
  testing::ExpectError([&] { CompareLeftRight(a, b, {}); }, {"right disparity", "10x10"});
  testing::ExpectError([&] { CompareLeftRight(cv::Mat(10, 10, CV_8U), a, {}); }, {"left disparity", "CV_32FC1"});
  testing::ExpectError([&] { CompareLeftRight(a, a, {}, 0); }, {"tolerance_px"});
}

}  // namespace
}  // namespace whvs
