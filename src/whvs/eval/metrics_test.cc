#include "whvs/eval/metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <initializer_list>
#include <limits>
#include <numeric>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "whvs/core/error.h"
#include "whvs/core/test_support.h"

namespace whvs {
namespace {

constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();

using whvs::testing::ExpectError;

// A smooth, positive ground-truth disparity (px), 20..~140 over the image.
cv::Mat SmoothGt(int rows, int cols) {
  cv::Mat gt(rows, cols, CV_32F);
  for (int v = 0; v < rows; ++v)
    for (int u = 0; u < cols; ++u)
      gt.at<float>(v, u) = 20.0f + 1.5f * v + 5.0f * std::sin(0.1f * u);
  return gt;
}

// ---------------------------------------------------------------------------------------------
// Disparity

TEST(CompareDisparity, ConstantHalfPixelOffset) {
  const cv::Mat gt = SmoothGt(60, 80);
  const cv::Mat d = gt + 0.5f;
  const cv::Rect region(10, 5, 50, 40);
  const DisparityMetrics m = CompareDisparity(d, gt, cv::Mat(), region);
  EXPECT_NEAR(m.epe, 0.5, 1e-5);
  EXPECT_NEAR(m.far_epe, 0.5, 1e-5);
  EXPECT_EQ(m.bad1_pct, 0.0);
  EXPECT_EQ(m.d1_pct, 0.0);
  EXPECT_EQ(m.pixels, 50L * 40L);
  EXPECT_EQ(m.coverage, 1.0);
  // CV_64F inputs give the same answer.
  cv::Mat d64, gt64;
  d.convertTo(d64, CV_64F);
  gt.convertTo(gt64, CV_64F);
  EXPECT_NEAR(CompareDisparity(d64, gt64, cv::Mat(), region).epe, 0.5, 1e-5);
}

TEST(CompareDisparity, InjectedErrorsGiveExactBad1AndD1) {
  // 40 x 50 region = 2000 pixels, d_gt = 50 (5% = 2.5 px) except 10 pixels with d_gt = 100.
  cv::Mat gt(40, 50, CV_32F, cv::Scalar(50));
  cv::Mat d = gt.clone();
  int placed = 0;
  auto next = [&]() -> cv::Point {
    const int i = placed++ * 37 % 2000;  // distinct pixels, spread over the image
    return {i % 50, i / 50};
  };
  for (int i = 0; i < 30; ++i) d.at<float>(next()) += 2.0f;   // Bad1 only (2 <= 3 px)
  for (int i = 0; i < 20; ++i) d.at<float>(next()) -= 10.0f;  // Bad1 and D1 (> 3 and > 2.5)
  for (int i = 0; i < 10; ++i) {                               // Bad1 only: 4 > 3 but < 5% of 100
    const cv::Point p = next();
    gt.at<float>(p) = 100.0f;
    d.at<float>(p) = 104.0f;
  }
  for (int i = 0; i < 5; ++i) d.at<float>(next()) += 0.9f;    // neither
  const DisparityMetrics m = CompareDisparity(d, gt, cv::Mat(), cv::Rect(0, 0, 50, 40));
  EXPECT_EQ(m.pixels, 2000);
  EXPECT_NEAR(m.bad1_pct, 100.0 * 60 / 2000, 1e-12);  // 3 %
  EXPECT_NEAR(m.d1_pct, 100.0 * 20 / 2000, 1e-12);    // 1 %
  EXPECT_NEAR(m.epe, (30 * 2.0 + 20 * 10.0 + 10 * 4.0 + 5 * 0.9) / 2000, 1e-6);
}

TEST(CompareDisparity, FarFieldIsTheThirdWithSmallestGt) {
  // d_gt grows with the row: rows 0..9 (100 of 300 pixels) are the far third.
  cv::Mat gt(30, 10, CV_32F), d(30, 10, CV_32F);
  for (int v = 0; v < 30; ++v)
    for (int u = 0; u < 10; ++u) {
      gt.at<float>(v, u) = 10.0f + v;
      d.at<float>(v, u) = gt.at<float>(v, u) + (v < 10 ? 1.0f : 0.1f);
    }
  DisparityMetrics m = CompareDisparity(d, gt, cv::Mat(), cv::Rect(0, 0, 10, 30));
  EXPECT_NEAR(m.far_epe, 1.0, 1e-6);
  EXPECT_NEAR(m.epe, (100 * 1.0 + 200 * 0.1) / 300, 1e-6);

  // Errors reversed (far small, near large): far EPE small.
  cv::Mat d2 = gt.clone();
  for (int v = 0; v < 30; ++v)
    for (int u = 0; u < 10; ++u) d2.at<float>(v, u) += v < 10 ? -0.2f : 2.0f;
  m = CompareDisparity(d2, gt, cv::Mat(), cv::Rect(0, 0, 10, 30));
  EXPECT_NEAR(m.far_epe, 0.2, 1e-6);
  EXPECT_NEAR(m.epe, (100 * 0.2 + 200 * 2.0) / 300, 1e-6);

  // The far third is chosen on the ground truth: a missing estimate in it does not pull a
  // near pixel in; it is only left out (coverage drops).
  d.at<float>(3, 3) = std::numeric_limits<float>::quiet_NaN();
  m = CompareDisparity(d, gt, cv::Mat(), cv::Rect(0, 0, 10, 30));
  EXPECT_NEAR(m.far_epe, 1.0, 1e-6);
  EXPECT_EQ(m.pixels, 299);
  EXPECT_NEAR(m.coverage, 299.0 / 300.0, 1e-12);
  EXPECT_NEAR(m.epe, (99 * 1.0 + 200 * 0.1) / 299, 1e-6);

  // ceil(N/3): 301 valid pixels -> 101 far pixels. Add one row-0-like pixel by masking.
  cv::Mat gt3(31, 10, CV_32F), d3(31, 10, CV_32F);
  for (int v = 0; v < 31; ++v)
    for (int u = 0; u < 10; ++u) {
      gt3.at<float>(v, u) = 10.0f + v;
      d3.at<float>(v, u) = gt3.at<float>(v, u) + (v < 10 ? 1.0f : (v == 10 ? 4.0f : 0.0f));
    }
  cv::Mat valid3(31, 10, CV_8U, cv::Scalar(255));
  valid3(cv::Rect(1, 10, 9, 1)).setTo(0);  // row 10 keeps only pixel u = 0
  m = CompareDisparity(d3, gt3, valid3, cv::Rect(0, 0, 10, 31));
  // N = 100 + 1 + 200 = 301 -> k = 101: rows 0..9 plus the single row-10 pixel (error 4).
  EXPECT_EQ(m.pixels, 301);
  EXPECT_NEAR(m.far_epe, (100 * 1.0 + 4.0) / 101, 1e-6);
}

TEST(CompareDisparity, MaskNanGtRegionAndMissingEstimates) {
  const cv::Mat gt = SmoothGt(20, 20);
  cv::Mat d = gt + 0.25f;
  cv::Mat g = gt.clone();
  cv::Mat valid(20, 20, CV_8U, cv::Scalar(255));
  // Outside the region: huge errors, ignored.
  d.row(0).setTo(1000.0f);
  d.col(19).setTo(1000.0f);
  // Invalid GT by mask and by NaN: huge errors, ignored.
  valid.at<uint8_t>(5, 5) = 0;
  d.at<float>(5, 5) = 500.0f;
  g.at<float>(6, 6) = std::numeric_limits<float>::quiet_NaN();
  d.at<float>(6, 6) = 500.0f;
  // Missing estimates: not covered.
  d.at<float>(7, 7) = std::numeric_limits<float>::quiet_NaN();
  d.at<float>(8, 8) = std::numeric_limits<float>::infinity();
  const cv::Rect region(0, 1, 19, 19);  // 361 pixels
  const DisparityMetrics m = CompareDisparity(d, g, valid, region);
  EXPECT_EQ(m.pixels, 361 - 2 - 2);
  EXPECT_NEAR(m.coverage, 357.0 / 359.0, 1e-12);
  EXPECT_NEAR(m.epe, 0.25, 1e-5);
  EXPECT_EQ(m.bad1_pct, 0.0);

  // Nothing estimated: NaN metrics, coverage 0.
  const cv::Mat none(20, 20, CV_32F, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  const DisparityMetrics z = CompareDisparity(none, g, valid, region);
  EXPECT_EQ(z.pixels, 0);
  EXPECT_EQ(z.coverage, 0.0);
  EXPECT_TRUE(std::isnan(z.epe));
  EXPECT_TRUE(std::isnan(z.far_epe));
}

TEST(CompareDisparity, BadInput) {
  const cv::Mat gt = SmoothGt(20, 20);
  ExpectError([&] { CompareDisparity(gt, SmoothGt(20, 21), cv::Mat(), cv::Rect(0, 0, 5, 5)); },
              {"d_gt"});
  ExpectError([&] { CompareDisparity(gt, gt, cv::Mat(), cv::Rect(10, 10, 11, 5)); },
              {"region", "not inside"});
  ExpectError([&] { CompareDisparity(gt, gt, cv::Mat(), cv::Rect(0, 0, 0, 5)); }, {"empty"});
  ExpectError([&] { CompareDisparity(gt, gt, cv::Mat(20, 20, CV_8U, cv::Scalar(0)),
                                     cv::Rect(0, 0, 5, 5)); },
              {"no valid ground-truth"});
  ExpectError([&] { CompareDisparity(gt, gt, cv::Mat(20, 20, CV_32F), cv::Rect(0, 0, 5, 5)); },
              {"gt_valid"});
  cv::Mat int_img(20, 20, CV_8U);
  ExpectError([&] { CompareDisparity(int_img, gt, cv::Mat(), cv::Rect(0, 0, 5, 5)); },
              {"float"});
}

TEST(TemporalSigma, ConstantOffsetIsZeroAlternatingIsTwoE) {
  const cv::Rect region(2, 2, 30, 20);
  std::vector<cv::Mat> gt, constant, alternating;
  const float e = 0.3f;
  for (int t = 0; t < 7; ++t) {
    cv::Mat g = SmoothGt(25, 35) + 0.7f * t;  // the surface moves
    gt.push_back(g);
    constant.push_back(g + 1.25f);
    alternating.push_back(g + (t % 2 ? -e : e));
  }
  EXPECT_NEAR(TemporalSigma(constant, gt, region), 0.0, 1e-5);
  EXPECT_NEAR(TemporalSigma(alternating, gt, region), 2 * e, 1e-5);
  // NaNs are skipped; a fully NaN frame pair is skipped too.
  alternating[3].setTo(std::numeric_limits<float>::quiet_NaN());
  alternating[1].at<float>(4, 4) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_NEAR(TemporalSigma(alternating, gt, region), 2 * e, 1e-5);
  ExpectError([&] { TemporalSigma({gt[0]}, {gt[0]}, region); }, {"at least 2"});
  ExpectError([&] { TemporalSigma(constant, {gt[0], gt[1]}, region); }, {"ground-truth"});
}

// ---------------------------------------------------------------------------------------------
// Eta

struct Grid {
  int nt, ny, nx;
  std::vector<double> x, y;
};

Grid MakeGrid(int nt, int ny, int nx, double dx = 0.5) {
  Grid g{nt, ny, nx, {}, {}};
  for (int i = 0; i < nx; ++i) g.x.push_back(-0.5 * dx * (nx - 1) + dx * i);
  for (int j = 0; j < ny; ++j) g.y.push_back(10.0 + dx * j);
  return g;
}

// gt = A cos(2 pi (i + j + t) / 8) with nx = 8: every (t, j) row is one full period, so over
// all samples mean = 0, variance = A^2 / 2, max = A, min = -A exactly.
std::vector<float> PeriodicGt(const Grid& g, double amp) {
  std::vector<float> v;
  for (int t = 0; t < g.nt; ++t)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i)
        v.push_back(static_cast<float>(amp * std::cos(2 * M_PI * (i + j + t) / 8.0)));
  return v;
}

TEST(CompareEta, IdenticalIsPerfect) {
  const Grid g = MakeGrid(5, 6, 8);
  const std::vector<float> gt = PeriodicGt(g, 0.7);
  const EtaMetrics m = CompareEta(gt, gt, g.nt, g.ny, g.nx, g.x, g.y, 0, 10, 1.0);
  EXPECT_EQ(m.r2, 1.0);
  EXPECT_EQ(m.rmse, 0.0);
  EXPECT_EQ(m.nrmse, 0.0);
  EXPECT_EQ(m.mae, 0.0);
  EXPECT_EQ(m.bias, 0.0);
  EXPECT_EQ(m.hs_error_pct, 0.0);
  EXPECT_NEAR(m.hs_gt, 4 * 0.7 / std::sqrt(2.0), 1e-6);
  EXPECT_EQ(m.samples, 5 * 6 * 8);
  ASSERT_EQ(m.mae_map.size(), 48u);
  for (float v : m.mae_map) EXPECT_EQ(v, 0.0f);
}

TEST(CompareEta, ScaleAndOffsetGiveAnalyticalMetrics) {
  const Grid g = MakeGrid(4, 5, 8);
  const double A = 0.8, a = 1.1, b = 0.05;  // eta = a * gt + b
  const std::vector<float> gt = PeriodicGt(g, A);
  std::vector<float> eta(gt.size());
  for (size_t k = 0; k < gt.size(); ++k) eta[k] = static_cast<float>(a * gt[k] + b);
  const EtaMetrics m = CompareEta(eta, gt, g.nt, g.ny, g.nx, g.x, g.y, 0, 10, 1.0);
  // e = (a - 1) gt + b: mean b, mean square (a-1)^2 A^2/2 + b^2.
  const double var = A * A / 2, mse = (a - 1) * (a - 1) * var + b * b;
  EXPECT_NEAR(m.bias, b, 1e-6);
  EXPECT_NEAR(m.rmse, std::sqrt(mse), 1e-6);
  EXPECT_NEAR(m.r2, 1 - mse / var, 1e-5);
  EXPECT_NEAR(m.nrmse, std::sqrt(mse) / (2 * A), 1e-6);
  EXPECT_NEAR(m.hs_gt, 4 * std::sqrt(var), 1e-5);
  EXPECT_NEAR(m.hs_pred, 4 * a * std::sqrt(var), 1e-5);
  EXPECT_NEAR(m.hs_error_pct, 100 * (a - 1), 1e-3);  // +10 %
  // MAE of |0.1 gt + 0.05| over the 8 phases, exactly.
  double mae = 0;
  for (int p = 0; p < 8; ++p) mae += std::abs((a - 1) * A * std::cos(2 * M_PI * p / 8) + b);
  EXPECT_NEAR(m.mae, mae / 8, 1e-6);
}

// An error that is a tilted plane per frame (the sea-plane error) plus a known stereo error:
// removing each frame's fitted plane leaves the stereo error's RMSE. The stereo error is
// 0.03 cos(2 pi (i + j + t) / 8), a full period along every row and column of the 8 x 8 grid,
// so it is orthogonal to 1, x and y and the plane fit does not absorb any of it.
TEST(CompareEta, RmseWithThePlaneRemovedIsTheStereoErrorAlone) {
  const Grid g = MakeGrid(3, 8, 8);
  const std::vector<float> gt = PeriodicGt(g, 0.5), stereo = PeriodicGt(g, 0.03);
  std::vector<float> eta(gt.size());
  for (int t = 0; t < g.nt; ++t)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const size_t k = (size_t(t) * g.ny + j) * g.nx + i;
        eta[k] = gt[k] + stereo[k] + float(0.1 + 0.02 * t + 0.01 * g.x[i] - 0.03 * (g.y[j] - 10));
      }
  const EtaMetrics m = CompareEta(eta, gt, g.nt, g.ny, g.nx, g.x, g.y, 0, 10, 1.0);
  EXPECT_NEAR(m.rmse_plane_removed, 0.03 / std::sqrt(2.0), 1e-5);
  EXPECT_GT(m.rmse, 3 * m.rmse_plane_removed);
  const EtaMetrics same = CompareEta(gt, gt, g.nt, g.ny, g.nx, g.x, g.y, 0, 10, 1.0);
  EXPECT_NEAR(same.rmse_plane_removed, 0.0, 1e-9);
}

// Known answers of the gain: a shrunk estimate (0.9 gt plus a per-frame sea-level offset) has
// gain 0.9 and correlation 1; adding an error orthogonal to gt (the cosine of another phase,
// sin against cos over whole periods) keeps the gain at 1 and lowers the correlation to
// 1 / sqrt(1 + (0.3 / 0.7)^2).
TEST(CompareEta, GainSeparatesShrinkageFromNoise) {
  const Grid g = MakeGrid(4, 8, 8);
  const std::vector<float> gt = PeriodicGt(g, 0.7);
  std::vector<float> shrunk(gt.size()), noisy(gt.size());
  for (int t = 0; t < g.nt; ++t)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const size_t k = (size_t(t) * g.ny + j) * g.nx + i;
        shrunk[k] = float(0.9 * gt[k] + 0.05 * (t + 1));
        noisy[k] = float(gt[k] + 0.3 * std::sin(2 * M_PI * (i + j + t) / 8.0));
      }
  const EtaMetrics a = CompareEta(shrunk, gt, g.nt, g.ny, g.nx, g.x, g.y, 0, 10, 1.0);
  EXPECT_NEAR(a.gain, 0.9, 1e-6);
  EXPECT_NEAR(a.correlation, 1.0, 1e-6);
  const EtaMetrics b = CompareEta(noisy, gt, g.nt, g.ny, g.nx, g.x, g.y, 0, 10, 1.0);
  EXPECT_NEAR(b.gain, 1.0, 1e-6);
  EXPECT_NEAR(b.correlation, 1.0 / std::sqrt(1.0 + std::pow(0.3 / 0.7, 2)), 1e-6);
}

