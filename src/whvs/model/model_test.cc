// Tests of the WHVS-Net modules: every test checks numbers against a known answer.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "whvs/core/error.h"
#include "whvs/model/attention.h"
#include "whvs/model/correlation.h"
#include "whvs/model/decoder.h"
#include "whvs/model/encoders.h"
#include "whvs/model/film.h"
#include "whvs/model/loss.h"
#include "whvs/model/refine.h"
#include "whvs/model/temporal_fusion.h"
#include "whvs/model/precision.h"
#include "whvs/model/whvs_net.h"

namespace whvs::model {
namespace {

class ModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    torch::manual_seed(1234);
    at::set_num_threads(2);
  }
};

double MaxAbs(const torch::Tensor& a) { return a.abs().max().item<double>(); }

// Gaussian-bump features: channel c of F_R peaks at k = c, of F_L at j = c + s, so the
// correlation (Eq. 9) is a Gaussian in k centred at j - s and the soft argmax (Eqs. 11-13)
// must return d = s to within the discretisation error (~3e-3 px for these widths).
TEST_F(ModelTest, CorrelationRecoversSubpixelShift) {
  const int64_t w = 64, d = 64, h = 2;
  const double amp = 4.25, sigma = 3.0;
  for (double shift : {5.3, 11.75}) {
    auto c = torch::arange(d, torch::kDouble).view({1, d, 1, 1});
    auto x = torch::arange(w, torch::kDouble).view({1, 1, 1, w});
    auto fr = (amp * torch::exp(-(x - c).pow(2) / (2 * sigma * sigma))).expand({1, d, h, w}).to(torch::kFloat);
    auto fl = (amp * torch::exp(-(x - shift - c).pow(2) / (2 * sigma * sigma))).expand({1, d, h, w}).to(torch::kFloat);
    Correlation corr;
    auto out = corr(fl, fr);
    ASSERT_EQ(out.disparity.sizes(), (std::vector<int64_t>{1, 1, h, w}));
    // Interior pixels: the distribution is neither cut by the k <= j mask nor by the border.
    const int64_t j0 = static_cast<int64_t>(shift) + 12, j1 = w - 12;
    auto interior = out.disparity.narrow(3, j0, j1 - j0);
    EXPECT_NEAR(interior.min().item<double>(), shift, 0.01) << "shift " << shift;
    EXPECT_NEAR(interior.max().item<double>(), shift, 0.01) << "shift " << shift;
    // Coor_R = j - d (Eq. 13).
    auto j = torch::arange(w, torch::kFloat).view({1, 1, 1, w});
    EXPECT_LT(MaxAbs(out.coor_right + out.disparity - j), 1e-4);
  }
}

// Eq. 10: candidates k > j get exactly zero weight, whatever the features prefer; the
// remaining weights are the softmax over k <= j computed by hand.
TEST_F(ModelTest, CorrelationCausalMask) {
  const int64_t w = 20, d = 8;
  auto fr = torch::randn({1, d, 3, w});
  // Left features match the right ones 3 px to the RIGHT (k = j + 3, physically invalid).
  auto fl = torch::roll(fr, {-3}, {3}) * 3.0;
  Correlation corr(CorrelationOptions().return_weights(true));
  auto out = corr(fl, fr);
  auto wts = out.weights;  // [1, 3, W, W]
  auto upper = torch::triu(torch::ones({w, w}), 1).to(torch::kBool);
  EXPECT_EQ(wts.masked_select(upper.expand_as(wts)).abs().max().item<float>(), 0.0f);
  EXPECT_LT(MaxAbs(wts.sum(-1) - 1), 1e-5);
  EXPECT_GE(out.disparity.min().item<float>(), -1e-5);
  EXPECT_LT(MaxAbs(out.disparity.select(3, 0)), 1e-6);  // j = 0: only k = 0 is allowed
  // Hand-computed row i = 1, j = 7.
  const int64_t i = 1, jj = 7;
  auto a = fl[0].select(1, i).select(1, jj);                  // [D]
  auto b = fr[0].select(1, i).narrow(1, 0, jj + 1);           // [D, j+1]
  auto s = torch::matmul(a, b) / std::sqrt(static_cast<double>(d));
  auto p = torch::softmax(s, 0);
  EXPECT_LT(MaxAbs(wts[0][i][jj].narrow(0, 0, jj + 1) - p), 1e-5);
  const double dexp = jj - (p * torch::arange(jj + 1, torch::kFloat)).sum().item<double>();
  EXPECT_NEAR(out.disparity[0][0][i][jj].item<double>(), dexp, 1e-4);
}

