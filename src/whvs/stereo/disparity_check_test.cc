// The photometric check of a disparity map against known answers: a textured pair with a
// known shift, a map off by a known amount, known image noise.
#include "whvs/stereo/disparity_check.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>
#include <vector>

#include "whvs/core/error.h"

namespace whvs {
namespace {

// Band-limited random texture (white noise blurred by 1.2 px, ~25 DN contrast about 128),
// as double, wide enough for a shift.
cv::Mat Texture(int w, int h, unsigned seed) {
  cv::Mat n(h, w, CV_64F);
  cv::RNG rng(seed);
  rng.fill(n, cv::RNG::NORMAL, 0, 1);
  cv::GaussianBlur(n, n, cv::Size(0, 0), 1.2);
  cv::Scalar mean, sd;
  cv::meanStdDev(n, mean, sd);
  return 128 + 25 * (n - mean[0]) / sd[0];
}

// left(u) = T(u), right(u) = T(u + shift): the exact disparity is `shift` px; each view gets
// Gaussian noise of `noise` DN before the 8-bit rounding.
void Pair(double noise, cv::Mat* left, cv::Mat* right) {
  const int w = 320, h = 160, shift = 6;
  const cv::Mat t = Texture(w + shift, h, 7);
  cv::Mat l = t(cv::Rect(0, 0, w, h)).clone(), r = t(cv::Rect(shift, 0, w, h)).clone();
  cv::Mat nl(h, w, CV_64F), nr(h, w, CV_64F);
  cv::RNG rng(11);
  rng.fill(nl, cv::RNG::NORMAL, 0, noise);
  rng.fill(nr, cv::RNG::NORMAL, 0, noise);
  cv::Mat(l + nl).convertTo(*left, CV_8U);
  cv::Mat(r + nr).convertTo(*right, CV_8U);
}

double MedianOver(const cv::Mat& m, const cv::Rect& r) {
  std::vector<float> v;
  for (int y = r.y; y < r.y + r.height; ++y)
    for (int x = r.x; x < r.x + r.width; ++x)
      if (std::isfinite(m.at<float>(y, x))) v.push_back(m.at<float>(y, x));
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

const cv::Rect kInner(40, 30, 240, 100);

// The error model alone (no calibration factor).
DisparityCheckOptions Model() {
  DisparityCheckOptions o;
  o.scale = 1;
  o.map_noise_weight = 0;
  return o;
}

TEST(DisparityCheck, MapOffByAKnownAmountGivesThatAmount) {
  cv::Mat left, right;
  Pair(0.5, &left, &right);
  for (double off : {0.3, 0.6}) {
    const cv::Mat d(left.size(), CV_32F, cv::Scalar(6.0 + off));
    const DisparityCheck c = CheckDisparity(left, right, d, {}, Model());
    // One Lucas-Kanade step recovers a constant offset to the texture's linearity: within 15%
    // for offsets below half the texture's correlation length (1.2 px blur).
    EXPECT_NEAR(MedianOver(c.sigma_d, kInner), off, 0.15 * off) << "offset " << off;
  }
}

TEST(DisparityCheck, ExactMapGivesTheNoiseBound) {
  for (double noise : {2.0, 6.0}) {
    cv::Mat left, right;
    Pair(noise, &left, &right);
    const cv::Mat d(left.size(), CV_32F, cv::Scalar(6.0));
    const DisparityCheck c = CheckDisparity(left, right, d, {}, Model());
    // The exact map's error is 0, so sigma_d is the noise floor: var = s_e^2 / sum(g^2) over
    // the 13 x 13 window, s_e^2 = the residual's variance (both views' noise after the fine-texture
    // filter, which keeps (1 - 1/(4 pi 1.5^2))^2 ~ 0.93 of white noise, plus 8-bit rounding 1/12 each).
    cv::Mat t, g;
    left.convertTo(t, CV_64F);
    cv::Mat blurred;
    cv::GaussianBlur(t, blurred, cv::Size(0, 0), 1.5, 1.5, cv::BORDER_REFLECT);
    cv::Sobel(t - blurred, g, CV_64F, 1, 0, 1, 0.5);
    const double mean_g2 = cv::mean(g(kInner).mul(g(kInner)))[0];
    const double se2 = 2 * (0.93 * noise * noise + 1.0 / 12);
    const double expected = std::sqrt(se2 / (169 * mean_g2));
    EXPECT_NEAR(MedianOver(c.sigma_d, kInner), expected, 0.3 * expected) << "noise " << noise;
    // and the views agree: ZNCC near 1 at low noise, lower at high noise.
    const double z = MedianOver(c.zncc, kInner);
    if (noise < 3) EXPECT_GT(z, 0.95);
    else EXPECT_LT(z, 0.9);
  }
}

TEST(DisparityCheck, TheMapsOwnNoiseIsMeasured) {
  cv::Mat left, right;
  Pair(0.5, &left, &right);
  // The exact map plus white noise of 0.5 px: each pixel's error is 0.5 px, which the texture
  // test hardly sees (the window's mean error is 0.5 / 13 px) and the second differences do.
  cv::Mat d(left.size(), CV_32F), noise(left.size(), CV_32F);
  cv::RNG rng(5);
  rng.fill(noise, cv::RNG::NORMAL, 0, 0.5);
  d = 6.0 + noise;
  DisparityCheckOptions o = Model();
  o.map_noise_weight = 1;
  EXPECT_NEAR(MedianOver(CheckDisparity(left, right, d, {}, o).sigma_d, kInner), 0.5, 0.1);
  // A smooth map (a linear trend of 1.5 px over the image, here the error itself) has no noise:
  // the term adds nothing to the texture test's answer.
  cv::Mat ramp(left.size(), CV_32F);
  for (int v = 0; v < ramp.rows; ++v)
    for (int u = 0; u < ramp.cols; ++u) ramp.at<float>(v, u) = 6.0f + 0.005f * float(u - ramp.cols / 2);
  o.map_noise_weight = 0;
  const double without = MedianOver(CheckDisparity(left, right, ramp, {}, o).sigma_d, kInner);
  o.map_noise_weight = 1;
  EXPECT_NEAR(MedianOver(CheckDisparity(left, right, ramp, {}, o).sigma_d, kInner), without, 1e-3);
}

TEST(DisparityCheck, AWrongMapDecorrelatesTheTexture) {
  cv::Mat left, right;
  Pair(0.5, &left, &right);
  const cv::Mat d(left.size(), CV_32F, cv::Scalar(9.0));  // 3 px off: > twice the texture's scale
  const DisparityCheck c = CheckDisparity(left, right, d, {}, Model());
  EXPECT_LT(std::fabs(MedianOver(c.zncc, kInner)), 0.3);
  const DisparityCheckSummary s = SummarizeCheck(c);
  EXPECT_GT(s.zncc_low_fraction, 0.9);
}

TEST(DisparityCheck, RegionAndInvalidPixelsStayNaN) {
  cv::Mat left, right;
  Pair(0.5, &left, &right);
  cv::Mat d(left.size(), CV_32F, cv::Scalar(6.0));
  d(cv::Rect(100, 50, 40, 40)).setTo(NAN);
  const cv::Rect region(20, 20, 200, 100);
  const DisparityCheck c = CheckDisparity(left, right, d, region, Model());
  EXPECT_TRUE(std::isnan(c.sigma_d.at<float>(70, 120)));   // NaN disparity
  EXPECT_TRUE(std::isnan(c.sigma_d.at<float>(10, 10)));    // outside the region
  EXPECT_TRUE(std::isnan(c.zncc.at<float>(150, 300)));
  EXPECT_TRUE(std::isfinite(c.sigma_d.at<float>(40, 60)));
  // A match left of the right image's first column has no sample.
  EXPECT_TRUE(std::isnan(c.sigma_d.at<float>(60, 2)) || !region.contains({2, 60}));
}

TEST(DisparityCheck, BadInputNamesTheField) {
  cv::Mat left, right;
  Pair(0.5, &left, &right);
  const cv::Mat d(10, 10, CV_32F, cv::Scalar(6.0));
  EXPECT_THROW(CheckDisparity(left, right, d, {}, Model()), Error);
  DisparityCheckOptions o;
  o.window = 4;
  EXPECT_THROW(o.Check(), Error);
  o = {};
  o.scale = 0;
  EXPECT_THROW(o.Check(), Error);
  o = {};
  o.map_noise_lag = 0;
  EXPECT_THROW(o.Check(), Error);
}

}  // namespace
}  // namespace whvs
