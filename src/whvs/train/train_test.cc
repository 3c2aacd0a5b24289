// Tests of the WHVS-Net training data and loop on a tiny hand-made "synth run": a smoothed
// random texture and its copy shifted by a known disparity (exact integer shift, so every
// crop can be checked pixel by pixel), and a tiny network.
#include <gtest/gtest.h>

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <fstream>
#include <iterator>
#include <random>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "whvs/camera/wass_calibration.h"
#include "whvs/core/test_support.h"
#include "whvs/io/pfm.h"
#include "whvs/model/loss.h"
#include "whvs/model/weights_file.h"
#include "whvs/train/trainer.h"

namespace whvs::train {
namespace {
namespace fs = std::filesystem;

constexpr int kW = 192, kH = 96;

// Left pixel u matches right pixel u - d(v), d(v) = 30 + v / 8 (integer, growing downwards
// like a sea seen from above: far field on top).
int TrueDisparity(int v) { return 30 + v / 8; }

fs::path MakeRun(const fs::path& dir, int frames, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> u8(0, 255);
  for (const char* d : {"rectified/cam0", "rectified/cam1", "gt/disparity", "gt/valid", "config"})
    fs::create_directories(dir / d);
  for (int f = 0; f < frames; ++f) {
    cv::Mat tex(kH, kW + 64, CV_8UC1);
    for (int v = 0; v < tex.rows; ++v)
      for (int u = 0; u < tex.cols; ++u) tex.at<uint8_t>(v, u) = static_cast<uint8_t>(u8(rng));
    cv::GaussianBlur(tex, tex, cv::Size(0, 0), 1.0);
    cv::normalize(tex, tex, 0, 255, cv::NORM_MINMAX);
    cv::Mat left(kH, kW, CV_8UC1), right(kH, kW, CV_8UC1), disp(kH, kW, CV_32FC1), valid(kH, kW, CV_8UC1);
    for (int v = 0; v < kH; ++v) {
      const int d = TrueDisparity(v);
      for (int u = 0; u < kW; ++u) {
        left.at<uint8_t>(v, u) = tex.at<uint8_t>(v, u + 64);
        right.at<uint8_t>(v, u) = tex.at<uint8_t>(v, std::min(u + 64 + d, kW + 63));
        const bool ok = u - d >= 0;
        disp.at<float>(v, u) = ok ? static_cast<float>(d) : NAN;
        valid.at<uint8_t>(v, u) = ok ? 255 : 0;
      }
    }
    char name[16];
    std::snprintf(name, sizeof name, "%06d", f);
    cv::imwrite((dir / "rectified/cam0" / (std::string(name) + ".png")).string(), left);
    cv::imwrite((dir / "rectified/cam1" / (std::string(name) + ".png")).string(), right);
    cv::imwrite((dir / "gt/valid" / (std::string(name) + ".png")).string(), valid);
    WritePfm(dir / "gt/disparity" / (std::string(name) + ".pfm"), disp);
  }
  Eigen::MatrixXd R = Eigen::Matrix3d::Identity(), T(3, 1);
  T << -2.0, 0.0, 0.0;
  WriteOpenCvMatrix(dir / "config/ext_R.xml", "ext_R", R);
  WriteOpenCvMatrix(dir / "config/ext_T.xml", "ext_T", T);
  return dir;
}

// A "whvs reconstruct --write-rectified" run without ground truth: rectified/left|right|mask
// and config/, W x H textured pairs with the disparity d(v) = 20 + v / 16 and the mask zero on
// the left quarter.
fs::path MakeUnlabeledRun(const fs::path& dir, int frames, uint64_t seed, int W = 640, int H = 320) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> u8(0, 255);
  for (const char* d : {"rectified/left", "rectified/right", "rectified/mask", "config"}) fs::create_directories(dir / d);
  for (int f = 0; f < frames; ++f) {
    cv::Mat tex(H, W + 64, CV_8UC1);
    for (int v = 0; v < tex.rows; ++v)
      for (int u = 0; u < tex.cols; ++u) tex.at<uint8_t>(v, u) = static_cast<uint8_t>(u8(rng));
    cv::GaussianBlur(tex, tex, cv::Size(0, 0), 1.5);
    cv::normalize(tex, tex, 1, 255, cv::NORM_MINMAX);
    cv::Mat left(H, W, CV_8UC1), right(H, W, CV_8UC1), mask(H, W, CV_8UC1, cv::Scalar(255));
    mask.colRange(0, W / 4).setTo(0);
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) {
        left.at<uint8_t>(v, u) = tex.at<uint8_t>(v, u + 64);
        right.at<uint8_t>(v, u) = tex.at<uint8_t>(v, std::min(u + 64 + 20 + v / 16, W + 63));
      }
    char name[16];
    std::snprintf(name, sizeof name, "%06d.png", f);
    cv::imwrite((dir / "rectified/left" / name).string(), left);
    cv::imwrite((dir / "rectified/right" / name).string(), right);
    cv::imwrite((dir / "rectified/mask" / name).string(), mask);
  }
  Eigen::MatrixXd R = Eigen::Matrix3d::Identity(), T(3, 1);
  T << -1.0, 0.0, 0.0;
  WriteOpenCvMatrix(dir / "config/ext_R.xml", "ext_R", R);
  WriteOpenCvMatrix(dir / "config/ext_T.xml", "ext_T", T);
  return dir;
}