// The candidate window around a guess (correlation.h centre / half_window): flat features
// (every score equal) make the soft-argmax the mean of the valid candidates, so d = j / 2
// over all k <= j but d = the guess inside a window that fits in [0, j]; a window left of
// every valid k falls back to all k <= j; peaked features inside the window are unaffected.
TEST_F(ModelTest, CorrelationCandidateWindowAroundAGuess) {
  const int64_t w = 64, d = 4;
  auto flat = torch::ones({1, d, 1, w});
  Correlation corr;
  const torch::Tensor none;
  auto centre = torch::full({1, 1, 1, w}, 10.0);
  auto all = corr(flat, flat).disparity;
  auto windowed = corr->forward(flat, flat, none, centre, 4.0).disparity;
  for (int64_t j : {20, 40, 63}) {
    EXPECT_NEAR(all[0][0][0][j].item<double>(), j / 2.0, 1e-3) << j;
    EXPECT_NEAR(windowed[0][0][0][j].item<double>(), 10.0, 1e-3) << j;
  }
  // j = 3: the window [6, 14] px holds no k <= j: all k <= 3, d = 1.5.
  EXPECT_NEAR(windowed[0][0][0][3].item<double>(), 1.5, 1e-3);
  // Gaussian bumps at a shift of 11.75 px, guess 10 +- 8 px: the same sub-pixel answer.
  const double amp = 4.25, sigma = 3.0, shift = 11.75;
  const int64_t D = 64;
  auto c = torch::arange(D, torch::kDouble).view({1, D, 1, 1});
  auto x = torch::arange(w, torch::kDouble).view({1, 1, 1, w});
  auto fr = (amp * torch::exp(-(x - c).pow(2) / (2 * sigma * sigma))).to(torch::kFloat);
  auto fl = (amp * torch::exp(-(x - shift - c).pow(2) / (2 * sigma * sigma))).to(torch::kFloat);
  auto peaked = corr->forward(fl, fr, none, centre, 8.0).disparity.narrow(3, 24, 28);
  EXPECT_NEAR(peaked.min().item<double>(), shift, 0.02);
  EXPECT_NEAR(peaked.max().item<double>(), shift, 0.02);
  EXPECT_THROW(corr->forward(flat, flat, none, torch::ones({1, 1, 2, w}), 4.0), whvs::Error);
}

TEST_F(ModelTest, FilmIdentityAndAffine) {
  Film film(FilmOptions(16));
  auto f = torch::randn({2, 16, 5, 7});
  auto e = torch::randn({2, 12});
  // Freshly built: zero MLP output, exactly the identity.
  EXPECT_EQ(MaxAbs(film(f, e) - f), 0.0);
  // Known (γ, β) through the last layer's bias: F (1 + γ) + β.
  auto last = film->mlp[4]->as<torch::nn::Linear>();
  ASSERT_NE(last, nullptr);
  auto gamma = torch::linspace(-0.5, 0.5, 16), beta = torch::linspace(1.0, 2.0, 16);
  {
    torch::NoGradGuard ng;
    last->bias.copy_(torch::cat({gamma, beta}));
  }
  auto expected = f * (1 + gamma.view({1, 16, 1, 1})) + beta.view({1, 16, 1, 1});
  EXPECT_LT(MaxAbs(film(f, e) - expected), 1e-6);
  EXPECT_THROW(film(f, torch::randn({2, 11})), whvs::Error);
  EXPECT_THROW(film(torch::randn({2, 15, 5, 7}), e), whvs::Error);
}

TEST_F(ModelTest, BlockedAttentionEqualsNaive) {
  auto q = torch::randn({2, 300, 16}), k = torch::randn({2, 300, 16}), v = torch::randn({2, 300, 3});
  const double scale = 0.25;
  auto ref = NaiveAttention(q, k, v, scale);
  for (int64_t block : {1, 64, 299, 300, 1000}) {
    auto got = BlockedAttention(q, k, v, scale, block);
    EXPECT_LT(MaxAbs(got - ref), 2e-5) << "block " << block;
  }
  // Large scores (sharp softmax): the max subtraction keeps it finite and equal.
  auto got = BlockedAttention(q * 10, k * 10, v, scale, 37);
  EXPECT_LT(MaxAbs(got - NaiveAttention(q * 10, k * 10, v, scale)), 2e-5);
  // The module: inference (blocked) equals training (naive) path.
  Attention attn(AttentionOptions(24).key_dim(8).block_size(10));
  auto refmap = torch::randn({1, 24, 6, 9}), vals = torch::randn({1, 1, 6, 9});
  auto train = attn(refmap, vals);
  torch::Tensor infer;
  {
    torch::InferenceMode im;
    infer = attn(refmap, vals);
  }
  EXPECT_LT(MaxAbs(infer - train.detach()), 1e-5);
  // Softmax weights sum to 1: a constant value field is reproduced exactly.
  auto c = BlockedAttention(q, k, torch::full({2, 300, 1}, 3.5), scale, 64);
  EXPECT_LT(MaxAbs(c - 3.5), 1e-5);
  // Linear attention also averages: constant in, constant out.
  EXPECT_LT(MaxAbs(LinearAttention(q, k, torch::full({2, 300, 1}, 3.5)) - 3.5), 1e-4);
}