TEST(CompareEta, NaNsAreExcluded) {
  const Grid g = MakeGrid(3, 4, 8);
  const std::vector<float> gt0 = PeriodicGt(g, 0.5);
  std::vector<float> gt = gt0, eta(gt.size());
  const float b = 0.02f;
  for (size_t k = 0; k < gt.size(); ++k) eta[k] = gt[k] + b;
  auto at = [&](int t, int j, int i) { return (static_cast<size_t>(t) * g.ny + j) * g.nx + i; };
  // NaN in eta with garbage in gt, NaN in gt with garbage in eta, and one cell (j=2, i=3)
  // with no sample at any t.
  eta[at(0, 1, 1)] = kNaNf;
  gt[at(0, 1, 1)] = 1e6f;
  gt[at(1, 0, 5)] = kNaNf;
  eta[at(1, 0, 5)] = -1e6f;
  for (int t = 0; t < g.nt; ++t) eta[at(t, 2, 3)] = kNaNf;
  const EtaMetrics m = CompareEta(eta, gt, g.nt, g.ny, g.nx, g.x, g.y, 0, 10, 1.0);
  EXPECT_EQ(m.samples, 3 * 4 * 8 - 2 - 3);
  EXPECT_NEAR(m.bias, b, 1e-6);
  EXPECT_NEAR(m.rmse, b, 1e-6);
  EXPECT_NEAR(m.mae, b, 1e-6);
  EXPECT_TRUE(std::isnan(m.mae_map[2 * 8 + 3]));
  EXPECT_NEAR(m.mae_map[1 * 8 + 1], b, 1e-6);  // 2 of 3 samples left
  EXPECT_NEAR(m.mae_map[0], b, 1e-6);
  long counted = std::accumulate(m.radial_count.begin(), m.radial_count.end(), 0L);
  EXPECT_EQ(counted, m.samples);

  // All NaN: an error.
  const std::vector<float> nan(gt.size(), kNaNf);
  ExpectError([&] { CompareEta(nan, gt0, g.nt, g.ny, g.nx, g.x, g.y, 0, 10, 1.0); },
              {"no (t, y, x)"});
}

