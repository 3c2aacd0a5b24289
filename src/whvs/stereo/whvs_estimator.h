// WHVS-Net as a DisparityEstimator ("whvs"; built when libtorch is, WHVS_HAVE_MODEL).
//
// Rig-independent input: the network sees the left view and the right view warped by the
// frame's sea-plane disparity (the plane prior's sparse fit, SetDisparityGuess;
// stereo/plane_prior.h) less the model's residual margin m (model/whvs_net.h,
// residual_margin, 32 px for the shipped model): right'(u, v) = right(u - base(u, v), v) with
// base = d_p - m, bicubic, edge pixels replicated (WarpRightByPlane). The waves' residual
// d' = (d - base) / (1 - a) then lies in [0, 2m] whatever the baseline, height, pitch, focal
// length or image size, as in training (train/dataset.h), and the correlation's candidates are
// limited to those 2m px (set_max_disparity). Without a guess, base = min_disparity.
// The region is cut into horizontal strips of strip_rows rows (overlapping by strip_overlap
// rows; each output row is taken from the strip where it is furthest from a strip edge); a
// strip's window starts 2m + 16 px left of the region, as far as the image allows (the
// first columns' matches lie left of them; WhvsNetOptions.left_context = false: at the
// region's edge). Strip width and height are padded to the network's multiple (replicated
// edge pixels). Output: d = base + (1 - a) d' inside the region, NaN outside it and where
// u - d < 0 (the match is outside the right image).
//
// The model file: WhvsNetOptions.model, else $WHVS_MODEL, else models/whvsnet.pt of the
// source tree (WHVS_MODELS_DIR, compiled in). Runs on CPU (or "cuda" when libtorch has it),
// in torch::InferenceMode, with the threads of DisparityOptions.threads (0 = all cores):
// WhvsNetOptions.parallel "strips" runs a frame's strips on min(threads, strips) parallel
// threads, each with threads / that many libtorch threads (one on a 2-core machine), so that
// no OpenMP team spin-waits for a thread that another process has descheduled (beside a busy
// loop on one of two cores a frame took 1.4x its idle time, against 3.3x with "ops", libtorch's
// threads inside one strip at a time, which is 3-14% faster on an idle two-core CPU: 7 strips do
// not share out evenly over 2 threads; bench/whvsnet-speed.sh, docs/whvsnet.md). "auto" (the
// default) takes strips for a frame when other processes kept over a quarter of a core busy
// since the previous one (core/cpu_load.h), else ops; the two differ in rounding only. On cuda
// strips run one at a time;
// convolution weights in channels_last order. WhvsNetOptions.precision "bf16" runs the
// convolutions in bfloat16 and everything that carries a disparity in float32
// (model/precision.h); "auto" (the default) picks bf16 on a CPU with AVX512-BF16 (where it is
// faster with the same accuracy, README) and fp32 elsewhere and on cuda.
// Temporal fusion (Eqs. 15-16) is Fuse(), called by the sequence pipeline on the raw
// disparities of t-1, t, t+1.
// Masks (SetMasks): the network's attention (Eq. 14) spreads each position's disparity cue
// over the whole strip, so an occluder's wrong matches pull every similar-looking pixel of
// the strip (an unmasked blob of spray in one view moved a whole 256-row strip by ~20 px in
// the occlusion study). With masks, a left pixel is no attention key (weight 0, average-pooled
// to each scale) when it is masked, or when its match by the frame's sea-plane guess lands on
// a masked right pixel (the right mask grown by key_mask_margin px for this: the guess is a
// few px off the true match); except in a wide masked region (one holding a disk of
// key_prior_radius px, in the left mask or, for the match, in the right mask grown as above):
// with a guess, both views' masks given and WhvsNetOptions.key_prior (the default) such a
// position stays a key whose value is the guess's d - shift (model/whvs_net.h cue_prior). The
// attention's value is a disparity, so removing a wide block of keys moves the mean every
// query sees: in the occlusion study's non-overlap case (the band is widest at the bottom of
// the region) the removed keys raised the region's last two 128-row bands by +1.0 / +1.7 px;
// with the prior they are at +0.2 / +0.4 px, as without masks (
// scripts/whvsnet-strip-bias.py, docs/whvsnet.md). Speckles stay removed (with the prior on
// them too, the study's 15% speckle row was worse in an experimental build), and with the
// right mask only the prior was worse on the guard crop (experimental build), hence both masks. A masked
// right pixel is no correlation candidate (weight 0 in Eq. 11's softmax). The left mask and
// the candidates' right mask are used as given: grown, speckle leaves few keys or candidates
// (measured worse, README). A strip with under 5% usable keys (or candidates) keeps the
// trained weighting for them. When both views'
// masks are given (either may be all usable), they are also the position weights of the
// encoders' GroupNorm statistics (model/encoders.h): without them a bright blob or a black
// crop changes the normalisation, and so the features, of every pixel of the strip; with
// one view's occluders unknown the two views would be normalised over different content,
// which was measured worse. Queries are
// unchanged, so masked pixels still get values (the pipeline drops them). Without masks the
// network runs exactly as trained.
#pragma once