// Key weights: a key of weight 0 is as if it were not there (exact, blocked, linear, and the
// module's pooled map); fractional weights equal repeating keys (weight 1/2 against 1 = one
// copy against two).
TEST_F(ModelTest, AttentionKeyWeightsRemoveKeys) {
  auto q = torch::randn({2, 50, 8}), k = torch::randn({2, 40, 8}), v = torch::randn({2, 40, 2});
  const double scale = 0.35;
  auto w = torch::ones({2, 40});
  w.narrow(1, 10, 15).zero_();  // keys 10..24 absent
  auto kept = torch::cat({torch::arange(0, 10), torch::arange(25, 40)});
  auto ks = k.index_select(1, kept), vs = v.index_select(1, kept);
  auto ref = NaiveAttention(q, ks, vs, scale);
  EXPECT_LT(MaxAbs(NaiveAttention(q, k, v, scale, w) - ref), 2e-5);
  for (int64_t block : {7, 50}) EXPECT_LT(MaxAbs(BlockedAttention(q, k, v, scale, block, w) - ref), 2e-5);
  EXPECT_LT(MaxAbs(LinearAttention(q, k, v, w) - LinearAttention(q, ks, vs)), 2e-5);
  // Weight 1/2 on the first 20 keys == the last 20 keys duplicated (relative weights 1 : 2).
  auto half = torch::ones({2, 40});
  half.narrow(1, 0, 20).fill_(0.5);
  auto dup = torch::cat({k, k.narrow(1, 20, 20)}, 1), vdup = torch::cat({v, v.narrow(1, 20, 20)}, 1);
  EXPECT_LT(MaxAbs(NaiveAttention(q, k, v, scale, half) - NaiveAttention(q, dup, vdup, scale)), 2e-5);
  EXPECT_LT(MaxAbs(BlockedAttention(q, k, v, scale, 16, half) - NaiveAttention(q, dup, vdup, scale)), 2e-5);
  // The module: a [B, 1, H, W] map; a large disparity cue at masked positions leaves no trace.
  Attention attn(AttentionOptions(24).key_dim(8).block_size(10));
  auto refmap = torch::randn({1, 24, 6, 9}), vals = torch::randn({1, 1, 6, 9});
  auto kw = torch::ones({1, 1, 6, 9});
  kw.narrow(2, 0, 3).zero_();  // the top three rows are occluded
  auto polluted = vals.clone();
  polluted.narrow(2, 0, 3).fill_(100.0);
  torch::InferenceMode im;
  EXPECT_LT(MaxAbs(attn(refmap, polluted, kw) - attn(refmap, vals, kw)), 1e-4);
  EXPECT_GT(MaxAbs(attn(refmap, polluted) - attn(refmap, vals)), 1.0);  // unmasked it spreads
  // All keys but one masked: every query gets that key's value.
  auto one = torch::zeros({1, 1, 6, 9});
  one[0][0][4][5] = 1;
  EXPECT_LT(MaxAbs(attn(refmap, vals, one) - vals[0][0][4][5].item<float>()), 1e-4);
}

// GroupNorm with position weights (precision.h): all weights 1 is torch's GroupNorm; with a
// masked block the statistics are those of the other positions (so changing the masked
// values leaves every other output unchanged) and a weight map at twice the resolution is
// average-pooled. In the shared encoder a bright blob on one side of the image changes the
// features far from it (beyond the receptive field) through the statistics; with the blob
// masked that change is mostly gone.
TEST_F(ModelTest, GroupNormPositionWeights) {
  torch::InferenceMode im;
  FloatGroupNorm gn(torch::nn::GroupNormOptions(4, 8));
  {
    torch::NoGradGuard ng;
    gn->weight.uniform_(0.5, 1.5);
    gn->bias.uniform_(-0.5, 0.5);
  }
  auto x = torch::randn({2, 8, 10, 12});
  EXPECT_LT(MaxAbs(gn(x, torch::ones({2, 1, 10, 12})) - gn(x)), 1e-5);
  auto w = torch::ones({2, 1, 10, 12});
  w.narrow(2, 0, 4).zero_();  // rows 0..3 masked
  auto polluted = x.clone();
  polluted.narrow(2, 0, 4).fill_(50.0);
  auto a = gn(x, w), b = gn(polluted, w);
  EXPECT_LT(MaxAbs((a - b).narrow(2, 4, 6)), 1e-4);
  EXPECT_GT(MaxAbs((gn(x) - gn(polluted)).narrow(2, 4, 6)), 0.5);  // unweighted: every output moves
  // Rows 4..9 normalised by their own statistics: GroupNorm of those rows alone.
  EXPECT_LT(MaxAbs(a.narrow(2, 4, 6) - gn(x.narrow(2, 4, 6).contiguous())), 1e-4);
  EXPECT_LT(MaxAbs(gn(x, torch::nn::functional::interpolate(
                             w, torch::nn::functional::InterpolateFuncOptions().scale_factor(std::vector<double>{2, 2}))) -
                   a),
            1e-5);
  EXPECT_THROW(SharedEncoder()(torch::zeros({1, 1, 64, 64}), torch::ones({1, 1, 32, 64})), Error);

  SharedEncoder enc;
  enc->eval();
  auto img = torch::rand({1, 1, 64, 512}) * 0.6 - 0.5;
  auto blob = img.clone();
  blob.narrow(3, 384, 128).fill_(0.85);  // DN ~235 on the right quarter
  auto mask = torch::ones({1, 1, 64, 512});
  mask.narrow(3, 384, 128).zero_();
  const auto far = [](const torch::Tensor& f) { return f.narrow(3, 0, 24); };  // columns 0..191 px, 1/8
  const double unmasked = (far(enc(blob)) - far(enc(img))).abs().mean().item<double>();
  const double masked = (far(enc(blob, mask)) - far(enc(img, mask))).abs().mean().item<double>();
  std::printf("shared encoder, far features moved by a blob: %.4f unmasked, %.4f with the mask\n", unmasked, masked);
  EXPECT_GT(unmasked, 0.02);
  EXPECT_LT(masked, 0.1 * unmasked);
}