TEST(TrainTest, UnlabeledPairsLoadWithTheirPlaneAndMask) {
  const fs::path root = testing::TestDir();
  MakeUnlabeledRun(root / "real" / "run_a", 2, 3);
  const auto frames = LoadUnlabeledFrames({root / "real"});
  ASSERT_EQ(frames.size(), 2u);
  const StereoFrame& f = frames[0];
  EXPECT_FALSE(f.labeled);
  EXPECT_EQ(f.name, "run_a/000000");
  // The plane estimated from the pair: d = 20 + v / 16 to a fraction of a pixel over the image.
  for (int v : {0, 160, 319})
    for (int u : {200, 600}) EXPECT_NEAR(f.plane.At(u, v), 20 + v / 16.0, 0.75) << u << ", " << v;
  EXPECT_EQ(cv::countNonZero(f.valid.colRange(0, 160)), 0);  // the mask
  EXPECT_EQ(cv::countNonZero(f.valid.colRange(160, 640)), 480 * 320);
  // Crops: the usable pixels as `valid`, no target.
  CropOptions co;
  co.height = 64, co.width = 128, co.residual_margin = 8, co.min_valid = 0.9;
  std::mt19937_64 rng(5);
  const Batch b = SampleBatch(frames, 4, co, rng);
  EXPECT_GT(b.valid.mean().item<double>(), 0.9);
  EXPECT_EQ(b.disparity.abs().max().item<double>(), 0.0);
  // The right crop is warped by the plane less the margin: the residual is ~8 px.
  const DisparityPlane& base = b.base[0];
  EXPECT_NEAR(base.At(300, 100) - f.plane.At(300, 100), -8.0, co.plane_jitter + 1e-6);
}

// Triplets of the temporal term: three consecutive numbers of one run, no gap, no run change.
TEST(TrainTest, TemporalCentresAreFramesWithBothNeighbours) {
  std::vector<StereoFrame> f;
  for (auto [run, index] : std::vector<std::pair<std::string, long>>{
           {"a", 0}, {"a", 1}, {"a", 2}, {"a", 3}, {"a", 5}, {"a", 6}, {"b", 7}, {"b", 8}, {"b", 9}, {"c", -1}}) {
    StereoFrame x;
    x.labeled = false, x.run = run, x.index = index;
    x.left = cv::Mat(4, 8, CV_8UC1);
    f.push_back(x);
  }
  EXPECT_EQ(TemporalCentres(f), (std::vector<int>{1, 2, 7}));
  f[3].left = cv::Mat(4, 9, CV_8UC1);  // frame a/3 of another size: a/2 has no next frame of its size
  EXPECT_EQ(TemporalCentres(f), (std::vector<int>{1, 7}));
}

TEST(TrainTest, UnlabeledFoldersWithoutPairsAreNamed) {
  const fs::path root = testing::TestDir();
  fs::create_directories(root / "empty");
  testing::ExpectError([&] { LoadUnlabeledFrames({root / "empty"}); },
                       {(root / "empty").string(), "no rectified pairs", "--write-rectified"});
  testing::ExpectError([&] { LoadUnlabeledFrames({root / "missing"}); }, {(root / "missing").string(), "not a folder"});
  MakeUnlabeledRun(root / "lonely", 1, 4);
  fs::remove(root / "lonely/rectified/right/000000.png");
  testing::ExpectError([&] { LoadUnlabeledFrames({root / "lonely"}); },
                       {(root / "lonely/rectified/right/000000.png").string(), "not found"});
  MakeUnlabeledRun(root / "sizes", 1, 4);
  cv::imwrite((root / "sizes/rectified/right/000000.png").string(), cv::Mat(100, 100, CV_8UC1, cv::Scalar(9)));
  testing::ExpectError([&] { LoadUnlabeledFrames({root / "sizes"}); },
                       {(root / "sizes/rectified/right/000000.png").string(), "100x100", "640x320"});
  MakeUnlabeledRun(root / "flat", 1, 4);
  const cv::Mat grey(320, 640, CV_8UC1, cv::Scalar(120));
  cv::imwrite((root / "flat/rectified/left/000000.png").string(), grey);
  cv::imwrite((root / "flat/rectified/right/000000.png").string(), grey);
  testing::ExpectError([&] { LoadUnlabeledFrames({root / "flat"}); },
                       {(root / "flat/rectified/left/000000.png").string(), "sea-plane disparity cannot be estimated"});
}

model::WhvsNetOptions TinyNet() {
  return model::WhvsNetOptions().num_scales(2).reference_channels({32, 48}).decoder_hidden(24).attention_key_dim(8);
}

// Training on root/train, validation on root/val: 32 x 96 crops, the tiny network, one thread.
TrainOptions TinyTraining(const fs::path& root, int batch, double lr, int64_t warmup) {
  TrainOptions o;
  o.data = {root / "train"};
  o.val = {root / "val"};
  o.crop.height = 32;
  o.crop.width = 96;
  o.crop.residual_margin = 8;
  o.batch = batch;
  o.net = TinyNet();
  o.lr = lr;
  o.warmup = warmup;
  o.val_every = 1000;
  o.threads = 1;
  return o;
}

