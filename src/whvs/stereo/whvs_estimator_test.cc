// WhvsEstimator plumbing with a tiny untrained network (the accuracy of trained weights is
// measured by scripts/whvsnet-table.sh): region, strips, plane warp, NaN handling, model lookup,
// temporal fusion.
#include <gtest/gtest.h>
#include <omp.h>
#include <torch/torch.h>

#include <atomic>
#include <cmath>
#include <vector>
#include <cstdlib>

#include "whvs/core/hash.h"
#include "whvs/core/test_support.h"
#include "whvs/model/threads.h"
#include "whvs/model/whvs_net.h"
#include "whvs/stereo/disparity_method.h"
#include "whvs/stereo/whvs_estimator.h"

namespace whvs {
namespace {

std::string TinyModel(const std::filesystem::path& dir, bool temporal = true) {
  torch::manual_seed(3);
  model::WhvsNet net(model::WhvsNetOptions().num_scales(2).reference_channels({16, 24}).decoder_hidden(16)
                         .attention_key_dim(8).use_temporal(temporal).residual_margin(8));
  const auto path = (dir / "tiny.pt").string();
  model::SaveWhvsNet(net, path);
  return path;
}

// Options for the "whvs" method with a tiny untrained model written to dir.
DisparityOptions TinyOptions(const std::filesystem::path& dir, int min_disparity, int num_disparities) {
  DisparityOptions o;
  o.method = "whvs";
  o.whvs.model = TinyModel(dir);
  o.min_disparity = min_disparity;
  o.num_disparities = num_disparities;
  return o;
}

cv::Mat Texture(int w, int h, int seed) {
  cv::Mat m(h, w, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, 256);
  return m;
}

TEST(WhvsEstimatorTest, RegionStripsAndShift) {
  const auto dir = testing::TestDir();
  DisparityOptions o = TinyOptions(dir, 10, 64);
  o.roi = cv::Rect(40, 20, 150, 130);  // not a multiple of 16: padded
  o.whvs.strip_rows = 64;
  o.whvs.strip_overlap = 16;
  o.threads = 1;
  auto est = DisparityEstimator::Create(o);
  EXPECT_EQ(est->name(), "whvs");
  EXPECT_TRUE(est->temporal());
  const cv::Mat l = Texture(240, 180, 1), r = Texture(240, 180, 2);
  const cv::Mat d = est->Compute(l, r);
  ASSERT_EQ(d.size(), l.size());
  long inside = 0;
  for (int v = 0; v < d.rows; ++v)
    for (int u = 0; u < d.cols; ++u) {
      const float x = d.at<float>(v, u);
      if (!o.roi.contains(cv::Point(u, v))) {
        ASSERT_TRUE(std::isnan(x)) << u << "," << v;
        continue;
      }
      if (std::isnan(x)) continue;
      ++inside;
      EXPECT_GE(x, 10.f - 1e-3f);   // no guess: d = min_disparity + d', d' in [0, 2 margin]
      EXPECT_LE(x, 10.f + 16 + 1e-3f);
      EXPECT_LE(u - x, u + 1e-3f);  // the match is inside the right image
      EXPECT_GE(u - x, -1e-3f);
    }
  EXPECT_GT(inside, o.roi.area() / 2);
  // A sea-plane guess d_p = a u + b v + c: the network's residual d' in [0, 16] (margin 8) maps
  // to d = d_p - 8 + (1 - a) d', so d - d_p lies in [-8, -8 + 16 (1 - a)] at every pixel.
  auto est2 = DisparityEstimator::Create(o);
  DisparityPlane p;
  p.a = 0.05, p.b = 0.1, p.c = 20;
  est2->SetDisparityGuess(p);
  const cv::Mat d2 = est2->Compute(l, r);
  double lo = 1e9, hi = -1e9;
  for (int v = o.roi.y; v < o.roi.br().y; ++v)
    for (int u = o.roi.x; u < o.roi.br().x; ++u)
      if (std::isfinite(d2.at<float>(v, u))) {
        lo = std::min(lo, d2.at<float>(v, u) - p.At(u, v));
        hi = std::max(hi, d2.at<float>(v, u) - p.At(u, v));
      }
  EXPECT_GE(lo, -8.0 - 1e-3);
  EXPECT_LE(hi, -8.0 + 16 * 0.95 + 1e-3);
}

// Left context: the network's window starts left of the region (by 2 margin + 16 px), so the image just left of the region changes the region's values, and the image
// left of the window does not (bit for bit).
TEST(WhvsEstimatorTest, WindowStartsLeftOfTheRegion) {
  const auto dir = testing::TestDir();
  DisparityOptions o = TinyOptions(dir, 0, 64);
  o.roi = cv::Rect(160, 16, 128, 64);
  // margin 8: window from 160 - 32 = 128
  o.threads = 1;
  auto est = DisparityEstimator::Create(o);
  const cv::Mat l = Texture(320, 96, 1), r = Texture(320, 96, 2);
  const cv::Mat d = est->Compute(l, r);
  auto changed = [&](int x0, int x1) {
    cv::Mat l2 = l.clone(), r2 = r.clone();
    l2.colRange(x0, x1).setTo(0), r2.colRange(x0, x1).setTo(0);
    const cv::Mat d2 = est->Compute(l2, r2);
    double diff = 0;
    for (int v = o.roi.y; v < o.roi.br().y; ++v)
      for (int u = o.roi.x; u < o.roi.br().x; ++u) diff += std::fabs(d2.at<float>(v, u) - d.at<float>(v, u));
    return diff;
  };
  EXPECT_EQ(changed(0, 128), 0.0);  // left of the window
  EXPECT_GT(changed(130, 160), 1.0);  // inside the window, left of the region
  o.whvs.left_context = false;  // the window starts at the region
  est = DisparityEstimator::Create(o);
  const cv::Mat d0 = est->Compute(l, r);
  EXPECT_GT(cv::norm(d0(o.roi), d(o.roi), cv::NORM_L1), 1.0);
  // The left view left of the region is now outside the window.
  cv::Mat l2 = l.clone();
  l2.colRange(0, 160).setTo(0);
  EXPECT_EQ(cv::norm(est->Compute(l2, r)(o.roi), d0(o.roi), cv::NORM_L1), 0.0);
}

// SetMasks: masks with nothing masked change nothing (bit for bit); a masked block changes
// the network's output (its attention keys are gone) but leaves it finite; a mask of the
// wrong size is an error naming it.
TEST(WhvsEstimatorTest, MasksRemoveAttentionKeys) {
  const auto dir = testing::TestDir();
  DisparityOptions o = TinyOptions(dir, 10, 64);
  o.roi = cv::Rect(16, 16, 192, 128);
  o.whvs.strip_rows = 128;
  o.whvs.strip_overlap = 16;
  o.threads = 1;
  o.whvs.key_mask_margin = 4;
  const cv::Mat l = Texture(240, 180, 1), r = Texture(240, 180, 2);
  const cv::Mat plain = DisparityEstimator::Create(o)->Compute(l, r);
  auto est = DisparityEstimator::Create(o);
  const cv::Mat all(l.size(), CV_8UC1, cv::Scalar(255));
  est->SetMasks(all, all);
  EXPECT_EQ(cv::norm(est->Compute(l, r), plain, cv::NORM_INF), 0.0);
  cv::Mat left_mask = all.clone();
  left_mask(cv::Rect(16, 16, 96, 128)).setTo(0);
  est->SetMasks(left_mask, cv::Mat());
  const cv::Mat masked = est->Compute(l, r);
  double changed = 0;
  long finite = 0;  // (NaN only where the match leaves the right image: u - d < 0)
  for (int v = o.roi.y; v < o.roi.br().y; ++v)
    for (int u = o.roi.x; u < o.roi.br().x; ++u) {
      const float a = masked.at<float>(v, u), b = plain.at<float>(v, u);
      if (!std::isfinite(a)) continue;
      ++finite;
      EXPECT_GE(u - a, -1e-3f);
      if (std::isfinite(b)) changed = std::max(changed, double(std::abs(a - b)));
    }
  EXPECT_GT(finite, o.roi.area() / 2);
  EXPECT_GT(changed, 1e-3);
  // The right view's mask given as all usable: the masks of both views are known, so the left
  // block also leaves the encoders' GroupNorm statistics (one view's mask alone does not).
  est->SetMasks(left_mask, all);
  const cv::Mat both = est->Compute(l, r);
  double moved = 0;
  for (int v = o.roi.y; v < o.roi.br().y; ++v)
    for (int u = o.roi.x; u < o.roi.br().x; ++u)
      if (std::isfinite(both.at<float>(v, u)) && std::isfinite(masked.at<float>(v, u)))
        moved = std::max(moved, double(std::abs(both.at<float>(v, u) - masked.at<float>(v, u))));
  EXPECT_GT(moved, 1e-3);
  est->SetMasks(cv::Mat(10, 10, CV_8UC1, cv::Scalar(0)), cv::Mat());
  testing::ExpectError([&] { est->Compute(l, r); }, {"mask size", "differs"});
}

TEST(WhvsEstimatorTest, FusionPullsAgreeingNeighboursOnly) {
  const auto dir = testing::TestDir();
  DisparityOptions o = TinyOptions(dir, 0, 16);
  auto est = DisparityEstimator::Create(o);
  cv::Mat cur(4, 4, CV_32FC1, cv::Scalar(100)), prev(4, 4, CV_32FC1, cv::Scalar(100.4f)),
      next(4, 4, CV_32FC1, cv::Scalar(130));
  prev.at<float>(0, 0) = NAN;
  cur.at<float>(1, 1) = NAN;
  const cv::Mat f = est->Fuse(prev, cur, next);
  // Eq. 16 with sigma_d 1, tau 0.25: prev term 0.25 exp(-0.4) 0.4; next (30 px away) ~ 0.25 exp(-30) 30.
  const double expect = 100 + 0.25 * std::exp(-0.4) * 0.4 + 0.25 * std::exp(-30.0) * 30;
  EXPECT_NEAR(f.at<float>(2, 2), expect, 1e-4);
  EXPECT_NEAR(f.at<float>(0, 0), 100 + 0.25 * std::exp(-30.0) * 30, 1e-4);  // NaN neighbour left out
  EXPECT_TRUE(std::isnan(f.at<float>(1, 1)));                               // NaN stays NaN
  EXPECT_NEAR(est->Fuse(cv::Mat(), cur, cv::Mat()).at<float>(2, 2), 100, 1e-6);
  // A model trained without temporal fusion (Table 3 ablation) returns d_t unchanged.
  o.whvs.model = TinyModel(dir, false);
  auto plain = DisparityEstimator::Create(o);
  EXPECT_FALSE(plain->temporal());
}

TEST(WhvsEstimatorTest, ModelFileErrors) {
  DisparityOptions o;
  o.method = "whvs";
  o.num_disparities = 16;
  o.whvs.model = "/nonexistent/w.pt";
  testing::ExpectError([&] { DisparityEstimator::Create(o); }, {"/nonexistent/w.pt", "no such file"});
  o.whvs.model.clear();
  ::setenv("WHVS_MODEL", "/nonexistent/env.pt", 1);
  testing::ExpectError([&] { DisparityEstimator::Create(o); }, {"WHVS_MODEL", "/nonexistent/env.pt"});
  ::unsetenv("WHVS_MODEL");
  o.whvs.device = "tpu";
  testing::ExpectError([&] { o.Check(); }, {"disparity.device", "tpu"});
}

// The registered method: guided search, its table, and the run identity (the weights by
// content, the precision as resolved here).
TEST(WhvsEstimatorTest, RegisteredMethod) {
  const auto dir = testing::TestDir();
  const DisparityMethod& m = FindDisparityMethod("whvs");
  EXPECT_EQ(m.search, DisparitySearch::kGuided);
  EXPECT_EQ(DisparityMethodNames().back(), "whvs");
  EXPECT_EQ(DisparityOptionTable().Find("model")->info.group, "WHVS-Net (--method whvs)");
  EXPECT_EQ(DisparityOptionTable().Find("temporal")->info.flag, "!--no-temporal");
  DisparityOptions o = TinyOptions(dir, 0, 32);
  o.whvs.precision = "fp32";
  const nlohmann::json id = m.run_identity(o);
  EXPECT_EQ(id.at("model_fnv1a64"), HashHex(HashFile(o.whvs.model)));
  EXPECT_EQ(id.at("precision"), "fp32");
  EXPECT_EQ(m.create(o)->name(), "whvs");
  o.whvs.model = "/nonexistent/w.pt";
  EXPECT_THROW(m.run_identity(o), Error);
}

// WhvsNetOptions.precision: fp32 and bf16 give nearly the same disparities (bf16 only rounds
// the convolutions; the disparity path is float32, model_test), auto resolves per device, and
// a bad value or bf16 on cuda is refused naming the field.
TEST(WhvsEstimatorTest, Precision) {
  const auto dir = testing::TestDir();
  DisparityOptions o = TinyOptions(dir, 4, 32);
  const cv::Mat l = Texture(128, 64, 5), r = Texture(128, 64, 6);
  o.whvs.precision = "fp32";
  auto f32 = DisparityEstimator::Create(o);
  EXPECT_EQ(static_cast<WhvsEstimator*>(f32.get())->precision(), "fp32");
  const cv::Mat d32 = f32->Compute(l, r);
  o.whvs.precision = "bf16";
  auto b16 = DisparityEstimator::Create(o);
  EXPECT_EQ(static_cast<WhvsEstimator*>(b16.get())->precision(), "bf16");
  const cv::Mat d16 = b16->Compute(l, r);
  int n = 0;
  double sum = 0;
  for (int v = 0; v < d32.rows; ++v)
    for (int u = 0; u < d32.cols; ++u)
      if (std::isfinite(d32.at<float>(v, u)) && std::isfinite(d16.at<float>(v, u)))
        sum += std::abs(d32.at<float>(v, u) - d16.at<float>(v, u)), ++n;
  ASSERT_GT(n, d32.total() / 2);
  EXPECT_LT(sum / n, 0.5);  // px; an untrained net's soft-argmax is the sensitive part
  o.whvs.precision = "auto";
  const std::string a = WhvsEstimator::ResolvePrecision(o);
  EXPECT_TRUE(a == "fp32" || a == "bf16") << a;
  o.whvs.device = "cuda";
  EXPECT_EQ(WhvsEstimator::ResolvePrecision(o), "fp32");
  o.whvs.precision = "bf16";
  EXPECT_THROW(o.Check(), Error);
  o.whvs.device = "cpu";
  o.whvs.precision = "fp16";
  testing::ExpectError([&] { o.Check(); }, {"disparity.precision", "fp16"});
}

// The network's intra-op threads: the option when set, else the process's cores (libtorch's
// own default was 1 on the two-core development VM, so the network ran on one core).
TEST(WhvsEstimatorTest, TorchThreadsFollowOptionOrCores) {
  const auto dir = testing::TestDir();
  DisparityOptions o = TinyOptions(dir, 0, 32);
  const int before = at::get_num_threads();
  at::set_num_threads(1);
  o.threads = 3;
  { auto est = DisparityEstimator::Create(o); }
  EXPECT_EQ(at::get_num_threads(), 3);
  o.threads = 0;
  { auto est = DisparityEstimator::Create(o); }
  EXPECT_EQ(at::get_num_threads(), model::DefaultIntraOpThreads());
  if (!std::getenv("OMP_NUM_THREADS")) EXPECT_EQ(at::get_num_threads(), omp_get_num_procs());
  at::set_num_threads(before);
}

// Strips on parallel threads (one libtorch thread each) give the numbers of one strip at a
// time on one thread: each strip's rows are written once, by the same single-threaded kernels.
// The option is checked by name.
TEST(WhvsEstimatorTest, ParallelStripsEqualSequential) {
  const auto dir = testing::TestDir();
  DisparityOptions o = TinyOptions(dir, 10, 64);
  o.whvs.strip_rows = 64;
  o.whvs.strip_overlap = 16;
  const cv::Mat l = Texture(160, 200, 5), r = Texture(160, 200, 6);
  o.whvs.parallel = "ops";
  o.threads = 1;
  const cv::Mat seq = DisparityEstimator::Create(o)->Compute(l, r);
  o.whvs.parallel = "strips";
  o.threads = 3;  // 3 workers over the 5 strips of 200 rows
  const cv::Mat par = DisparityEstimator::Create(o)->Compute(l, r);
  ASSERT_EQ(seq.size(), par.size());
  int compared = 0;
  for (int v = 0; v < seq.rows; ++v)
    for (int u = 0; u < seq.cols; ++u) {
      const float a = seq.at<float>(v, u), b = par.at<float>(v, u);
      ASSERT_EQ(std::isnan(a), std::isnan(b)) << u << "," << v;
      if (std::isnan(a)) continue;
      ASSERT_NEAR(a, b, 1e-5) << u << "," << v;
      ++compared;
    }
  EXPECT_GT(compared, seq.rows * seq.cols / 2);
  o.whvs.parallel = "rows";
  testing::ExpectError([&] { o.Check(); }, {"disparity.parallel", "rows"});
}

// ForEachOnWorkers: every task once, each on a thread with the given OpenMP count, the calling
// thread's count restored, a task's exception rethrown after the others stopped.
TEST(WhvsEstimatorTest, ForEachOnWorkersRunsEachTaskOnce) {
  const int before = omp_get_max_threads();
  std::vector<std::atomic<int>> runs(23);
  std::atomic<int> wrong_count{0};
  model::ForEachOnWorkers(runs.size(), 4, 2, [&](size_t k) {
    runs[k]++;
    if (omp_get_max_threads() != 2) wrong_count++;
  });
  for (size_t k = 0; k < runs.size(); ++k) EXPECT_EQ(runs[k].load(), 1) << k;
  EXPECT_EQ(wrong_count.load(), 0);
  EXPECT_EQ(omp_get_max_threads(), before);
  std::atomic<int> done{0};
  EXPECT_THROW(model::ForEachOnWorkers(50, 3, 1,
                                       [&](size_t k) {
                                         if (k == 7) throw Error("task 7 failed");
                                         done++;
                                       }),
               Error);
  EXPECT_LT(done.load(), 50);
  EXPECT_EQ(omp_get_max_threads(), before);
}

}  // namespace
}  // namespace whvs