// ω = α + (1-α)(1-r)^β with α = 0.3, β = 2 on 5 rows: r = 0, .25, .5, .75, 1.
TEST_F(ModelTest, LossWeights) {
  auto w = RowWeights(5, 0.3, 2.0, true);
  const double expected[5] = {1.0, 0.69375, 0.475, 0.34375, 0.3};
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(w[i].item<double>(), expected[i], 1e-6);
  auto gt = torch::arange(5, torch::kFloat).view({1, 1, 5, 1}).expand({1, 1, 5, 4}).contiguous();  // small at top
  auto pred = gt + 1.0;
  const double mean_all = (1.0 + 0.69375 + 0.475 + 0.34375 + 0.3) / 5;  // 0.5625
  EXPECT_NEAR(DisparityLoss(pred, gt, {}).item<double>(), mean_all, 1e-6);
  // Error 2 px: the loss is linear in |error|.
  EXPECT_NEAR(DisparityLoss(gt + 2.0, gt, {}).item<double>(), 2 * mean_all, 1e-6);
  // Invalid pixels (mask, NaN GT) are out of Ω.
  auto valid = torch::ones_like(gt);
  valid.select(2, 0).zero_();
  EXPECT_NEAR(DisparityLoss(pred, gt, valid).item<double>(), (0.69375 + 0.475 + 0.34375 + 0.3) / 4, 1e-6);
  auto gt_nan = gt.clone();
  gt_nan.select(2, 0).fill_(std::nan(""));
  EXPECT_NEAR(DisparityLoss(pred, gt_nan, {}).item<double>(), (0.69375 + 0.475 + 0.34375 + 0.3) / 4, 1e-6);
  // Far edge at the bottom: weights flipped.
  auto bottom = DisparityLossOptions().far_edge(FarEdge::kBottom);
  auto err_top_row = torch::zeros_like(gt);
  err_top_row.select(2, 0).fill_(1.0);
  EXPECT_NEAR(DisparityLoss(gt + err_top_row, gt, {}).item<double>(), 1.0 / 5, 1e-6);
  EXPECT_NEAR(DisparityLoss(gt + err_top_row, gt, {}, bottom).item<double>(), 0.3 / 5, 1e-6);
  // From the truth: GT grows downwards, so the top is far (= kTop); flipped GT -> kBottom.
  auto from_truth = DisparityLossOptions().far_edge(FarEdge::kFromTruth);
  EXPECT_NEAR(DisparityLoss(gt + err_top_row, gt, {}, from_truth).item<double>(), 1.0 / 5, 1e-6);
  auto gt_flip = gt.flip(2);
  EXPECT_NEAR(DisparityLoss(gt_flip + err_top_row, gt_flip, {}, from_truth).item<double>(), 0.3 / 5, 1e-6);
  // Gradient reaches pred only through valid pixels.
  auto p = pred.clone().requires_grad_(true);
  DisparityLoss(p, gt, valid).backward();
  EXPECT_EQ(MaxAbs(p.grad().select(2, 0)), 0.0);
  EXPECT_NEAR(p.grad()[0][0][1][0].item<double>(), 0.69375 / 16, 1e-7);
}

TEST_F(ModelTest, TemporalFusionEquations) {
  TemporalFusion tf(TemporalFusionOptions().sigma_d(1.0).tau_prev(0.25).tau_next(0.5));
  auto dt = torch::zeros({1, 1, 1, 2});
  auto prev = torch::tensor({1.0f, 0.0f}).view({1, 1, 1, 2});
  auto next = torch::tensor({-10.0f, 2.0f}).view({1, 1, 1, 2});
  auto out = tf(prev, dt, next);
  EXPECT_NEAR(out[0][0][0][0].item<double>(), 0.25 * std::exp(-1.0) * 1.0 + 0.5 * std::exp(-10.0) * -10.0, 1e-6);
  EXPECT_NEAR(out[0][0][0][1].item<double>(), 0.5 * std::exp(-2.0) * 2.0, 1e-6);
  EXPECT_LT(MaxAbs(tf(torch::Tensor(), dt, torch::Tensor()) - dt), 1e-12);  // missing neighbours: no-op
  TemporalFusion learn(TemporalFusionOptions().sigma_d(1.0).tau_prev(0.25).tau_next(0.5).learnable(true));
  EXPECT_NEAR(learn->sigma_d(), 1.0, 1e-6);
  EXPECT_NEAR(learn->tau_next(), 0.5, 1e-6);
  EXPECT_LT(MaxAbs(learn(prev, dt, next) - out), 1e-6);
}

TEST_F(ModelTest, ConvexUpsampleKeepsConstantsAndScales) {
  auto d = torch::full({1, 1, 3, 4}, 2.5);
  auto mask = torch::randn({1, 9 * 64, 3, 4});
  auto up = ConvexUpsample(d, mask, 8);
  ASSERT_EQ(up.sizes(), (std::vector<int64_t>{1, 1, 24, 32}));
  EXPECT_LT(MaxAbs(up - 20.0), 1e-5);  // 8 x 2.5 everywhere, borders included
  // Zero mask logits: plain 3x3 mean of 8 d at every sub-pixel.
  auto ramp = torch::arange(12, torch::kFloat).view({1, 1, 3, 4});
  auto up2 = ConvexUpsample(ramp, torch::zeros({1, 9 * 64, 3, 4}), 8);
  EXPECT_NEAR(up2[0][0][8 + 3][8 + 5].item<double>(), 8.0 * 5.0, 1e-4);  // centre cell (1,1): mean of ramp 3x3 = 5
}

