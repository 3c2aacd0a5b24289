// Known answers of the self-supervised loss: the warp, the photometric term's minimum at the
// true disparity (and its gradient towards it), its invariance to gain and offset, the robust
// cut of glint, the smoothness of planes.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "whvs/core/error.h"
#include "whvs/model/self_supervised_loss.h"

namespace whvs::model {
namespace {

namespace F = torch::nn::functional;

// A band-limited random texture [1, 1, H, W + pad] in about [-0.5, 0.5]: white noise blurred
// (3 x 3 box), so that a shift by a fraction of a pixel changes it smoothly.
torch::Tensor Texture(int64_t H, int64_t W, uint64_t seed) {
  torch::manual_seed(seed);
  auto n = torch::rand({1, 1, H + 2, W + 2}) - 0.5;
  return F::avg_pool2d(n, F::AvgPool2dFuncOptions(3).stride(1)) * 2.0;
}

// left(u) = right(u - shift): the left view is the right one moved `shift` px to the right.
void Pair(int64_t H, int64_t W, int64_t shift, torch::Tensor* left, torch::Tensor* right) {
  const auto t = Texture(H, W + shift, 5);
  *right = t.narrow(3, shift, W).contiguous();
  *left = t.narrow(3, 0, W).contiguous();
}

TEST(SelfSupervisedLoss, WarpSamplesTheRightViewAtUMinusD) {
  const int64_t H = 4, W = 16;
  auto right = torch::arange(W, torch::kFloat32).view({1, 1, 1, W}).expand({1, 1, H, W}).contiguous();
  auto d = torch::full({1, 1, H, W}, 2.5f);
  auto w = WarpByDisparity(right, d);
  for (int64_t u = 3; u < W; ++u) EXPECT_NEAR(w[0][0][1][u].item<float>(), u - 2.5f, 1e-5) << u;
  EXPECT_NEAR(w[0][0][1][0].item<float>(), 0.f, 1e-6);  // clamped at the border
}

TEST(SelfSupervisedLoss, PhotometricMinimumAtTheTrueDisparity) {
  torch::Tensor left, right;
  Pair(64, 160, 3, &left, &right);
  auto at = [&](float d) {
    auto disp = torch::full({1, 1, 64, 160}, d);
    return ComputeSelfSupervisedLoss(left, right, disp, {}, SelfSupervisedLossOptions().keep(1.0)).photometric.item<double>();
  };
  // left(u) = right(u - 3): the true disparity is 3 px. Exact away from the left edge, where
  // the matches fall outside the right view (not counted) and the blurs and the windows reach
  // into the clamped border (up to 3 + 12 + 4 px: counted, slightly off).
  EXPECT_LT(at(3), 0.01);
  {
    auto disp = torch::full({1, 1, 64, 160}, 3.f);
    const auto r = ComputeSelfSupervisedLoss(left, right, disp, {}, SelfSupervisedLossOptions().keep(1.0)).rho;
    EXPECT_LT(r.narrow(3, 20, 124).max().item<double>(), 1e-4);
  }
  EXPECT_GT(at(2), 0.1);
  EXPECT_GT(at(4), 0.1);
  EXPECT_GT(at(0), 0.1);
  // Gain and offset between the views change nothing (ZNCC).
  auto disp = torch::full({1, 1, 64, 160}, 3.f);
  const double scaled =
      ComputeSelfSupervisedLoss(left * 0.5 + 0.1, right, disp, {}, SelfSupervisedLossOptions().keep(1.0))
          .photometric.item<double>();
  EXPECT_NEAR(scaled, at(3), 1e-4);
}

TEST(SelfSupervisedLoss, GradientPointsToTheTrueDisparity) {
  torch::Tensor left, right;
  Pair(64, 160, 3, &left, &right);
  for (float d0 : {3.4f, 2.6f}) {
    auto disp = torch::full({1, 1, 64, 160}, d0).requires_grad_(true);
    ComputeSelfSupervisedLoss(left, right, disp, {}, SelfSupervisedLossOptions().keep(1.0).smoothness_weight(0))
        .total.backward();
    const double g = disp.grad().sum().item<double>();
    // Descent (-g) must move d towards 3.
    EXPECT_GT(-g * (3.0 - d0), 0) << "start " << d0 << ", gradient " << g;
  }
}

TEST(SelfSupervisedLoss, GlintIsCutByTheKeptShare) {
  torch::Tensor left, right;
  Pair(128, 256, 2, &left, &right);
  // A saturated highlight in the left view only (view-dependent glint), 40 x 40 px: with the
  // texture's blur and the window it spoils ~16% of the pixels.
  auto glint = left.clone();
  glint.narrow(2, 40, 40).narrow(3, 100, 40).fill_(1.0);
  auto disp = torch::full({1, 1, 128, 256}, 2.f);
  const auto all = ComputeSelfSupervisedLoss(glint, right, disp, {}, SelfSupervisedLossOptions().keep(1.0));
  const auto cut = ComputeSelfSupervisedLoss(glint, right, disp, {}, SelfSupervisedLossOptions().keep(0.8));
  EXPECT_GT(all.photometric.item<double>(), 0.02);
  EXPECT_GT(all.photometric.item<double>(), 10 * cut.photometric.item<double>());
  EXPECT_LT(cut.photometric.item<double>(), 2e-3);
  // Inside the highlight there is no texture: not counted even with keep = 1.
  EXPECT_EQ(all.counted[0][0][60][120].item<float>(), 0.f);
  // `usable` removes pixels from the mean.
  auto usable = torch::ones({1, 1, 128, 256});
  usable.narrow(3, 0, 128).zero_();
  const auto half = ComputeSelfSupervisedLoss(left, right, disp, usable);
  EXPECT_EQ(half.counted.narrow(3, 0, 128).sum().item<float>(), 0.f);
  EXPECT_GT(half.counted.narrow(3, 128, 128).sum().item<float>(), 8000.f);
}

TEST(SelfSupervisedLoss, PlanesAreSmoothBumpsAreNot) {
  auto left = torch::zeros({1, 1, 32, 64});
  auto u = torch::arange(64, torch::kFloat32).view({1, 1, 1, 64});
  auto v = torch::arange(32, torch::kFloat32).view({1, 1, 32, 1});
  auto plane = (0.05 * u + 0.3 * v + 7.0).expand({1, 1, 32, 64}).contiguous();
  const auto opt = SelfSupervisedLossOptions().smoothness_weight(1.0);
  EXPECT_LT(ComputeSelfSupervisedLoss(left, left, plane, {}, opt).smoothness.item<double>(), 1e-5);
  auto bump = plane.clone();
  bump[0][0][16][32] += 1.0;
  // One unit bump: |d_uu| + |d_vv| sums to 8 over the 3 x 3 neighbourhood (1 2 1 along each axis,
  // both axes), divided by each term's pixel count.
  const double s = ComputeSelfSupervisedLoss(left, left, bump, {}, opt).smoothness.item<double>();
  EXPECT_NEAR(s, 4.0 / (32 * 62) + 4.0 / (30 * 64), 1e-5);
}

// The mirrored pair of left(u) = right(u - 3) has the same disparity: flip(right)(u) =
// flip(left)(u - 3), so the photometric term of the mirrored inputs is minimal at 3 px.
TEST(SelfSupervisedLoss, TheMirroredPairHasTheRightViewsDisparity) {
  torch::Tensor left, right;
  Pair(64, 160, 3, &left, &right);
  const auto [ml, mr] = MirroredInputs(left, right);
  const auto rho = ComputeSelfSupervisedLoss(ml, mr, torch::full({1, 1, 64, 160}, 3.f), {},
                                             SelfSupervisedLossOptions().keep(1.0))
                       .rho;
  EXPECT_LT(rho.narrow(3, 20, 124).max().item<double>(), 1e-4);
  EXPECT_NEAR(ml[0][0][5][10].item<float>(), right[0][0][5][149].item<float>(), 0);
}

// Maps that agree give the Charbonnier floor (0.01 px); a 1 px disagreement gives 1 px; a
// disagreement beyond max_error (occlusion, a mismatch) is not counted; the gradient lowers
// the left map where it is too large.
TEST(SelfSupervisedLoss, LeftRightConsistencyOfKnownMaps) {
  const int64_t H = 8, W = 200;
  auto x = torch::arange(W, torch::kFloat32).view({1, 1, 1, W}).expand({1, 1, H, W});
  const auto dr = (5 + 0.01 * x).contiguous();     // the right view's map d_r(x)
  const auto d = ((5 + 0.01 * x) / 1.01).contiguous();  // d(u) = d_r(u - d(u)) exactly
  EXPECT_NEAR(LeftRightConsistency(d, dr, {}).item<double>(), 0.01, 1e-4);
  EXPECT_NEAR(LeftRightConsistency(d + 1, dr, {}).item<double>(), 1.0, 0.02);  // e = 1 + 0.01: d_r has slope 0.01
  auto half = d.clone();
  half.narrow(3, 100, 100).add_(5);  // 5 px > max_error 3: left out
  EXPECT_NEAR(LeftRightConsistency(half, dr, {}).item<double>(), 0.01, 1e-4);
  auto usable = torch::zeros({1, 1, H, W});
  usable.narrow(3, 0, 100).fill_(1);
  EXPECT_NEAR(LeftRightConsistency(d + torch::where(x >= 100, 1.0, 0.0), dr, usable).item<double>(), 0.01, 1e-4);
  auto dl = (d + 0.5).detach().requires_grad_(true);
  LeftRightConsistency(dl, dr, {}).backward();
  EXPECT_GT(dl.grad().narrow(3, 10, W - 10).min().item<double>(), 0);  // pushed down, towards agreement (matches inside)
  EXPECT_THROW(LeftRightConsistency(d, dr.narrow(3, 0, 10), {}), Error);
}

// A map linear in time has no second difference (the floor 0.01 px); noise of sigma px on the
// centre frame alone gives E|r| = sigma sqrt(2/pi); an outlier beyond max_error is left out.
TEST(SelfSupervisedLoss, TemporalConsistencyOfKnownMaps) {
  const auto base = torch::rand({2, 1, 32, 48}) * 10;
  const auto step = torch::rand({2, 1, 32, 48});
  EXPECT_NEAR(TemporalConsistency(base - step, base, base + step, {}).item<double>(), 0.01, 1e-4);
  torch::manual_seed(3);
  const auto noise = torch::randn({2, 1, 32, 48}) * 0.5;
  EXPECT_NEAR(TemporalConsistency(base - step, base + noise, base + step, {}).item<double>(), 0.5 * std::sqrt(2 / M_PI),
              0.03);
  auto outlier = base.clone();
  outlier.narrow(3, 0, 24).add_(10);
  EXPECT_NEAR(TemporalConsistency(base, outlier, base, {}).item<double>(), 0.01, 1e-4);
  auto usable = torch::ones({2, 1, 32, 48});
  usable.narrow(3, 24, 24).zero_();
  EXPECT_NEAR(TemporalConsistency(base, base + 1, base, usable).item<double>(), 1.0, 1e-3);
  auto cur = (base + 1).detach().requires_grad_(true);
  TemporalConsistency(base, cur, base, {}).backward();
  EXPECT_GT(cur.grad().min().item<double>(), 0);
  EXPECT_THROW(TemporalConsistency(base, base.narrow(3, 0, 8), base, {}), Error);
}

TEST(SelfSupervisedLoss, BadShapesAndOptionsAreRefused) {
  auto a = torch::zeros({1, 1, 16, 16});
  auto b = torch::zeros({1, 1, 16, 8});
  EXPECT_THROW(ComputeSelfSupervisedLoss(a, b, a, {}), Error);
  EXPECT_THROW(ComputeSelfSupervisedLoss(a, a, a, {}, SelfSupervisedLossOptions().window(4)), Error);
  EXPECT_THROW(ComputeSelfSupervisedLoss(a, a, a, {}, SelfSupervisedLossOptions().keep(0)), Error);
  EXPECT_THROW(ComputeSelfSupervisedLoss(a, a, a, {}, SelfSupervisedLossOptions().sigma_coarse(0.5)), Error);
}

}  // namespace
}  // namespace whvs::model
