// The cues of the automatic sea mask against known answers.
#include "whvs/geometry/sea_mask.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "whvs/core/error.h"

namespace whvs {
namespace {

cv::Mat NoiseImage(int w, int h, double mean, double sd, uint64_t seed) {
  cv::Mat m(h, w, CV_8UC1);
  cv::RNG rng(seed);
  cv::Mat f(h, w, CV_32FC1);
  rng.fill(f, cv::RNG::NORMAL, mean, sd);
  f.convertTo(m, CV_8UC1);
  return m;
}

// Independent texture decorrelates (ZNCC ~ 0 within the sampling error of a window of
// 31^2 px, ~ 1/31), the same texture under another exposure (gain 1.5, offset +10) stays at 1.
TEST(SeaMask, TemporalZnccSeparatesChangingFromStillTexture) {
  const int w = 320, h = 200;
  const cv::Mat a = NoiseImage(w, h, 120, 25, 1), b = NoiseImage(w, h, 120, 25, 2);
  cv::Mat brighter;
  a.convertTo(brighter, CV_8UC1, 1.5, 10 - 0.5 * 120);
  const cv::Mat z_indep = TemporalZncc(a, b, cv::Mat(), 31);
  const cv::Mat z_same = TemporalZncc(a, cv::Mat(), brighter, 31);
  const cv::Rect inner(40, 40, w - 80, h - 80);
  EXPECT_NEAR(cv::mean(z_indep(inner))[0], 0.0, 0.05);
  double lo = 0;
  cv::minMaxLoc(z_same(inner), &lo);
  EXPECT_GT(lo, 0.97);  // 8-bit rounding of the brighter copy only
  // Of two neighbours, the lower correlation counts: one that changed is enough to be sea.
  const cv::Mat z_both = TemporalZncc(a, brighter, b, 31);
  EXPECT_NEAR(cv::mean(z_both(inner))[0], 0.0, 0.05);
  EXPECT_TRUE(TemporalZncc(a, cv::Mat(), cv::Mat(), 31).empty());
  EXPECT_THROW(TemporalZncc(a, NoiseImage(w / 2, h, 120, 25, 3), cv::Mat(), 31), Error);
}

// A still rectangle inside a changing frame: the moving mask is its complement, with edges
// within half a window.
TEST(SeaMask, MovingMaskFindsAStillRectangle) {
  const int w = 400, h = 300, win = 15;
  cv::Mat cur = NoiseImage(w, h, 120, 25, 4), next = NoiseImage(w, h, 120, 25, 5);
  const cv::Rect rock(100, 80, 120, 90);
  cur(rock).copyTo(next(rock));
  const cv::Mat moving = MovingMask(TemporalZncc(cur, cv::Mat(), next, win), 0.8, win);
  cv::Mat truth(h, w, CV_8UC1, cv::Scalar(255));
  truth(rock) = 0;
  cv::Mat differ;
  cv::compare(moving, truth, differ, cv::CMP_NE);
  // Only a band of about half a window along the rectangle's edges may differ.
  const double band = 2.0 * (rock.width + rock.height) * (win / 2 + 1);
  EXPECT_LT(cv::countNonZero(differ), band);
  EXPECT_EQ(moving.at<uint8_t>(rock.y + rock.height / 2, rock.x + rock.width / 2), 0);
  EXPECT_EQ(moving.at<uint8_t>(20, 20), 255);
}

// d_p = a u + b v + c >= d_min: the boundary row of a plane whose disparity falls with height.
TEST(SeaMask, RangeMaskKeepsWhatTheStereoResolves) {
  // d_p = 0.5 (v - 100): the horizon at v = 100, d_p = 50 px at v = 200.
  const cv::Mat m = RangeMask(cv::Size(64, 400), 0.0, 0.5, -50.0, 50.0);
  EXPECT_EQ(cv::countNonZero(m.rowRange(0, 200)), 0);
  EXPECT_EQ(cv::countNonZero(m.rowRange(200, 400)), 64 * 200);
}

// Gaussian elevations, one in five replaced by rock tops 1-3 m up: the trimmed scale stays
// within 5% of the sea's sigma (the plain MAD would be inflated by ~30%).
TEST(SeaMask, TrimmedSigmaIgnoresWhatStandsOut) {
  std::mt19937 rng(6);
  std::normal_distribution<float> sea(0.f, 0.12f);
  std::uniform_real_distribution<float> rock(1.f, 3.f);
  std::vector<float> z;
  for (int k = 0; k < 200000; ++k) z.push_back(std::fabs(k % 5 == 0 ? rock(rng) : sea(rng)));
  EXPECT_NEAR(TrimmedSigma(z), 0.12, 0.006);
  std::vector<float> clean;
  for (int k = 0; k < 100000; ++k) clean.push_back(std::fabs(sea(rng)));
  EXPECT_NEAR(TrimmedSigma(clean), 0.12, 0.003);
}

// A block of points standing 1 m above a sea of sigma 0.1 m goes, the sea stays (crests to
// 3 sigma included), and a lone spike goes as a point.
TEST(SeaMask, KeepSeaPointsDropsBlocksOffThePlane) {
  std::mt19937 rng(7);
  std::normal_distribution<float> sea(0.f, 0.1f);
  std::vector<Eigen::Vector3f> pts;
  std::vector<cv::Point> px;
  for (int v = 0; v < 160; ++v)
    for (int u = 0; u < 160; ++u) {
      const bool in_rock = u >= 32 && u < 64 && v >= 32 && v < 64;
      float z = in_rock ? 1.0f + 0.05f * sea(rng) : std::clamp(sea(rng), -0.3f, 0.3f);
      if (u == 150 && v == 150) z = 1.5f;  // a spike
      pts.emplace_back(float(u), float(v), z);
      px.emplace_back(u, v);
    }
  OffSeaOptions o;
  o.block = 16;
  const OffSeaResult r = KeepSeaPoints(pts, px, o);
  EXPECT_NEAR(r.sigma, 0.1, 0.01);
  EXPECT_EQ(r.dropped_blocks.size(), 4u);
  EXPECT_EQ(r.dropped, size_t(32 * 32 + 1));
  EXPECT_EQ(r.keep[size_t(40 * 160 + 40)], 0);
  EXPECT_EQ(r.keep[size_t(100 * 160 + 100)], 1);
  EXPECT_EQ(r.keep[size_t(150 * 160 + 150)], 0);
  EXPECT_THROW(KeepSeaPoints(pts, {}, o), Error);
}

}  // namespace
}  // namespace whvs
