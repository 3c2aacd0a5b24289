// Tests of the WHVS-Net training data and loop on a tiny hand-made "synth run": a smoothed
// random texture and its copy shifted by a known disparity (exact integer shift, so every
// crop can be checked pixel by pixel), and a tiny network.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "whvs/camera/wass_calibration.h"
#include "whvs/core/test_support.h"
#include "whvs/io/pfm.h"
#include "whvs/model/loss.h"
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
  o.crop.max_residual_min = 6;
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
  testing::ExpectError([&] { LoadStereoFrames({root / "set"}); }, {"run_001/rectified/cam1/000000.png", "cannot read"});
}

// The residual disparity of a crop is the true one minus the shift, and the shifted right
// crop really holds the match there: right_crop(x - d_res) == left_crop(x), exactly.
TEST(TrainTest, CropsCarryTheShiftedDisparity) {
  const fs::path root = testing::TestDir();
  const auto frames = LoadStereoFrames({MakeRun(root / "run", 1, 3)});
  CropOptions o;
  o.height = 32;
  o.width = 96;
  for (int shift : {0, 17, 29}) {
    const Batch b = FixedCrop(frames[0], 80, 40, shift, o);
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
  // Random crops: residual disparities within [0, max_residual_min + span], valid fraction met.
  std::mt19937_64 rng(5);
  o.max_residual_min = 8;
  const Batch b = SampleBatch(frames, 6, o, rng);
  EXPECT_GE(b.disparity.min().item<float>(), 0.f);
  const float span = static_cast<float>(TrueDisparity(kH - 1) - TrueDisparity(0));
  EXPECT_LE((b.disparity * b.valid).max().item<float>(), 8.f + span + 1.f);
  EXPECT_GE(b.valid.mean().item<double>(), o.min_valid);
}

// Occlusion augmentation: each view gets its own occluders painted with its own grey value,
// every other pixel and the ground truth are those of the clean crop, and the occluded
// fractions follow the drawn ratios (uniform in [0.02, max]: mean 0.16 for max 0.3).
// FixedCrop's 32 x 96 crop at (80, 40), shift 20, with the occluders of `seed` (painted, or
// filled when `smooth`), and those occluders redrawn in FixedCrop's order: left mask, left
// grey, right mask, right grey.
Batch OccludedCrop(const StereoFrame& f, const CropOptions& o, int64_t seed, bool smooth, cv::Mat m[2], int grey[2]) {
  Batch b = FixedCrop(f, 80, 40, 20, o, seed, smooth);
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
  const Batch clean = FixedCrop(frames[0], 80, 40, 20, o);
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
  const Batch clean = FixedCrop(frames[0], 80, 40, 20, o);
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
  o.stop_after = 6;  // the same schedule (steps = 10), stopped at 6 as a killed session would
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

  // Resuming with a changed option is refused, naming the file.
  o.lr = 5e-4;
  testing::ExpectError([&] { RunTraining(o); }, {"state.json", "options differ"});
  o.lr = 1e-3;
  o.resume = false;
  testing::ExpectError([&] { RunTraining(o); }, {"exists", "--resume"});
  o.crop.width = 100;
  o.out = root / "bad";
  testing::ExpectError([&] { RunTraining(o); }, {"--crop", "multiples of 16"});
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