TEST(TrainTest, LoadsRunsAndRejectsBadFolders) {
  const fs::path root = testing::TestDir();
  MakeRun(root / "set" / "run_000", 2, 1);
  MakeRun(root / "set" / "run_001", 1, 2);
  const auto frames = LoadStereoFrames({root / "set"});
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[0].name, "run_000/000000");
  EXPECT_FLOAT_EQ(frames[0].disparity_min, 30.f);
  EXPECT_FLOAT_EQ(frames[0].disparity_max, static_cast<float>(TrueDisparity(kH - 1)));
  ASSERT_EQ(frames[0].extrinsics.size(), 12u);
  EXPECT_FLOAT_EQ(frames[0].extrinsics[9], -2.f);
  testing::ExpectError([&] { LoadStereoFrames({root / "nope"}); }, {"nope", "not a folder"});
  fs::create_directories(root / "empty");
  testing::ExpectError([&] { LoadStereoFrames({root / "empty"}); }, {"empty", "no whvs synth run"});
  fs::remove(root / "set/run_001/rectified/cam1/000000.png");
  testing::ExpectError([&] { LoadStereoFrames({root / "set"}); }, {"run_001/rectified/cam1/000000.png", "not found"});
  std::ofstream(root / "set/run_001/rectified/cam1/000000.png") << "not a PNG";
  testing::ExpectError([&] { LoadStereoFrames({root / "set"}); }, {"run_001/rectified/cam1/000000.png", "cannot read"});
}

// The residual disparity of a crop is d' = (d - base) / (1 - a) for the plane `base` the right
// view is warped by. With a constant integer plane the warp is an exact shift, so the right
// crop really holds the match: right_crop(x - d') == left_crop(x), exactly.
TEST(TrainTest, CropsCarryTheResidualDisparity) {
  const fs::path root = testing::TestDir();
  const auto frames = LoadStereoFrames({MakeRun(root / "run", 1, 3)});
  CropOptions o;
  o.height = 32;
  o.width = 96;
  for (int shift : {0, 17, 29}) {
    const Batch b = FixedCrop(frames[0], 80, 40, DisparityPlane{0, 0, double(shift)}, o);
    const auto l0 = b.left[0][0], r0 = b.right[0][0], d0 = b.disparity[0][0], v0 = b.valid[0][0];
    auto L = l0.accessor<float, 2>();
    auto R = r0.accessor<float, 2>();
    auto D = d0.accessor<float, 2>();
    auto V = v0.accessor<float, 2>();
    long checked = 0;
    for (int y = 0; y < o.height; ++y)
      for (int x = 0; x < o.width; ++x) {
        ASSERT_EQ(V[y][x], 1.f);
        const int d = static_cast<int>(D[y][x]);
        ASSERT_EQ(d, TrueDisparity(40 + y) - shift);
        if (x - d >= 0) {
          ASSERT_EQ(R[y][x - d], L[y][x]);
          ++checked;
        }
      }
    EXPECT_GT(checked, o.height * o.width / 2);
  }
  // A slanted plane: the target is the residual of the true disparity to it.
  const DisparityPlane slant{0.02, 0.1, 20};
  const Batch s = FixedCrop(frames[0], 80, 40, slant, o);
  const auto s00 = s.disparity[0][0];
  auto D = s00.accessor<float, 2>();
  for (int y = 0; y < o.height; y += 5)
    for (int x = 0; x < o.width; x += 7)
      ASSERT_NEAR(D[y][x], (TrueDisparity(40 + y) - slant.At(80 + x, 40 + y)) / 0.98, 1e-4) << x << "," << y;
  // Random crops: the frame's plane (d = 30 + v / 8 to within half a px) less the margin, its
  // offset jittered by +-plane_jitter: residuals within [m - jitter - 1, m + jitter + 1].
  std::mt19937_64 rng(5);
  o.residual_margin = 8, o.plane_jitter = 3;
  const Batch b = SampleBatch(frames, 6, o, rng);
  for (int k = 0; k < 6; ++k) {
    const auto valid = b.valid[k] > 0.5f;
    const auto r = b.disparity[k].masked_select(valid);
    ASSERT_GT(r.numel(), 0);
    EXPECT_GE(r.min().item<float>(), 8.f - 3.f - 1.f) << k;
    EXPECT_LE(r.max().item<float>(), 8.f + 3.f + 1.f) << k;
  }
  EXPECT_GE(b.valid.mean().item<double>(), o.min_valid);
}

// Occlusion augmentation: each view gets its own occluders painted with its own grey value,
// every other pixel and the ground truth are those of the clean crop, and the occluded
// fractions follow the drawn ratios (uniform in [0.02, max]: mean 0.16 for max 0.3).
// FixedCrop's 32 x 96 crop at (80, 40), right view shifted by 20 px, with the occluders of `seed` (painted, or
// filled when `smooth`), and those occluders redrawn in FixedCrop's order: left mask, left
// grey, right mask, right grey.
Batch OccludedCrop(const StereoFrame& f, const CropOptions& o, int64_t seed, bool smooth, cv::Mat m[2], int grey[2]) {
  Batch b = FixedCrop(f, 80, 40, DisparityPlane{0, 0, 20}, o, seed, smooth);
  std::mt19937_64 rng(static_cast<uint64_t>(seed));
  for (int k = 0; k < 2; ++k) {
    m[k] = DrawCropOcclusion(o, rng);
    grey[k] = std::uniform_int_distribution<int>(o.occlusion_dn_low, o.occlusion_dn_high)(rng);
  }
  return b;
}