#include <memory>
#include <string>

#include "whvs/stereo/disparity_estimator.h"

namespace at {
class Tensor;
}
#include "whvs/stereo/plane_prior.h"

namespace whvs {

class WhvsEstimator : public DisparityEstimator {
 public:
  explicit WhvsEstimator(const DisparityOptions& options);
  ~WhvsEstimator() override;
  cv::Mat Compute(const cv::Mat& left, const cv::Mat& right) override;
  std::string name() const override { return "whvs"; }
  void SetDisparityGuess(const DisparityPlane& plane) override { guess_ = plane, has_guess_ = true; }
  void SetMasks(const cv::Mat& left, const cv::Mat& right) override;
  // d_t fused with its neighbours (either may be empty: it is then left out); NaN stays NaN.
  cv::Mat Fuse(const cv::Mat& prev, const cv::Mat& cur, const cv::Mat& next) const override;
  bool temporal() const override;
  std::string model_path() const { return model_path_; }
  long long parameters() const;

  // The model file that Create would load for `options` (see above); throws when none exists.
  static std::string ResolveModelPath(const std::string& requested);
  // "fp32" or "bf16": what WhvsNetOptions.precision means on this machine.
  static std::string ResolvePrecision(const DisparityOptions& options);
  std::string precision() const { return bf16_ ? "bf16" : "fp32"; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  DisparityOptions options_;
  std::string model_path_;
  DisparityPlane guess_;
  bool has_guess_ = false;
  bool masks_both_ = false;  // SetMasks got a mask for each view (GroupNorm position weights)
  cv::Mat prior_left_, prior_right_;  // SetMasks: 255 = a masked region whose keys get the guess as cue
  cv::Mat key_left_, key_right_, candidates_right_;  // candidates: the right mask as given (not grown)  // SetMasks, grown by key_mask_margin (255 = usable, 0 = masked)
  bool bf16_ = false;
  int threads_ = 1;  // DisparityOptions.threads resolved (0 = the process's cores)
  bool StripsInParallel() const;  // this frame's layout (parallel, "auto": from the CPU's load)
  struct StripMaps;  // a strip's mask-derived maps (keys, candidates, GroupNorm weights, key prior)
  struct StripPlan;  // the region's strips and their windows
  StripPlan PlanStrips(const cv::Mat& left) const;
  at::Tensor StripResidual(const cv::Mat& left, const cv::Mat& right, const StripPlan& plan, size_t k) const;
  static void WriteStrip(const StripPlan& plan, size_t k, const at::Tensor& residual, cv::Mat& out);
  StripMaps MaskMaps(const cv::Size& size, const DisparityPlane& base, const cv::Rect& window) const;
};

}  // namespace whvs