TEST(CompareEta, MaeMapAveragesOverTime) {
  const Grid g = MakeGrid(4, 2, 3);
  std::vector<float> gt(4 * 2 * 3, 0.0f), eta(gt.size());
  for (int t = 0; t < 4; ++t)
    for (int c = 0; c < 6; ++c) eta[t * 6 + c] = (t % 2 ? -1.0f : 1.0f) * 0.1f * (c + 1) * (t + 1);
  const EtaMetrics m = CompareEta(eta, gt, 4, 2, 3, g.x, g.y, 0, 10, 1.0);
  for (int c = 0; c < 6; ++c) EXPECT_NEAR(m.mae_map[c], 0.1 * (c + 1) * 2.5, 1e-6);
  EXPECT_TRUE(std::isnan(m.r2));  // constant ground truth
  EXPECT_TRUE(std::isnan(m.nrmse));
}

TEST(CompareEta, RadialMaeOfALinearErrorIsLinear) {
  const Grid g = MakeGrid(3, 41, 41, 0.5);  // x in [-10, 10], y in [10, 30]
  const double cx = 1.0, cy = 18.0, slope = 0.01, w = 1.5;
  const std::vector<float> gt = PeriodicGt(MakeGrid(3, 41, 8), 0.4);  // any field will do
  std::vector<float> gt_full(3 * 41 * 41), eta(gt_full.size());
  for (int t = 0; t < 3; ++t)
    for (int j = 0; j < 41; ++j)
      for (int i = 0; i < 41; ++i) {
        const size_t k = (static_cast<size_t>(t) * 41 + j) * 41 + i;
        gt_full[k] = gt[(static_cast<size_t>(t) * 41 + j) * 8 + i % 8];
        const double r = std::hypot(g.x[i] - cx, g.y[j] - cy);
        eta[k] = static_cast<float>(gt_full[k] + ((i + t) % 2 ? slope : -slope) * r);
      }
  const EtaMetrics m = CompareEta(eta, gt_full, 3, 41, 41, g.x, g.y, cx, cy, w);
  ASSERT_GT(m.radial_r.size(), 8u);
  ASSERT_EQ(m.radial_r.size(), m.radial_mae.size());
  for (size_t k = 0; k < m.radial_r.size(); ++k) {
    if (k > 0) EXPECT_GT(m.radial_r[k], m.radial_r[k - 1]);
    EXPECT_NEAR(m.radial_mae[k], slope * m.radial_r[k], 2e-6) << "ring " << k;
  }
  // Ring 0 holds r in [0, 1.5): the centre sample itself (r = 0) is on the grid.
  EXPECT_LT(m.radial_r[0], w);
  // A least-squares line through the rings: slope `slope`, intercept 0.
  double sr = 0, sm = 0, srr = 0, srm = 0;
  const double n = static_cast<double>(m.radial_r.size());
  for (size_t k = 0; k < m.radial_r.size(); ++k) {
    sr += m.radial_r[k];
    sm += m.radial_mae[k];
    srr += m.radial_r[k] * m.radial_r[k];
    srm += m.radial_r[k] * m.radial_mae[k];
  }
  const double fit_slope = (n * srm - sr * sm) / (n * srr - sr * sr);
  const double fit_icpt = (sm - fit_slope * sr) / n;
  EXPECT_NEAR(fit_slope, slope, 1e-6);
  EXPECT_NEAR(fit_icpt, 0.0, 1e-5);
}