CropOptions SmallCrop() {
  CropOptions o;
  o.height = 32;
  o.width = 96;
  return o;
}

TEST(TrainTest, OcclusionAugmentationPaintsEachViewAndKeepsTheTruth) {
  const fs::path root = testing::TestDir();
  const auto frames = LoadStereoFrames({MakeRun(root / "run", 1, 4)});
  const CropOptions o = SmallCrop();
  const Batch clean = FixedCrop(frames[0], 80, 40, DisparityPlane{0, 0, 20}, o);
  long painted[2] = {0, 0};
  for (int64_t seed : {1000, 1001, 1002, 1003, 1004, 1005}) {
    cv::Mat m[2];
    int fill[2];
    const Batch b = OccludedCrop(frames[0], o, seed, false, m, fill);
    EXPECT_TRUE(torch::equal(b.disparity, clean.disparity));
    EXPECT_TRUE(torch::equal(b.valid, clean.valid));
    for (int k = 0; k < 2; ++k) ASSERT_EQ(m[k].size(), cv::Size(o.width, o.height));
    const torch::Tensor views[2][2] = {{b.left, clean.left}, {b.right, clean.right}};
    for (int k = 0; k < 2; ++k) {
      const torch::Tensor g0 = views[k][0][0][0], r0 = views[k][1][0][0];
      auto got = g0.accessor<float, 2>();
      auto ref = r0.accessor<float, 2>();
      for (int y = 0; y < o.height; ++y)
        for (int x = 0; x < o.width; ++x) {
          if (m[k].at<uint8_t>(y, x)) {
            ASSERT_FLOAT_EQ(got[y][x], fill[k] / 255.f * 2.f - 1.f);
            ++painted[k];
          } else {
            ASSERT_EQ(got[y][x], ref[y][x]);
          }
        }
    }
    EXPECT_FALSE(std::equal(m[0].begin<uint8_t>(), m[0].end<uint8_t>(), m[1].begin<uint8_t>()));
  }
  EXPECT_GT(painted[0], 0);
  EXPECT_GT(painted[1], 0);
  // Ratios: speckles drawn on the crop hit their ratio; over many crops the occluded fraction
  // averages the mean ratio (blob windows too, to their sampling error).
  std::mt19937_64 rng(9);
  double sum = 0;
  const int n = 400;
  for (int i = 0; i < n; ++i) {
    const cv::Mat m = DrawCropOcclusion(o, rng);
    const double r = cv::countNonZero(m) / double(m.total());
    EXPECT_LE(r, 1.0);
    sum += r;
  }
  EXPECT_NEAR(sum / n, 0.5 * (0.02 + o.occlusion_max_ratio), 0.04);
  // Off by default: SampleBatch draws no occluders (a clean crop's pixels).
  EXPECT_EQ(CropOptions().occlusion_probability, 0.0);
}

// Filled occluders (--occlusion-fill): the same masks, each view's occluded pixels replaced by
// the smooth fill of the pixels around them (inference's --mask-fill), the rest and the truth
// unchanged; the fill lies within the range of the kept pixels (it is a low-pass of them) and
// is not the painted grey.
TEST(TrainTest, FilledOccludersKeepTheRestAndStayInRange) {
  const fs::path root = testing::TestDir();
  const auto frames = LoadStereoFrames({MakeRun(root / "run", 1, 4)});
  const CropOptions o = SmallCrop();
  const Batch clean = FixedCrop(frames[0], 80, 40, DisparityPlane{0, 0, 20}, o);
  long filled = 0, unlike_paint = 0;
  for (int64_t seed : {1000, 1001, 1002}) {
    cv::Mat m[2];
    int paint[2];
    const Batch b = OccludedCrop(frames[0], o, seed, true, m, paint);
    EXPECT_TRUE(torch::equal(b.disparity, clean.disparity));
    EXPECT_TRUE(torch::equal(b.valid, clean.valid));
    const torch::Tensor views[2][2] = {{b.left, clean.left}, {b.right, clean.right}};
    for (int k = 0; k < 2; ++k) {
      const torch::Tensor g0 = views[k][0][0][0], r0 = views[k][1][0][0];
      auto got = g0.accessor<float, 2>();
      auto ref = r0.accessor<float, 2>();
      float lo = 1e9f, hi = -1e9f;
      for (int y = 0; y < o.height; ++y)
        for (int x = 0; x < o.width; ++x)
          if (!m[k].at<uint8_t>(y, x)) lo = std::min(lo, ref[y][x]), hi = std::max(hi, ref[y][x]);
      for (int y = 0; y < o.height; ++y)
        for (int x = 0; x < o.width; ++x) {
          if (!m[k].at<uint8_t>(y, x)) {
            ASSERT_EQ(got[y][x], ref[y][x]);
            continue;
          }
          ++filled;
          ASSERT_GE(got[y][x], lo - 1e-6f);
          ASSERT_LE(got[y][x], hi + 1e-6f);
          if (std::abs(got[y][x] - (paint[k] / 255.f * 2.f - 1.f)) > 4.f / 255.f) ++unlike_paint;
        }
    }
  }
  ASSERT_GT(filled, 0);
  EXPECT_GT(unlike_paint, filled / 2);
}