// The inference pass of ConvexUpsample gives the generic (differentiable) form's numbers:
// B = 2, factors 4 and 8, mask logits of either memory format with a wide range, edges.
TEST_F(ModelTest, ConvexUpsampleFastEqualsGeneric) {
  for (const int64_t f : {4, 8}) {
    auto d = torch::rand({2, 1, 5, 7}) * 40.0 - 5.0;
    auto mask = torch::randn({2, 9 * f * f, 5, 7}) * 6.0;
    const auto ref = ConvexUpsampleGeneric(d, mask, f);
    for (const auto fmt : {torch::MemoryFormat::Contiguous, torch::MemoryFormat::ChannelsLast}) {
      const auto fast = ConvexUpsample(d, mask.contiguous(fmt), f);
      ASSERT_EQ(fast.sizes(), ref.sizes());
      EXPECT_LT(MaxAbs(fast - ref), 1e-5 * (1.0 + MaxAbs(ref))) << "factor " << f;
    }
  }
  // With gradients needed it is the generic form, and differentiable.
  auto d = (torch::rand({1, 1, 3, 4}) * 10.0).requires_grad_(true);
  ConvexUpsample(d, torch::randn({1, 9 * 16, 3, 4}), 4).sum().backward();
  ASSERT_TRUE(d.grad().defined());
  EXPECT_NEAR(d.grad().sum().item<double>(), 4.0 * 16.0 * 12.0, 1e-3);  // convex weights: d(sum)/dd = f f f per cell
}

// ChannelsLast gives a one-channel image channels_last strides (contiguous(ChannelsLast)
// keeps NCHW ones), values unchanged; a tensor already channels_last is returned as is.
TEST_F(ModelTest, ChannelsLastForOneChannel) {
  auto x = torch::rand({2, 1, 8, 16});
  EXPECT_EQ(x.contiguous(torch::MemoryFormat::ChannelsLast).stride(1), 8 * 16);  // what libtorch does
  auto y = ChannelsLast(x);
  EXPECT_EQ(y.stride(1), 1);
  EXPECT_EQ(y.suggest_memory_format(), torch::MemoryFormat::ChannelsLast);
  EXPECT_EQ(MaxAbs(y - x), 0.0);
  auto z = torch::rand({1, 4, 8, 16}).contiguous(torch::MemoryFormat::ChannelsLast);
  EXPECT_EQ(ChannelsLast(z).data_ptr(), z.data_ptr());
}

TEST_F(ModelTest, ShapesAndDisparityScaling) {
  WhvsNet net(WhvsNetOptions{});
  auto left = torch::rand({1, 1, 64, 96}) * 2 - 1, right = torch::rand({1, 1, 64, 96}) * 2 - 1;
  auto ext = torch::randn({1, 12});
  WhvsNetOutput out;
  {
    torch::InferenceMode im;
    out = net(left, right, ext);
  }
  ASSERT_EQ(out.disparity.sizes(), (std::vector<int64_t>{1, 1, 64, 96}));
  ASSERT_EQ(out.d_match.size(), 3u);
  for (int s = 0; s < 3; ++s) {
    const int64_t h = 8 >> s, w = 12 >> s;
    EXPECT_EQ(out.d_match[s].sizes(), (std::vector<int64_t>{1, 1, h, w})) << s;
    EXPECT_EQ(out.d_scale[s].sizes(), (std::vector<int64_t>{1, 1, h, w})) << s;
    EXPECT_EQ(out.d_decoded[s].sizes(), (std::vector<int64_t>{1, 1, h, w})) << s;
    // d_match in pixels of its scale: within [0, j].
    auto j = torch::arange(w, torch::kFloat).view({1, 1, 1, w});
    EXPECT_GE(out.d_match[s].min().item<float>(), -1e-4);
    EXPECT_LE((out.d_match[s] - j).max().item<float>(), 1e-4);
  }
  // Fresh decoder (zero residual heads): each finer scale is exactly 2 x the bilinear
  // upsampling of the coarser one, and the full resolution is a convex combination of 8 x d_0.
  namespace F = torch::nn::functional;
  for (int s = 1; s >= 0; --s) {
    auto up = 2.0 * F::interpolate(out.d_decoded[s + 1], F::InterpolateFuncOptions()
                                                             .size(std::vector<int64_t>{8 >> s, 12 >> s})
                                                             .mode(torch::kBilinear)
                                                             .align_corners(false));
    EXPECT_LT(MaxAbs(out.d_decoded[s] - up), 1e-4) << s;
  }
  EXPECT_LT(MaxAbs(out.d_decoded[2] - out.d_scale[2]), 1e-6);
  // Fresh refinement stage (zero delta): every iteration returns 2 x up2(d_0) at 1/4.
  ASSERT_EQ(out.d_refined.size(), 2u);
  {
    auto up = 2.0 * F::interpolate(out.d_decoded[0], F::InterpolateFuncOptions()
                                                         .size(std::vector<int64_t>{16, 24})
                                                         .mode(torch::kBilinear)
                                                         .align_corners(false));
    for (const auto& q : out.d_refined) EXPECT_LT(MaxAbs(q - up), 1e-4);
  }
  auto d0 = out.d_decoded[0];
  EXPECT_GE(out.disparity.min().item<float>(), 8 * d0.min().item<float>() - 1e-3);
  EXPECT_LE(out.disparity.max().item<float>(), 8 * d0.max().item<float>() + 1e-3);
  // Bad input names the tensor.
  EXPECT_THROW(net(torch::rand({1, 1, 60, 96}), torch::rand({1, 1, 60, 96}), ext), whvs::Error);
  EXPECT_THROW(net(left, right, torch::randn({1, 9})), whvs::Error);
  // Three channels are accepted (averaged to gray).
  {
    torch::InferenceMode im;
    auto out3 = net(left.expand({1, 3, 64, 96}), right.expand({1, 3, 64, 96}), ext);
    EXPECT_LT(MaxAbs(out3.disparity - out.disparity), 1e-4);
  }
}