TEST(CompareEta, BadInput) {
  const Grid g = MakeGrid(2, 3, 8);
  const std::vector<float> gt = PeriodicGt(g, 0.5);
  ExpectError([&] { CompareEta(gt, gt, 3, 3, 8, g.x, g.y, 0, 0, 1); }, {"eta", "nt*ny*nx"});
  ExpectError([&] { CompareEta(gt, std::vector<float>(5), 2, 3, 8, g.x, g.y, 0, 0, 1); },
              {"eta_gt"});
  ExpectError([&] { CompareEta(gt, gt, 2, 3, 8, g.y, g.y, 0, 0, 1); }, {"x"});
  ExpectError([&] { CompareEta(gt, gt, 2, 3, 8, g.x, g.y, 0, 0, 0); }, {"ring_width"});
}

// ---------------------------------------------------------------------------------------------
// Error image

TEST(ErrorImage, ColourMapsAbsErrorAndPaintsNaNBlack) {
  cv::Mat err(2, 3, CV_32F);
  err.at<float>(0, 0) = 0.0f;
  err.at<float>(0, 1) = -2.0f;  // |e| = max
  err.at<float>(0, 2) = 5.0f;   // clipped to max
  err.at<float>(1, 0) = std::numeric_limits<float>::quiet_NaN();
  err.at<float>(1, 1) = 1.0f;
  err.at<float>(1, 2) = -1.0f;
  const cv::Mat img = ErrorImage(err, 2.0);
  ASSERT_EQ(img.type(), CV_8UC3);
  ASSERT_EQ(img.size(), err.size());
  cv::Mat lut_in(1, 256, CV_8U), lut;
  for (int i = 0; i < 256; ++i) lut_in.at<uint8_t>(0, i) = static_cast<uint8_t>(i);
  cv::applyColorMap(lut_in, lut, cv::COLORMAP_TURBO);
  EXPECT_EQ(img.at<cv::Vec3b>(0, 0), lut.at<cv::Vec3b>(0, 0));
  EXPECT_EQ(img.at<cv::Vec3b>(0, 1), lut.at<cv::Vec3b>(0, 255));
  EXPECT_EQ(img.at<cv::Vec3b>(0, 2), lut.at<cv::Vec3b>(0, 255));
  EXPECT_EQ(img.at<cv::Vec3b>(1, 0), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(img.at<cv::Vec3b>(1, 1), lut.at<cv::Vec3b>(0, 128));  // |e| / max = 0.5
  EXPECT_EQ(img.at<cv::Vec3b>(1, 1), img.at<cv::Vec3b>(1, 2));   // sign does not matter
  // max_abs <= 0: scaled by the largest finite |error| (5).
  const cv::Mat autoscaled = ErrorImage(err, 0);
  EXPECT_EQ(autoscaled.at<cv::Vec3b>(0, 2), lut.at<cv::Vec3b>(0, 255));
  EXPECT_EQ(autoscaled.at<cv::Vec3b>(1, 0), cv::Vec3b(0, 0, 0));
}

}  // namespace
}  // namespace whvs