TEST(TrainTest, LearningRateWarmsUpAndDecays) {
  TrainOptions o;
  o.lr = 1e-3;
  o.warmup = 100;
  o.steps = 1100;
  o.lr_final_fraction = 0.1;
  EXPECT_NEAR(LearningRate(o, 0), 1e-5, 1e-12);
  EXPECT_NEAR(LearningRate(o, 50), 1e-3 * (0.01 + 0.99 * 0.5), 1e-12);
  EXPECT_NEAR(LearningRate(o, 100), 1e-3, 1e-12);
  EXPECT_NEAR(LearningRate(o, 600), 1e-3 * (0.1 + 0.9 * 0.5), 1e-12);
  EXPECT_NEAR(LearningRate(o, 1100), 1e-4, 1e-12);
}

// Deep supervision: with the truth at every scale exactly the pooled truth / factor, a network
// output equal to it has zero loss; an output off by 1 px everywhere has the row-weighted mean 1.
TEST(TrainTest, LossIsZeroForThePooledTruth) {
  TrainOptions o;
  Batch b;
  b.disparity = torch::full({1, 1, 32, 64}, 24.0);
  b.valid = torch::ones({1, 1, 32, 64});
  model::WhvsNetOutput out;
  out.disparity = b.disparity.clone();
  for (int s = 0; s < 2; ++s) {
    const double f = 8 << s;
    out.d_match.push_back(torch::full({1, 1, 32 / (8 << s), 64 / (8 << s)}, 24.0 / f));
    out.d_decoded.push_back(out.d_match.back().clone());
  }
  double epe = -1;
  EXPECT_NEAR(TrainingLoss(out, b, o, &epe).item<double>(), 0.0, 1e-6);
  EXPECT_NEAR(epe, 0.0, 1e-9);
  for (auto& t : out.d_decoded) t = t + 1;
  for (auto& t : out.d_match) t = t + 1;
  out.disparity = out.disparity + 1;
  // Each term is (1/|Ω|) Σ ω |error| with |error| = 1: the mean row weight of its scale.
  auto mean_w = [&](int64_t rows) { return model::RowWeights(rows, o.loss_alpha, o.loss_beta, true).mean().item<double>(); };
  const double expected = mean_w(32) + (o.w_decoded + o.w_match) * (mean_w(4) + mean_w(2));
  EXPECT_NEAR(TrainingLoss(out, b, o, &epe).item<double>(), expected, 1e-5);
  EXPECT_NEAR(epe, 1.0, 1e-6);
}

// A run stopped at step 6 and resumed to 10 ends
// with exactly the weights of an uninterrupted 10-step run; bad options are rejected.
TEST(TrainTest, TrainsCheckpointsAndResumesExactly) {
  const fs::path root = testing::TestDir();
  MakeRun(root / "train" / "run_000", 2, 7);
  MakeRun(root / "val" / "run_000", 1, 8);
  TrainOptions o = TinyTraining(root, 2, 1e-3, 2);
  o.log_every = 5;
  o.val_crops_per_frame = 2;

  o.out = root / "full";
  o.steps = 10;
  const auto full = RunTraining(o);
  EXPECT_EQ(full.last_step, 10);
  EXPECT_TRUE(fs::exists(root / "full/checkpoint/model.pt"));
  EXPECT_TRUE(fs::exists(root / "full/best.pt"));
  EXPECT_TRUE(fs::exists(root / "full/log.csv"));

  o.out = root / "parts";
  o.stop_after = 6;  // the same schedule (steps = 10), stopped at 6 as an interrupted run would
  RunTraining(o);
  o.stop_after = 0;
  o.resume = true;
  const auto resumed = RunTraining(o);
  EXPECT_EQ(resumed.first_step, 6);
  EXPECT_EQ(resumed.last_step, 10);
  auto a = model::LoadWhvsNet((root / "full/checkpoint/model.pt").string());
  auto b = model::LoadWhvsNet((root / "parts/checkpoint/model.pt").string());
  auto pa = a->named_parameters(), pb = b->named_parameters();
  ASSERT_EQ(pa.size(), pb.size());
  double max_diff = 0;
  for (const auto& p : pa) max_diff = std::max(max_diff, (p.value() - pb[p.key()]).abs().max().item<double>());
  EXPECT_EQ(max_diff, 0.0);

  // Resuming with a changed option is refused, naming the option, both values and the file.
  o.lr = 5e-4;
  testing::ExpectError([&] { RunTraining(o); },
                       {"train: --resume: option train.lr differs (checkpoint 0.001, now 0.0005), set by --lr",
                        (root / "parts/checkpoint/state.json").string()});
  o.lr = 1e-3;
  o.resume = false;
  testing::ExpectError([&] { RunTraining(o); }, {"exists", "--resume"});
  o.crop.width = 100;
  o.out = root / "bad";
  testing::ExpectError([&] { RunTraining(o); }, {"--crop", "multiples of 16"});
}