// cue_prior / cue_weight (whvs_net.h): weight 0 changes nothing; weight 1 everywhere makes
// every attention value the prior, so d_scale is the prior in px of its scale (a convex
// combination of a constant) while d_match is untouched; weight 1 on half the positions moves
// d_scale towards the prior; a prior without its weight is an error.
TEST_F(ModelTest, CuePriorReplacesOccludedCues) {
  WhvsNet net(WhvsNetOptions{});
  auto left = torch::rand({1, 1, 64, 96}) * 2 - 1, right = torch::rand({1, 1, 64, 96}) * 2 - 1;
  auto ext = torch::randn({1, 12});
  torch::InferenceMode im;
  const torch::Tensor none;
  const auto zeros = torch::zeros({1, 1, 64, 96}), ones = torch::ones({1, 1, 64, 96});
  const auto prior = torch::full({1, 1, 64, 96}, 20.0);
  const auto plain = net->forward(left, right, ext);
  const auto kept = net->forward(left, right, ext, none, none, none, prior, zeros);
  for (int s = 0; s < 3; ++s) EXPECT_LT(MaxAbs(kept.d_scale[s] - plain.d_scale[s]), 1e-5) << s;
  EXPECT_LT(MaxAbs(kept.disparity - plain.disparity), 1e-4);
  const auto all = net->forward(left, right, ext, none, none, none, prior, ones);
  for (int s = 0; s < 3; ++s) {
    EXPECT_LT(MaxAbs(all.d_scale[s] - 20.0 / double(8 << s)), 1e-4) << s;
    EXPECT_LT(MaxAbs(all.d_match[s] - plain.d_match[s]), 1e-5) << s;
  }
  auto half = zeros.clone();
  half.narrow(3, 0, 48).fill_(1.0);
  const auto towards = net->forward(left, right, ext, none, none, none, prior, half);
  const double moved = (towards.d_scale[0] - 2.5).abs().mean().item<double>();
  EXPECT_LT(moved, (plain.d_scale[0] - 2.5).abs().mean().item<double>());
  // Keys of weight 0 stay absent whatever their prior (a block aligned to every scale's cells).
  auto kw = ones.clone();
  kw.narrow(3, 64, 32).zero_();
  const auto absent = net->forward(left, right, ext, kw);
  const auto absent_prior = net->forward(left, right, ext, kw, none, none, prior, ones - kw);
  for (int s = 0; s < 3; ++s) EXPECT_LT(MaxAbs(absent_prior.d_scale[s] - absent.d_scale[s]), 1e-4) << s;
  EXPECT_THROW(net->forward(left, right, ext, none, none, none, prior), whvs::Error);
}

// WarpHorizontal samples f at x - shift: exact for a linear ramp (bilinear), zero outside.
// LocalCorrelation: with right(k) = left(k + s) the candidate o = s - d matches exactly, so on
// white-noise features the correlation peaks there (autocorrelation 1 vs ~1/sqrt(C) elsewhere).
TEST_F(ModelTest, RefineWarpAndLocalCorrelation) {
  const int64_t h = 6, w = 40;
  auto x = torch::arange(w, torch::kFloat).view({1, 1, 1, w}).expand({1, 2, h, w}).contiguous();
  auto ramp = 3.0 * x + 1.0;
  auto warped = WarpHorizontal(ramp, torch::full({1, 1, h, w}, 2.5));
  EXPECT_LT(MaxAbs(warped.narrow(3, 3, w - 3) - (3.0 * x.narrow(3, 3, w - 3) - 6.5)), 1e-4);
  EXPECT_LT(MaxAbs(warped.narrow(3, 0, 2)), 3.0);  // x - 2.5 < 0: zero padding mixes in
  EXPECT_THROW(WarpHorizontal(ramp, torch::zeros({1, 1, h, w - 1})), whvs::Error);

  const int64_t c = 64, s = 5;
  auto noise = torch::randn({1, c, h, w + s});
  auto fl = noise.narrow(3, 0, w).contiguous();
  auto fr = noise.narrow(3, s, w).contiguous();  // fr(k) = fl(k + s)
  for (double d : {1.0, 3.0, 7.0}) {
    auto corr = LocalCorrelation(fl, fr, torch::full({1, 1, h, w}, d), 4);
    ASSERT_EQ(corr.sizes(), (std::vector<int64_t>{1, 9, h, w}));
    // Interior columns (x - d - o inside the image for every o): argmax at o = s - d.
    auto am = corr.narrow(3, 12, w - 12).argmax(1) - 4;
    EXPECT_EQ((am != static_cast<int64_t>(s - d)).sum().item<int64_t>(), 0) << d;
    auto peak = corr.narrow(3, 12, w - 12).narrow(1, static_cast<int64_t>(s - d) + 4, 1);
    EXPECT_NEAR(peak.mean().item<double>(), std::sqrt(static_cast<double>(c)), 0.2 * std::sqrt(double(c)));
  }
  // Sub-pixel: d = 2.5 puts the exact match half-way between o = 2 and o = 3.
  auto corr = LocalCorrelation(fl, fr, torch::full({1, 1, h, w}, 2.5), 4).narrow(3, 12, w - 12);
  auto c2 = corr.narrow(1, 6, 1).mean().item<double>(), c3 = corr.narrow(1, 7, 1).mean().item<double>();
  EXPECT_NEAR(c2 / c3, 1.0, 0.15);
  EXPECT_GT(c2, 2.0 * corr.narrow(1, 4, 1).mean().item<double>());
}