namespace whvs {
namespace {

// eta = gt + a tilted error plane + Gaussian noise of a known sigma, claimed exactly: the
// shares within 1 and 2 sigma are a Gaussian's, the error plane is found at the grid centre.
TEST(CompareEtaStd, AnExactClaimIsCalibratedAndThePlaneIsFound) {
  const Grid g = MakeGrid(4, 40, 64, 0.25);
  const std::vector<float> gt = PeriodicGt(g, 0.5);
  std::vector<float> eta(gt.size()), claim(gt.size());
  cv::RNG rng(3);
  const double sigma = 0.04;
  size_t k = 0;
  for (int t = 0; t < g.nt; ++t)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i, ++k) {
        const double plane = 0.1 + 0.01 * (g.x[i] - g.x[0]) - 0.02 * (g.y[j] - g.y[0]);
        const double s = sigma * (1 + (i % 3));  // claims that differ from cell to cell
        eta[k] = float(gt[k] + plane + rng.gaussian(s));
        claim[k] = float(s);
      }
  const UncertaintyMetrics u = CompareEtaStd(eta, claim, gt, g.nt, g.ny, g.nx, g.x, g.y);
  EXPECT_EQ(u.samples, long(gt.size()));
  // 10240 samples: the shares are known to +-0.005 (1 sigma); 0.02 allows 4 of it.
  EXPECT_NEAR(u.within_1sigma, 0.683, 0.02);
  EXPECT_NEAR(u.within_2sigma, 0.954, 0.01);
  EXPECT_NEAR(u.rms_z, 1.0, 0.03);
  ASSERT_EQ(u.bin_within_1sigma.size(), 4u);
  for (double w : u.bin_within_1sigma) EXPECT_NEAR(w, 0.683, 0.04);
  // The removed plane at the grid centre (x = 0, y = 10 + 0.25 * 39 / 2).
  const double cx = 0.5 * (g.x.front() + g.x.back()), cy = 0.5 * (g.y.front() + g.y.back());
  const EtaMetrics m = CompareEta(eta, gt, g.nt, g.ny, g.nx, g.x, g.y, cx, cy, 1.0);
  const double expected = 0.1 + 0.01 * (cx - g.x[0]) - 0.02 * (cy - g.y[0]);
  EXPECT_NEAR(m.plane_height_mean, expected, 0.003);  // the noise's mean over 2560 cells: < 0.002
  EXPECT_NEAR(m.plane_tilt_rms_deg, std::atan(std::hypot(0.01, 0.02)) * 180 / M_PI, 0.02);
  // A claim twice too large: rms z 0.5.
  for (float& s : claim) s *= 2;
  EXPECT_NEAR(CompareEtaStd(eta, claim, gt, g.nt, g.ny, g.nx, g.x, g.y).rms_z, 0.5, 0.02);
  claim.pop_back();
  EXPECT_THROW(CompareEtaStd(eta, claim, gt, g.nt, g.ny, g.nx, g.x, g.y), Error);
}

}  // namespace
}  // namespace whvs