// Reads a file whole.
std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// With --unlabeled, each step adds the self-supervised loss of the unlabeled crops (with the
// left-right and temporal terms on): the log and the records say so, and the run resumes
// exactly as a supervised one.
TEST(TrainTest, TrainsWithUnlabeledPairsAndResumesExactly) {
  const fs::path root = testing::TestDir();
  MakeRun(root / "train" / "run_000", 2, 7);
  MakeRun(root / "val" / "run_000", 1, 8);
  MakeUnlabeledRun(root / "real" / "run_a", 3, 9);
  TrainOptions o = TinyTraining(root, 2, 1e-3, 2);
  o.unlabeled = {root / "real"};
  o.w_left_right = 0.1;
  o.w_temporal = 0.1;
  o.log_every = 2;
  o.val_crops_per_frame = 2;
  o.steps = 6;
  o.out = root / "full";
  EXPECT_EQ(RunTraining(o).last_step, 6);
  std::ifstream log(root / "full/log.csv");
  std::string header, line;
  std::getline(log, header);
  EXPECT_EQ(header, "step,lr,loss,train_epe,val_epe,val_bad1,val_far_epe,unlabeled_photometric,"
                    "unlabeled_smoothness,unlabeled_left_right,unlabeled_temporal,seconds");
  int lines = 0;
  while (std::getline(log, line)) {
    ++lines;
    std::vector<double> v;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) v.push_back(c.empty() ? NAN : std::stod(c));
    ASSERT_EQ(v.size(), 12u) << line;
    EXPECT_GT(v[7], 0.0) << line;  // photometric (1 - ZNCC) / 2 of a network that has not learnt these pairs
    EXPECT_LT(v[7], 1.0) << line;
    EXPECT_GE(v[8], 0.0) << line;
    // Left-right and temporal terms: at least the 0.01 px floor, below the 3 px cut.
    EXPECT_GE(v[9], 0.01) << line;
    EXPECT_LT(v[9], 3.0) << line;
    EXPECT_GE(v[10], 0.01) << line;
    EXPECT_LT(v[10], 3.0) << line;
  }
  EXPECT_EQ(lines, 3);
  const auto rec = nlohmann::json::parse(Slurp(root / "full/train.json"));
  EXPECT_EQ(rec["unlabeled_frames"], 3);
  EXPECT_EQ(rec["temporal_triplets"], 1);  // frames 0, 1, 2 of one run
  EXPECT_EQ(rec["w_unlabeled"], 0.5);
  EXPECT_EQ(rec["settings"]["w_left_right"], 0.1);

  o.out = root / "parts";
  o.stop_after = 4;
  RunTraining(o);
  o.stop_after = 0;
  o.resume = true;
  EXPECT_EQ(RunTraining(o).first_step, 4);
  auto a = model::LoadWhvsNet((root / "full/checkpoint/model.pt").string());
  auto b = model::LoadWhvsNet((root / "parts/checkpoint/model.pt").string());
  double max_diff = 0;
  auto pb = b->named_parameters();
  for (const auto& p : a->named_parameters()) max_diff = std::max(max_diff, (p.value() - pb[p.key()]).abs().max().item<double>());
  EXPECT_EQ(max_diff, 0.0);
  // A changed weight is refused on resume, like every option.
  o.w_unlabeled = 2.0;
  testing::ExpectError([&] { RunTraining(o); }, {"train.w_unlabeled differs", "--w-unlabeled"});
  // The temporal term needs three frames in a row.
  MakeUnlabeledRun(root / "pairs" / "run_b", 2, 10);
  TrainOptions t = TinyTraining(root, 2, 1e-3, 2);
  t.unlabeled = {root / "pairs"};
  t.w_temporal = 0.1;
  t.out = root / "no_triplets";
  testing::ExpectError([&] { RunTraining(t); }, {"--w-temporal", "no three frames in a row"});
}


// Expects RunTraining(o) to throw a one-line whvs::Error containing every one of `parts`.
void ExpectOneLineError(const TrainOptions& o, std::initializer_list<std::string> parts) {
  testing::ExpectError([&] { RunTraining(o); }, parts);
  try {
    RunTraining(o);
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
  }
}

// --resume needs a checkpoint: a missing --out, or one without checkpoint/, is an error that
// says how to start a new run (and creates nothing).
TEST(TrainTest, ResumeWithoutACheckpointIsRefused) {
  const fs::path root = testing::TestDir();
  MakeRun(root / "train" / "run_000", 1, 7);
  TrainOptions o = TinyTraining(root, 1, 1e-3, 1);
  o.val.clear();
  o.steps = 2;
  o.resume = true;
  o.out = root / "missing";
  ExpectOneLineError(o, {"train: --resume: there is no checkpoint in " + o.out.string(), "does not exist",
                         "leave out --resume"});
  EXPECT_FALSE(fs::exists(o.out));
  o.out = root / "empty";
  fs::create_directories(o.out);
  ExpectOneLineError(o, {"train: --resume: there is no checkpoint in " + o.out.string(), "--overwrite"});
  EXPECT_TRUE(fs::is_empty(o.out));
}