// The inference kernel of LocalCorrelation (no gradients) gives the generic form's numbers:
// random features, fractional shifts, samples that leave the row on either side, B = 2,
// channels_last input.
TEST_F(ModelTest, LocalCorrelationFastEqualsGeneric) {
  const int64_t b = 2, c = 32, h = 5, w = 37;
  auto fl = torch::randn({b, c, h, w}), fr = torch::randn({b, c, h, w});
  auto d = torch::rand({b, 1, h, w}) * 50.0 - 10.0;  // -10 .. 40 px: some samples off both ends
  auto ref = LocalCorrelationGeneric(fl, fr, d, 4);
  torch::Tensor fast;
  {
    torch::NoGradGuard ng;
    fast = LocalCorrelation(fl.contiguous(torch::MemoryFormat::ChannelsLast), fr, d, 4);
  }
  ASSERT_EQ(fast.sizes(), ref.sizes());
  EXPECT_LT(MaxAbs(fast - ref), 1e-4 * (1.0 + MaxAbs(ref)));
  EXPECT_GT(MaxAbs(ref), 1.0);  // not all zero
  // With gradients on, LocalCorrelation is the generic (differentiable) form.
  auto dg = d.clone().requires_grad_(true);
  auto g = LocalCorrelation(fl, fr, dg, 4);
  EXPECT_TRUE(g.requires_grad());
  EXPECT_LT(MaxAbs(g.detach() - ref), 1e-6);
}

// bfloat16 convolutions (precision.h). Under BFloat16Autocast the encoders run in bfloat16,
// while the float32 islands give exactly their float32 results on the same inputs: the row
// correlation and soft-argmax, the attention over disparities, the local correlation and the
// convex upsampling (in bfloat16 a 40-px disparity would be rounded to steps of 0.25 px, and
// the correlation scores to 3 significant digits). The whole network returns float32.
TEST_F(ModelTest, BFloat16AutocastKeepsDisparityInFloat32) {
  const int64_t h = 8, w = 64, c = 32;
  auto fl = torch::randn({1, c, h, w}), fr = torch::randn({1, c, h, w});
  auto d = torch::rand({1, 1, h, w}) * 40 + 10;
  auto ref96 = torch::randn({1, 96, h, w});
  auto mask = torch::randn({1, 9 * 16, h, w}).to(torch::kBFloat16).to(torch::kFloat32);  // bf16-representable
  Correlation corr;
  Attention attn(AttentionOptions(96).kind(AttentionKind::kExact));
  torch::InferenceMode im;
  const auto c32 = corr(fl, fr).disparity, a32 = attn(ref96, d), l32 = LocalCorrelation(fl, fr, d, 4),
             u32 = ConvexUpsample(d, mask, 4);
  torch::Tensor c16, a16, l16, u16, enc16, mm16;
  {
    BFloat16Autocast bf16(true);
    EXPECT_TRUE(at::autocast::is_cpu_enabled());
    c16 = corr(fl, fr).disparity;
    a16 = attn(ref96, d);
    l16 = LocalCorrelation(fl, fr, d, 4);
    u16 = ConvexUpsample(d, mask.to(torch::kBFloat16), 4);
    mm16 = torch::matmul(fl.flatten(2).transpose(1, 2), fr.flatten(2));  // outside an island: bfloat16
    enc16 = SharedEncoder()(torch::rand({1, 1, 64, 64}));
  }
  EXPECT_FALSE(at::autocast::is_cpu_enabled());
  EXPECT_EQ(mm16.scalar_type(), torch::kBFloat16);
  EXPECT_EQ(enc16.scalar_type(), torch::kBFloat16);
  for (const auto* t : {&c16, &a16, &l16, &u16}) EXPECT_EQ(t->scalar_type(), torch::kFloat32);
  EXPECT_LT(MaxAbs(c16 - c32), 1e-5);
  EXPECT_LT(MaxAbs(a16 - a32), 1e-4);
  EXPECT_LT(MaxAbs(l16 - l32), 1e-5);
  EXPECT_LT(MaxAbs(u16 - u32), 1e-4);  // the mask as a bfloat16 convolution gives it
  // The whole network under autocast: float32 disparities.
  WhvsNet net{WhvsNetOptions{}};
  net->eval();
  UseChannelsLast(*net);
  auto ext = torch::tensor({1.f, 0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, -1.f, 0.f, 0.f}).view({1, 12});
  BFloat16Autocast bf16(true);
  auto out = net(torch::rand({1, 1, 64, 96}), torch::rand({1, 1, 64, 96}), ext);
  EXPECT_EQ(out.disparity.scalar_type(), torch::kFloat32);
  for (const auto& q : out.d_refined) EXPECT_EQ(q.scalar_type(), torch::kFloat32);
  for (const auto& q : out.d_decoded) EXPECT_EQ(q.scalar_type(), torch::kFloat32);
}

