// WHVS-Net, the composed stereo network (paper §2.2, Fig. 2; §4.1-4.3).
//
//   left, right [B, C, H, W] in [-1, 1]  (C = 1 grayscale; C = 3 is averaged to gray when
//                                          in_channels = 1), H, W multiples of 8 * 2^(num_scales-1)
//   extrinsics  [B, 12] = [vec(R) row-major, T] (cam0 -> cam1, OpenCV/WASS convention);
//                the FiLM layer sees T / |T| (the baseline's direction, not its length: with
//                the plane-warped input the residual does not scale with the baseline)
//
//   F_L, F_R   = SharedEncoder(left), SharedEncoder(right)         1/8, D = feature_dim  (Eq. 6)
//   F_L, F_R  <- Film(F, extrinsics)                                (Eq. 8, shared FiLM)
//   F'_s       = ReferenceEncoder(left), s = 0..num_scales-1        1/8, 1/16, 1/32       (Eq. 7)
//   d_match,s  = Correlation(pool_{2^s} F_L, pool_{2^s} F_R)       (Eqs. 9-13; features of
//                the coarser scales are 2^s x 2^s average pools of the 1/8 features)
//   d_scale,s  = Attention_s(F'_s, d_match,s)                       (Eq. 14)
//   d_pred     = Decoder(F'_s, d_scale,s, d_match,s)                coarse-to-fine + convex x8
//                (refine_iterations = 0, the paper's network), or, by default,
//   d_pred     = Refine(left, right, d_decoded,0)                  local correlation at 1/4
//                around the decoder's estimate + convex x4 (refine.h; our addition)
//   d_t        = TemporalFusion(d_{t-1}, d_t, d_{t+1})              (Eqs. 15-16; fuse(), used by
//                the sequence pipeline at inference, not inside forward())
//
// Ablations of Table 3: use_temporal = false ("w/o temporal": fuse() returns d_t);
// num_scales = 2 / 1 ("MS depth 2 / 1"); use_attention = false ("w/o attn. + ref.": no
// reference encoder and no attention: d_scale,s = d_match,s and the decoder's context is the
// pooled left features).
//
// Design choices (measured, see attention.h and docs/whvsnet.md): feature_dim D = 128 for the
// correlation (cheap: 1/8 correlation is ~0.85 GFLOP), attention key_dim D_a = 32; exact
// global attention at 1/16 and 1/32, linear global attention at 1/8 (attention_kind_eighth).
// Parameter count with the defaults: see docs/whvsnet.md (target <= 8 M; the paper's is 7.9 M).
#pragma once

#include <string>
#include <vector>

#include <torch/torch.h>

#include "whvs/model/attention.h"
#include "whvs/model/correlation.h"
#include "whvs/model/decoder.h"
#include "whvs/model/encoders.h"
#include "whvs/model/film.h"
#include "whvs/model/refine.h"
#include "whvs/model/temporal_fusion.h"

namespace whvs::model {

struct WhvsNetOptions {
  TORCH_ARG(int64_t, in_channels) = 1;
  TORCH_ARG(int64_t, feature_dim) = 128;  // D of F_L, F_R (correlation, Eq. 9)
  TORCH_ARG(std::vector<int64_t>, reference_channels) = std::vector<int64_t>{96, 128, 160};  // F'_s
  TORCH_ARG(int64_t, num_scales) = 3;     // 3 (full), 2, 1: Table 3 "MS depth"
  TORCH_ARG(bool, use_attention) = true;  // false: Table 3 "w/o attn. + ref."
  TORCH_ARG(bool, use_temporal) = true;   // false: Table 3 "w/o temporal"
  TORCH_ARG(int64_t, attention_key_dim) = 32;     // D_a
  TORCH_ARG(int64_t, attention_block_size) = 512; // queries per block (exact attention)
  TORCH_ARG(AttentionKind, attention_kind_eighth) = AttentionKind::kLinear;  // at 1/8
  TORCH_ARG(AttentionKind, attention_kind_coarse) = AttentionKind::kExact;   // at 1/16, 1/32
  TORCH_ARG(int64_t, decoder_hidden) = 96;
  TORCH_ARG(int64_t, refine_iterations) = 2;  // 0: no 1/4 refinement stage (the paper's network)
  TORCH_ARG(int64_t, refine_radius) = 4;      // px at 1/4
  TORCH_ARG(int64_t, refine_channels) = 32;   // features at 1/4
  TORCH_ARG(int64_t, max_disparity) = 0;  // full-resolution px; 0 = no limit besides k <= j
  // The input convention the network is trained for (stereo/whvs_estimator.h, train/dataset.h):
  // the right view warped by the sea-plane disparity less this margin, so that the waves'
  // residual disparity lies in [0, 2 x margin] px whatever the rig.
  TORCH_ARG(int64_t, residual_margin) = 32;
  TORCH_ARG(bool, channels_last) = true;  // run the convolutions in channels_last (CPU: faster)
  TORCH_ARG(TemporalFusionOptions, temporal) = TemporalFusionOptions();