// Options that differ from the checkpoint's are named, first ones first, with both values.
TEST(TrainTest, ResumeNamesTheOptionsThatDiffer) {
  const fs::path root = testing::TestDir();
  MakeRun(root / "train" / "run_000", 1, 7);
  TrainOptions o = TinyTraining(root, 1, 1e-3, 1);
  o.val.clear();
  o.steps = 4;
  o.stop_after = 1;
  o.out = root / "run";
  RunTraining(o);
  o.resume = true;
  o.stop_after = 0;
  o.batch = 2;
  o.net.attention_key_dim(4);
  o.crop.occlusion_probability = 0.5;
  const std::string state = (root / "run/checkpoint/state.json").string();
  ExpectOneLineError(o, {"option train.batch differs (checkpoint 1, now 2), set by --batch; ",
                         "option train.crop.occlusion differs (checkpoint not set, now {", "set by --occlusion; ",
                         "option train.net.attention_key_dim differs (checkpoint 8, now 4), set by --key-dim. ",
                         "Resume with the options of " + state});
  // --steps, --stop-after and the data folders may change.
  o.batch = 1;
  o.net.attention_key_dim(8);
  o.crop.occlusion_probability = 0;
  o.steps = 3;
  const auto s = RunTraining(o);
  EXPECT_EQ(s.first_step, 1);
  EXPECT_EQ(s.last_step, 3);
}

// Each damaged or missing checkpoint file is an error in one line naming it.
TEST(TrainTest, DamagedCheckpointFilesAreNamed) {
  const fs::path root = testing::TestDir();
  MakeRun(root / "train" / "run_000", 1, 7);
  TrainOptions o = TinyTraining(root, 1, 1e-3, 1);
  o.val.clear();
  o.steps = 3;
  o.stop_after = 1;
  o.out = root / "run";
  RunTraining(o);
  o.stop_after = 0;
  o.resume = true;
  const fs::path ckpt = root / "run/checkpoint";
  const fs::path good = root / "good";
  fs::copy(ckpt, good);
  auto restore = [&] {
    fs::remove_all(ckpt);
    fs::copy(good, ckpt);
  };
  auto truncate = [&](const char* name, size_t keep) {
    const std::string bytes = Slurp(ckpt / name);
    ASSERT_GT(bytes.size(), keep);
    std::ofstream(ckpt / name, std::ios::binary) << bytes.substr(0, keep);
  };
  truncate("optimizer.pt", Slurp(ckpt / "optimizer.pt").size() / 2);
  ExpectOneLineError(o, {(ckpt / "optimizer.pt").string() + ": not a complete zip archive", "truncated"});
  restore();
  truncate("model.pt", 1000);
  ExpectOneLineError(o, {(ckpt / "model.pt").string() + ": not a complete zip archive"});
  restore();
  truncate("state.json", 40);
  ExpectOneLineError(o, {(ckpt / "state.json").string() + ": not valid JSON", "damaged"});
  restore();
  {
    auto j = nlohmann::json::parse(Slurp(ckpt / "state.json"));
    j.erase("step");
    j["rng"] = "not a state";
    std::ofstream(ckpt / "state.json") << j.dump();
  }
  ExpectOneLineError(o, {(ckpt / "state.json").string() + ": field step"});
  restore();
  {
    auto j = nlohmann::json::parse(Slurp(ckpt / "state.json"));
    j["rng"] = "not a state";
    std::ofstream(ckpt / "state.json") << j.dump();
  }
  ExpectOneLineError(o, {(ckpt / "state.json").string() + ": field rng"});
  restore();
  fs::remove(ckpt / "optimizer.pt");
  ExpectOneLineError(o, {(ckpt / "optimizer.pt").string() + ": not found"});
  // A flipped byte inside the optimizer's tensors: the zip's CRC-32 finds it.
  restore();
  {
    std::string bytes = Slurp(ckpt / "optimizer.pt");
    const auto entries = model::ReadZipEntries(bytes, "optimizer.pt");
    const auto big = *std::max_element(entries.begin(), entries.end(),
                                       [](const auto& a, const auto& b) { return a.size < b.size; });
    bytes[big.data_offset + big.size / 2] ^= 0x40;
    std::ofstream(ckpt / "optimizer.pt", std::ios::binary) << bytes;
    ExpectOneLineError(o, {(ckpt / "optimizer.pt").string() + ": checksum mismatch in zip entry " + big.name});
  }
  // Intact again: the run continues.
  restore();
  const auto s = RunTraining(o);
  EXPECT_EQ(s.first_step, 1);
  EXPECT_EQ(s.last_step, 3);
}