TEST_F(ModelTest, ParameterCountAndAblations) {
  WhvsNet full(WhvsNetOptions{});
  const int64_t n = CountParameters(*full);
  std::printf("WHVS-Net parameters (default options): %lld (%.2f M)\n", static_cast<long long>(n), n / 1e6);
  EXPECT_LE(n, 8'000'000);
  EXPECT_GE(n, 1'000'000);
  for (auto [name, o] : {std::pair<const char*, WhvsNetOptions>{"MS depth 2", WhvsNetOptions().num_scales(2)},
                         {"MS depth 1", WhvsNetOptions().num_scales(1)},
                         {"w/o attn.+ref.", WhvsNetOptions().use_attention(false)},
                         {"w/o refinement", WhvsNetOptions().refine_iterations(0)}}) {
    WhvsNet net(o);
    const int64_t m = CountParameters(*net);
    std::printf("  ablation %-15s %lld (%.2f M)\n", name, static_cast<long long>(m), m / 1e6);
    // The refinement stage (~0.2 M) replaces the decoder's convex x8 mask head (~0.3 M).
    if (o.refine_iterations() > 0) EXPECT_LT(m, n);
    torch::InferenceMode im;
    auto out = net(torch::rand({1, 1, 64, 64}), torch::rand({1, 1, 64, 64}), torch::zeros({12}));
    EXPECT_EQ(out.disparity.sizes(), (std::vector<int64_t>{1, 1, 64, 64}));
    EXPECT_EQ(static_cast<int64_t>(out.d_match.size()), o.num_scales());
  }
  WhvsNet no_temporal(WhvsNetOptions().use_temporal(false));
  auto d = torch::rand({1, 1, 4, 4});
  EXPECT_EQ(MaxAbs(no_temporal->fuse(d + 0.5, d, d - 0.5) - d), 0.0);
  EXPECT_GT(MaxAbs(full->fuse(d + 0.5, d, d + 0.5) - d), 0.1);
}

// A textured pair with a known 2 px shift; one AdamW step must lower the loss. The learning
// rate is 1e-5: Adam's first step moves every weight by ~lr regardless of its gradient's size,
// and at 1e-4 that overshot on a fresh network (loss 0.34 -> 6.6, measured with the first,
// wider encoder; 2.67 -> 2.21 at 1e-5 with the current one), so the
// training loop will need a warm-up.
TEST_F(ModelTest, AdamWStepLowersLoss) {
  // Without the refinement stage: its input is detached, so the loss on d_pred alone would
  // train only the stage (train_test covers the whole network with deep supervision).
  WhvsNet net(WhvsNetOptions().reference_channels({64, 80, 96}).decoder_hidden(32).refine_iterations(0));
  auto tex = torch::nn::functional::avg_pool2d(torch::rand({2, 1, 68, 68}) * 2 - 1,
                                                torch::nn::functional::AvgPool2dFuncOptions(3).stride(1));
  auto left = tex.narrow(3, 0, 64).narrow(2, 0, 64).contiguous();
  // Left pixel j matches right pixel k = j - d, i.e. right(k) = left(k + d): d = 2 px.
  auto right = tex.narrow(3, 2, 64).narrow(2, 0, 64).contiguous();
  auto gt = torch::full({2, 1, 64, 64}, 2.0);
  auto ext = torch::randn({2, 12});
  torch::optim::AdamW opt(net->parameters(), torch::optim::AdamWOptions(1e-5).weight_decay(1e-4));
  auto loss0 = DisparityLoss(net(left, right, ext).disparity, gt, {});
  opt.zero_grad();
  loss0.backward();
  opt.step();
  auto loss1 = DisparityLoss(net(left, right, ext).disparity, gt, {});
  std::printf("loss before %.5f after one AdamW step %.5f\n", loss0.item<double>(), loss1.item<double>());
  EXPECT_LT(loss1.item<double>(), loss0.item<double>() - 1e-3);  // measured drop 0.46 (earlier encoder: 0.011)
}

TEST_F(ModelTest, SaveLoadRoundTrip) {
  for (int64_t refine : {0, 3}) {
  auto o = WhvsNetOptions().num_scales(2).refine_iterations(refine).refine_radius(refine ? 2 : 4).attention_key_dim(16).reference_channels({64, 96}).decoder_hidden(48)
               .temporal(TemporalFusionOptions().sigma_d(0.7).tau_prev(0.1).tau_next(0.2));
  WhvsNet net(o);
  {
    // Move the zero-initialised layers away from zero so that the comparison means something.
    torch::NoGradGuard ng;
    for (auto& p : net->parameters()) p.add_(torch::randn_like(p) * 0.01);
  }
  const auto path = (std::filesystem::temp_directory_path() / "whvs_model_test_ckpt.pt").string();
  SaveWhvsNet(net, path);
  auto loaded = LoadWhvsNet(path);
  std::filesystem::remove(path);
  EXPECT_EQ(loaded->options.num_scales(), 2);
  EXPECT_EQ(loaded->options.refine_iterations(), refine);
  EXPECT_EQ(loaded->options.refine_radius(), refine ? 2 : 4);
  EXPECT_EQ(loaded->options.attention_key_dim(), 16);
  EXPECT_EQ(loaded->options.reference_channels(), (std::vector<int64_t>{64, 96}));
  EXPECT_DOUBLE_EQ(loaded->options.temporal().sigma_d(), 0.7);
  torch::InferenceMode im;
  auto l = torch::rand({1, 1, 32, 48}), r = torch::rand({1, 1, 32, 48}), e = torch::randn({1, 12});
  auto a = net(l, r, e).disparity, b = loaded(l, r, e).disparity;
  EXPECT_GT(MaxAbs(a), 0.0);
  EXPECT_EQ(MaxAbs(a - b), 0.0);
  }
  EXPECT_THROW(LoadWhvsNet("/nonexistent/whvs.pt"), whvs::Error);
}

}  // namespace
}  // namespace whvs::model