 public:  // (TORCH_ARG leaves the section private)
  // Throws whvs::Error naming the field if a value is out of range.
  void Check() const;
};

struct WhvsNetOutput {
  torch::Tensor disparity;               // d_pred [B, 1, H, W], full-resolution pixels
  std::vector<torch::Tensor> d_match;    // per scale s (0 = 1/8), pixels of that scale
  std::vector<torch::Tensor> d_scale;    // after attention (= d_match without attention)
  std::vector<torch::Tensor> d_decoded;  // decoder estimate per scale, pixels of that scale
  std::vector<torch::Tensor> d_refined;  // refinement iterations at 1/4, pixels of 1/4 (empty without)
};

class WhvsNetImpl : public torch::nn::Module {
 public:
  explicit WhvsNetImpl(const WhvsNetOptions& options = {});

  // key_weight [B, 1, H, W] in [0, 1] (optional): how far each left pixel may serve as an
  // attention key (0 = occluded: in the left view or, by the caller's estimate of its match, in
  // the right one). right_weight [B, 1, H, W] in [0, 1] (optional): how far each right pixel
  // may serve as a correlation candidate (0 = occluded in the right view). Both are
  // average-pooled to each scale; without them every key and candidate weighs 1 (as trained).
  // norm_weight [2B, 1, H, W] in [0, 1] (optional): the position weights of the left then the
  // right images for every encoder's GroupNorm statistics (encoders.h; 0 = occluded), so that
  // an occluder does not shift the normalisation of the whole image; without it, as trained.
  // cue_prior [B, 1, H, W] with cue_weight [B, 1, H, W] in [0, 1] (optional, together): the
  // caller's estimate of each left pixel's disparity (full-resolution px, as the output) and
  // how far it replaces the pixel's own cue as the attention's value: at scale s the value is
  // (1 - p) d_match + p prior (p = cue_weight pooled to s, prior pooled and in px of s); keys
  // are still weighted by key_weight. The attention's value is a disparity, so removing a wide
  // block of keys moves the weighted mean that every query sees (the non-overlap band of the
  // occlusion study: +1.0 / +1.7 px over the bottom bands, scripts/whvsnet-strip-bias.py);
  // keeping them with a plausible cue does not.
  WhvsNetOutput forward(const torch::Tensor& left, const torch::Tensor& right, const torch::Tensor& extrinsics,
                        const torch::Tensor& key_weight = {}, const torch::Tensor& right_weight = {},
                        const torch::Tensor& norm_weight = {}, const torch::Tensor& cue_prior = {},
                        const torch::Tensor& cue_weight = {}, const torch::Tensor& candidate_centre = {});

  // Temporal fusion of the disparities of t-1, t, t+1 (either neighbour may be undefined);
  // returns d_t unchanged when use_temporal is false.
  torch::Tensor fuse(const torch::Tensor& d_prev, const torch::Tensor& d_t, const torch::Tensor& d_next);

  // Sets max_disparity (full-resolution px; 0 = none) on the options and every correlation
  // scale (they have no weights, so a trained network can be given another search window).
  void set_max_disparity(int64_t px);
  // candidate_centre [B, 1, H, W] of forward (optional; full-resolution px, as the output): a
  // disparity guess per left pixel; with a candidate window of half-width px > 0 the
  // correlation of every scale keeps only the candidates within px / 2^(3+s) of the guess
  // (correlation.h). Where the matching is flat (low texture), Eq. 12's soft-argmax drifts
  // towards the middle of its candidates: around the guess rather than 96 px above the shift.
  void set_candidate_window(double px);
  double candidate_window() const { return candidate_window_; }

  // Multiple of which H and W must be.
  int64_t size_multiple() const { return 8 << (options.num_scales() - 1); }

  WhvsNetOptions options;
  SharedEncoder encoder{nullptr};
  Film film{nullptr};
  ReferenceEncoder reference{nullptr};  // null when !use_attention
  std::vector<Attention> attention;     // per scale; empty when !use_attention
  std::vector<Correlation> correlation; // per scale
  Decoder decoder{nullptr};
  Refine refine{nullptr};               // null when refine_iterations = 0
  TemporalFusion temporal{nullptr};

 private:
  double candidate_window_ = 0;  // full-resolution px; 0 = off
};
TORCH_MODULE(WhvsNet);

// Number of trainable scalars.
// Stores every 4-D weight (the convolutions') in channels_last order, the layout the CPU
// convolutions of an inference pass are fastest with (with float32 weights left in NCHW
// order, the 1/4 refinement stage alone takes ~4x longer). Values are unchanged.
void UseChannelsLast(torch::nn::Module& module);

int64_t CountParameters(const torch::nn::Module& module);

// Checkpoint: options + weights (+ buffers) in one torch::save archive; load builds the
// network from the stored options and moves it to `device`.
void SaveWhvsNet(const WhvsNet& net, const std::string& path);
WhvsNet LoadWhvsNet(const std::string& path, const torch::Device& device = torch::kCPU);

}  // namespace whvs::model