// Bad training data is an error naming the option and the folder or file.
TEST(TrainTest, BadDataFoldersAreNamed) {
  const fs::path root = testing::TestDir();
  MakeRun(root / "train" / "run_000", 1, 7);
  MakeRun(root / "val" / "run_000", 1, 8);
  TrainOptions o = TinyTraining(root, 1, 1e-3, 1);
  o.steps = 1;
  o.out = root / "out";
  o.data = {root / "nope"};
  ExpectOneLineError(o, {"train: --data: " + (root / "nope").string() + ": not a folder"});
  o.data = {root / "train"};
  o.crop.height = 128;  // the frames are 96 rows
  ExpectOneLineError(o, {"train: --data: " + (root / "train/run_000/gt/disparity/000000.pfm").string() +
                             ": frame 192x96 is smaller than the 96x128 crop (--crop 128 96)"});
  o.crop.height = 32;
  // A run without disparities, and one whose extrinsics hold a NaN.
  MakeRun(root / "bad" / "run_000", 1, 9);
  for (const auto& e : fs::directory_iterator(root / "bad/run_000/gt/disparity")) fs::remove(e.path());
  o.val = {root / "bad"};
  ExpectOneLineError(o, {"train: --val: " + (root / "bad/run_000/gt/disparity").string() + ": no .pfm disparity"});
  MakeRun(root / "bad" / "run_000", 1, 9);
  Eigen::MatrixXd T(3, 1);
  T << -2.0, NAN, 0.0;
  WriteOpenCvMatrix(root / "bad/run_000/config/ext_T.xml", "ext_T", T);
  ExpectOneLineError(o, {"train: --val: ", "ext_T.xml", "non-finite"});
  // A validation frame whose valid mask is empty.
  MakeRun(root / "bad" / "run_000", 1, 9);
  cv::imwrite((root / "bad/run_000/gt/valid/000000.png").string(), cv::Mat::zeros(kH, kW, CV_8UC1));
  ExpectOneLineError(o, {"train: --val: " + (root / "bad/run_000/gt/disparity/000000.pfm").string() +
                             ": no valid disparity"});
  // A missing right image.
  MakeRun(root / "bad" / "run_000", 1, 9);
  fs::remove(root / "bad/run_000/rectified/cam1/000000.png");
  ExpectOneLineError(o, {"train: --val: " + (root / "bad/run_000/rectified/cam1/000000.png").string() + ": not found"});
  EXPECT_FALSE(fs::exists(o.out));
}

// SIGINT and SIGTERM stop the loop after the step under way with a checkpoint, and the summary
// names the signal; the run then resumes from that step. (The CLI exits 128 + signal.)
TEST(TrainTest, SignalsStopWithACheckpointThatResumes) {
  const fs::path root = testing::TestDir();
  MakeRun(root / "train" / "run_000", 1, 7);
  for (int sig : {SIGINT, SIGTERM}) {
    TrainOptions o = TinyTraining(root, 1, 1e-3, 1);
    o.val.clear();
    o.steps = 100000;
    o.max_minutes = 2;  // a bound should the signal go astray
    o.log_every = 1;
    o.out = root / ("run_" + std::to_string(sig));
    // The signal is sent once log.csv has a step (the handlers are installed by then).
    std::atomic<bool> done{false};
    std::thread killer([&] {
      while (!done) {
        std::ifstream in(o.out / "log.csv");
        std::string header, line;
        if (std::getline(in, header) && std::getline(in, line)) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
      if (!done) kill(getpid(), sig);
    });
    const auto s = RunTraining(o);
    done = true;
    killer.join();
    EXPECT_EQ(s.signal, sig);
    EXPECT_GE(s.last_step, 1);
    EXPECT_LT(s.last_step, 1000);
    const auto state = nlohmann::json::parse(Slurp(o.out / "checkpoint/state.json"));
    EXPECT_EQ(state.at("step").get<int64_t>(), s.last_step);
    o.resume = true;
    o.steps = s.last_step + 2;
    const auto r = RunTraining(o);
    EXPECT_EQ(r.signal, 0);
    EXPECT_EQ(r.first_step, s.last_step);
    EXPECT_EQ(r.last_step, s.last_step + 2);
  }
  // The handlers are put back: the default ones again.
  EXPECT_EQ(std::signal(SIGINT, SIG_DFL), SIG_DFL);
  EXPECT_EQ(std::signal(SIGTERM, SIG_DFL), SIG_DFL);
}

// Learning: 60 steps on the shifted texture lower the validation EPE well below that of the
// fresh network (a network that does not learn fails this).
TEST(TrainTest, ShortTrainingLowersValidationError) {
  const fs::path root = testing::TestDir();
  MakeRun(root / "train" / "run_000", 3, 11);
  MakeRun(root / "val" / "run_000", 1, 12);
  TrainOptions o = TinyTraining(root, 4, 2e-3, 5);
  o.steps = 60;
  o.log_every = 20;
  o.val_crops_per_frame = 3;
  o.out = root / "run";
  const auto val = ValidationCrops(LoadStereoFrames(o.val), o.val_crops_per_frame, o.crop);
  torch::manual_seed(o.seed);
  model::WhvsNet fresh(o.net);
  const double epe0 = Validate(fresh, val).epe;
  const auto s = RunTraining(o);
  std::printf("validation EPE: fresh %.3f px -> after %lld steps %.3f px\n", epe0,
              static_cast<long long>(s.last_step), s.last_val_epe);
  EXPECT_LT(s.last_val_epe, 0.5 * epe0);
}

}  // namespace
}  // namespace whvs::train
