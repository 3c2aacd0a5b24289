#include "whvs/synth/sensor_effects.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "whvs/core/error.h"
#include "whvs/synth/renderer.h"
#include "whvs/synth/test_scenes.h"

namespace whvs {
namespace {

double Variance(const cv::Mat& m) {
  cv::Scalar mean, sd;
  cv::meanStdDev(m, mean, sd);
  return sd[0] * sd[0];
}

cv::Mat WhiteNoise(int n, uint64_t seed) {
  cv::Mat m(n, n, CV_32FC1);
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> g(0.f, 1.f);
  for (int v = 0; v < n; ++v)
    for (int u = 0; u < n; ++u) m.at<float>(v, u) = g(rng);
  return m;
}

TEST(SensorEffects, DefocusReducesWhiteNoiseVarianceByTheGaussianFactor) {
  // A unit-variance white-noise image blurred by a Gaussian of sigma s keeps the variance
  // sum(w^2) = 1 / (4 pi s^2) (the continuous limit, accurate for s >= 1.5 px).
  for (double s : {1.5, 2.0, 3.0}) {
    cv::Mat m = WhiteNoise(400, 5);
    GaussianDefocus(&m, s);
    const cv::Rect inner(20, 20, 360, 360);  // away from the mirrored borders
    EXPECT_NEAR(Variance(m(inner)) * 4 * M_PI * s * s, 1.0, 0.15) << "sigma " << s;
  }
  cv::Mat m = WhiteNoise(64, 6), copy = m.clone();
  GaussianDefocus(&m, 0.0);  // off
  EXPECT_EQ(cv::norm(m, copy, cv::NORM_INF), 0.0);
}

TEST(SensorEffects, MotionBlurAveragesAlongItsDirectionOnly) {
  const int n = 200;
  const double L = 10;
  cv::Mat rows(n, n, CV_32FC1), cols(n, n, CV_32FC1);
  for (int v = 0; v < n; ++v)
    for (int u = 0; u < n; ++u) {
      rows.at<float>(v, u) = float(std::cos(2 * M_PI * v / L));  // horizontal stripes
      cols.at<float>(v, u) = float(std::cos(2 * M_PI * u / L));  // vertical stripes
    }
  const cv::Rect inner(20, 20, n - 40, n - 40);
  // Along x: horizontal stripes are constant along the blur, so unchanged.
  cv::Mat a = rows.clone();
  MotionBlur(&a, L, 0);
  EXPECT_LT(cv::norm(a(inner), rows(inner), cv::NORM_INF), 1e-5);
  // Along x, vertical stripes of period L: a box of length L averages whole periods to the
  // mean (0); amplitude 1 before.
  cv::Mat b = cols.clone();
  MotionBlur(&b, L, 0);
  EXPECT_LT(cv::norm(b(inner), cv::NORM_INF), 0.01);
  // Along y (90 degrees): vertical stripes unchanged, horizontal ones averaged out.
  cv::Mat c = cols.clone(), d = rows.clone();
  MotionBlur(&c, L, 90);
  MotionBlur(&d, L, 90);
  EXPECT_LT(cv::norm(c(inner), cols(inner), cv::NORM_INF), 1e-5);
  EXPECT_LT(cv::norm(d(inner), cv::NORM_INF), 0.01);
  // Period 2 L: the box average of cos over half a period is sinc(1/2) = 2/pi of the
  // amplitude, times sinc(1/20)^2 = 0.992 of the bilinear splat (a 1 px triangle).
  cv::Mat e(n, n, CV_32FC1);
  for (int v = 0; v < n; ++v)
    for (int u = 0; u < n; ++u) e.at<float>(v, u) = float(std::cos(2 * M_PI * u / (2 * L)));
  MotionBlur(&e, L, 0);
  double amp = 0;
  cv::minMaxLoc(e(inner), nullptr, &amp);
  EXPECT_NEAR(amp, 2 / M_PI, 0.02);
  const cv::Mat k = MotionBlurKernel(L, 30);
  EXPECT_NEAR(cv::sum(k)[0], 1.0, 1e-6);
}

TEST(SensorEffects, EncodingAt12BitsWritesMultiplesOf16OnTheSameScale) {
  cv::Mat L(64, 64, CV_32FC1);
  for (int v = 0; v < 64; ++v)
    for (int u = 0; u < 64; ++u) L.at<float>(v, u) = float((v * 64 + u) / 4096.0 * 1.2);  // 0..1.2 (clips)
  SensorEncoding e;
  e.read_noise_dn = 1.0;
  e.noise_key = 99;
  const cv::Mat a8 = EncodeSensor(L, e);
  e.bits = 12;
  const cv::Mat a12 = EncodeSensor(L, e);
  ASSERT_EQ(a8.type(), CV_8UC1);
  ASSERT_EQ(a12.type(), CV_16UC1);
  long off = 0;
  double max_diff = 0;
  for (int v = 0; v < 64; ++v)
    for (int u = 0; u < 64; ++u) {
      const int x = a12.at<uint16_t>(v, u);
      if (x % 16) ++off;
      // Same signal at both depths: the same fraction of full scale, within the noise
      // (the same deviates: only rounding differs, < 0.5 DN of each depth).
      max_diff = std::max(max_diff, std::fabs((x / 16) / 4095.0 * 255.0 - a8.at<uint8_t>(v, u)));
    }
  EXPECT_EQ(off, 0);
  EXPECT_LT(max_diff, 1.0);
  double hi = 0;
  cv::minMaxLoc(a12, nullptr, &hi);
  EXPECT_EQ(hi, 4095.0 * 16);  // saturation is the top code
}

TEST(SensorEffects, BayerRoundTripOfAFlatGreyIsTheSameGrey) {
  for (int grey : {20, 95, 200}) {
    for (auto wb : {std::pair{1.0, 1.0}, std::pair{1.8, 1.5}, std::pair{2.4, 1.2}}) {
      const cv::Mat img(40, 50, CV_8UC1, cv::Scalar(grey));
      const cv::Mat out = BayerRoundTrip(img, 8, wb.first, wb.second);
      ASSERT_EQ(out.type(), CV_8UC1);
      EXPECT_LE(cv::norm(out, img, cv::NORM_INF), 1.0) << grey << " wb " << wb.first << " " << wb.second;
      const cv::Mat img16(40, 50, CV_16UC1, cv::Scalar(grey * 16 * 16));  // 12 bits
      const cv::Mat out16 = BayerRoundTrip(img16, 12, wb.first, wb.second);
      ASSERT_EQ(out16.type(), CV_16UC1);
      EXPECT_LE(cv::norm(out16, img16, cv::NORM_INF), 16.0);
    }
  }
  // At an edge the mosaic's missing samples are interpolated: artefacts appear next to it.
  cv::Mat edge(40, 40, CV_8UC1, cv::Scalar(40));
  edge(cv::Rect(20, 0, 20, 40)).setTo(200);
  const cv::Mat out = BayerRoundTrip(edge, 8, 1.8, 1.5);
  EXPECT_GT(cv::countNonZero(out != edge), 20);
  EXPECT_EQ(cv::countNonZero(out(cv::Rect(4, 4, 12, 32)) != 40), 0);  // flat away from it
}

TEST(SensorEffects, JpegAtQuality90KeepsASmoothImage) {
  cv::Mat img(128, 160, CV_8UC1);
  for (int v = 0; v < img.rows; ++v)
    for (int u = 0; u < img.cols; ++u)
      img.at<uint8_t>(v, u) = cv::saturate_cast<uint8_t>(110 + 60 * std::sin(u / 13.0) * std::cos(v / 17.0) + 0.3 * u);
  const cv::Mat out = JpegRoundTrip(img, 90);
  ASSERT_EQ(out.size(), img.size());
  ASSERT_EQ(out.type(), CV_8UC1);
  EXPECT_GT(cv::PSNR(img, out), 35.0);
  EXPECT_GT(cv::countNonZero(out != img), 0);
}

TEST(SensorEffects, SprayCoversTheRequestedFractionOfPixels) {
  cv::Mat L(400, 500, CV_32FC1, cv::Scalar(0.f));
  AddSprayDrops(&L, 0.01, 17);
  // A pixel is covered where the drop's profile is above one half (inside its radius), i.e.
  // above half the dimmest peak; overlaps only lower the count.
  const double covered = cv::countNonZero(L > 0.15) / double(L.total());
  EXPECT_GT(covered, 0.005);
  EXPECT_LT(covered, 0.02);
  double hi = 0;
  cv::minMaxLoc(L, nullptr, &hi);
  EXPECT_LE(hi, 3 * 1.5);  // peaks <= 1.5 (a few overlap)
  cv::Mat other(400, 500, CV_32FC1, cv::Scalar(0.f));
  AddSprayDrops(&other, 0.01, 18);
  EXPECT_GT(cv::countNonZero(cv::abs(L - other) > 0.1), 0.5 * covered * L.total());  // other drops
  cv::Mat none(40, 40, CV_32FC1, cv::Scalar(0.f));
  AddSprayDrops(&none, 0.0, 17);
  EXPECT_EQ(cv::countNonZero(none), 0);
}

// Renders cam0 and cam1 of frame 0 at t = 0.
std::pair<cv::Mat, cv::Mat> RenderPair(const Scene& s, double* exposure = nullptr) {
  const SceneGeometry g = BuildSceneGeometry(s);
  SeaSurface sea(s.sea);
  sea.SetTime(0.0);
  StereoRenderer r(s, g, ComputeRectification(g.rig));
  auto pair = std::make_pair(r.Render(&sea, 0, 0, 0.0), r.Render(&sea, 1, 0, 0.0));
  if (exposure) *exposure = r.exposure();
  return pair;
}

TEST(SensorEffects, ExplicitDefaultsRenderTheSameImages) {
  const Scene base = testing::ScaledScene("A1", 0.2);
  const nlohmann::json j = {
      {"light", {{"sky", "clear"}, {"turbidity", 0.0}, {"spray_density", 0.0}}},
      {"sensor",
       {{"defocus_px", {0.0, 0.0}}, {"motion_blur_px", 0.0}, {"motion_blur_deg", 0.0}, {"gain1", 1.0},
        {"gamma1", 0.0}, {"bits", 8}, {"jpeg_quality", 0}, {"bayer", false},
        {"white_balance", {{1.0, 1.0}, {1.0, 1.0}}}}}};
  const Scene explicit_defaults = SceneFromJson(j, base);
  const auto a = RenderPair(base), b = RenderPair(explicit_defaults);
  EXPECT_EQ(cv::countNonZero(a.first != b.first), 0);
  EXPECT_EQ(cv::countNonZero(a.second != b.second), 0);
  // The written scene reads back to the same values.
  const Scene round = SceneFromJson(SceneToJson(explicit_defaults));
  EXPECT_EQ(SceneToJson(round), SceneToJson(explicit_defaults));
}

TEST(SensorEffects, Gain1ScalesCam1sLinearSignal) {
  Scene s = testing::ScaledScene("A1", 0.2);
  s.sensor.gamma = 1.0;  // DN proportional to the signal
  s.sensor.read_noise_dn = 0;
  s.sensor.vignetting = 0;
  s.sensor.bits = 16;    // quantization 1 / 65535 of full scale
  double e1 = 0, e2 = 0;
  const auto a = RenderPair(s, &e1);
  s.sensor.gain1 = 0.8;
  const auto b = RenderPair(s, &e2);
  EXPECT_EQ(e1, e2);  // auto exposure comes from cam0
  EXPECT_EQ(cv::countNonZero(a.first != b.first), 0);
  const cv::Rect region(s.region.u0, s.region.v0, s.region.u1 - s.region.u0, s.region.v1 - s.region.v0);
  auto median = [&](const cv::Mat& m) {
    const cv::Mat sub = m(region);
    std::vector<uint16_t> x(sub.begin<uint16_t>(), sub.end<uint16_t>());
    std::nth_element(x.begin(), x.begin() + x.size() / 2, x.end());
    return double(x[x.size() / 2]);
  };
  // Shot noise of ~1.5% per pixel moves a median over ~26000 pixels by < 0.1%.
  EXPECT_NEAR(median(b.second) / median(a.second), 0.8, 0.004);
}

TEST(SensorEffects, SkyModels) {
  Scene s = testing::ScaledScene("A1", 0.1);
  const SceneGeometry g = BuildSceneGeometry(s);
  const Rectification rect = ComputeRectification(g.rig);
  s.light.sky = "uniform";
  StereoRenderer uniform(s, g, rect);
  s.light.sky = "overcast";
  StereoRenderer overcast(s, g, rect);
  s.light.sky = "clear";
  s.light.cloud_cover = 0;
  StereoRenderer clear(s, g, rect);
  const double el = s.light.sun_elevation_deg * M_PI / 180, az = s.light.sun_azimuth_deg * M_PI / 180;
  const Eigen::Vector3d sun(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int k = 0; k < 200; ++k) {
    Eigen::Vector3d r(U(rng), U(rng), std::fabs(U(rng)));
    r.normalize();
    EXPECT_EQ(uniform.SkyRadiance(r), 1.0);
    EXPECT_NEAR(overcast.SkyRadiance(r), 1 + 2 * r.z(), 1e-12);  // (1 + 2 sin elevation), horizon 1
  }
  EXPECT_NEAR(overcast.SkyRadiance(Eigen::Vector3d(1, 0, 0)), 1.0, 1e-12);
  EXPECT_NEAR(overcast.SkyRadiance(Eigen::Vector3d(0, 0, 1)), 3.0, 1e-12);  // CIE overcast: zenith 3x horizon
  EXPECT_NEAR(overcast.SkyRadiance(sun), 1 + 2 * std::sin(el), 1e-12);      // no sun, no aureole
  // The clear sky has the sun's aureole (+0.8 at the sun) on its gradient.
  const Eigen::Vector3d anti(-sun.x(), -sun.y(), sun.z());
  EXPECT_NEAR(clear.SkyRadiance(sun) - clear.SkyRadiance(anti), 0.8, 0.01);
}

TEST(SensorEffects, TurbidWaterIsBrighterAndPatchy) {
  double sum = 0, sum2 = 0, lo = 1, hi = 0, near = 0;
  const int n = 4000;
  for (int k = 0; k < n; ++k) {
    const double x = (k % 80) * 7.3 - 200, y = (k / 80) * 6.1 - 150;
    const double p = TurbidityPatch(x, y, 7);
    sum += p, sum2 += p * p, lo = std::min(lo, p), hi = std::max(hi, p);
    near = std::max(near, std::fabs(p - TurbidityPatch(x + 0.05, y + 0.05, 7)));
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_GE(lo, 0.0);
  EXPECT_LE(hi, 1.0);
  EXPECT_NEAR(mean, 0.5, 0.06);
  EXPECT_GT(sd, 0.08);   // patchy
  EXPECT_LT(near, 0.03); // smooth at 7 cm (features of ~10 m)
  // Rendered: with turbidity 0.5 the water is brighter (factor 1.5 on the upwelling part).
  Scene s = testing::ScaledScene("A1", 0.2);
  s.sensor.auto_exposure = false;
  s.sensor.exposure = 2.0;
  const auto a = RenderPair(s);
  s.light.turbidity = 0.5;
  const auto b = RenderPair(s);
  const cv::Rect region(s.region.u0, s.region.v0, s.region.u1 - s.region.u0, s.region.v1 - s.region.v0);
  EXPECT_GT(cv::mean(b.first(region))[0], cv::mean(a.first(region))[0] + 2);
}

TEST(SensorEffects, RenderedVariationsAndTheirChecks) {
  Scene s = testing::ScaledScene("A1", 0.2);
  s.light.spray_density = 0.01;
  s.sensor.defocus_px = {0.0, 1.5};
  s.sensor.motion_blur_px = 3;
  s.sensor.bits = 12;
  s.sensor.bayer = true;
  s.sensor.white_balance = {{1.8, 1.5}, {1.7, 1.6}};
  s.Check();
  const auto a = RenderPair(s);
  ASSERT_EQ(a.first.type(), CV_16UC1);
  long off = 0;
  for (auto it = a.second.begin<uint16_t>(); it != a.second.end<uint16_t>(); ++it) off += (*it % 16) != 0;
  EXPECT_EQ(off, 0);
  // Defocus of cam1 only: cam1 is smoother than cam0 (less high-frequency energy).
  cv::Mat l0, l1;
  cv::Laplacian(a.first, l0, CV_32F);
  cv::Laplacian(a.second, l1, CV_32F);
  EXPECT_LT(Variance(l1), 0.7 * Variance(l0));

  auto message = [](Scene x) {
    try {
      x.Check();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  Scene bad = testing::ScaledScene("A1", 0.2);
  bad.sensor.bits = 9;
  EXPECT_NE(message(bad).find("scene.sensor.bits: must be 8, 10, 12 or 16, got 9"), std::string::npos) << message(bad);
  bad = testing::ScaledScene("A1", 0.2);
  bad.sensor.bits = 12;
  bad.sensor.jpeg_quality = 90;
  EXPECT_NE(message(bad).find("jpeg_quality"), std::string::npos);
  EXPECT_NE(message(bad).find("sensor.bits"), std::string::npos);
  bad = testing::ScaledScene("A1", 0.2);
  bad.light.sky = "cloudy";
  EXPECT_NE(message(bad).find("scene.light.sky"), std::string::npos);
  bad = testing::ScaledScene("A1", 0.2);
  bad.light.spray_density = 0.1;
  EXPECT_NE(message(bad).find("scene.light.spray_density"), std::string::npos);
  bad = testing::ScaledScene("A1", 0.2);
  bad.sensor.white_balance = {{1.0, 1.0}};
  EXPECT_NE(message(bad).find("scene.sensor.white_balance"), std::string::npos);
  bad = testing::ScaledScene("A1", 0.2);
  bad.sensor.gamma1 = 0.2;
  EXPECT_NE(message(bad).find("scene.sensor.gamma1"), std::string::npos);
  EXPECT_THROW(SceneFromJson({{"sensor", {{"defocus_px", {1.0}}}}}), Error);
}

}  // namespace
}  // namespace whvs
