// Training data for WHVS-Net: the rectified pairs and exact disparities of `whvs synth`
// runs (scripts/make-training-data.py renders a randomized set), sampled as random crops.
//
// A data folder is a `whvs synth` output (rectified/cam0|cam1/NNNNNN.png, gt/disparity/
// NNNNNN.pfm, gt/valid/NNNNNN.png, config/ext_R.xml, ext_T.xml) or a folder of such runs.
// rectified/cam0 is the left (reference) image of the disparities.
//
// A crop (SampleBatch) is H x W pixels of the left image at (u0, v0) and the same window of
// the right image warped by the frame's sea-plane disparity less residual_margin m, as at
// inference (stereo/whvs_estimator.h): right'(u, v) = right(u - base(u, v), v), base = d_p - m,
// bicubic, edge pixels replicated. The target is the residual d' = (d - base) / (1 - a), kept
// where it lies in [0, 2m] (the causal mask k <= j of Eq. 10 and the correlation's 2m
// candidates). d_p is the frame's plane as inference estimates it (sparse matches; StereoFrame
// ::plane), its offset jittered uniformly by +-plane_jitter px per crop: the network sees
// residuals of every rig alike, never the absolute disparities.
//
// Occlusion augmentation (CropOptions::occlusion_probability > 0; paper Fig. 5):
// with that probability a crop gets occluders painted into each view independently (each
// camera its own spray, glare or drops), drawn by synth/occlusion.h's generator: "localized"
// blobs or "distributed" speckles (equally likely), at a ratio uniform in [0.02,
// occlusion_max_ratio] and a grey value uniform in [occlusion_dn_low, occlusion_dn_high] per
// view (spray and glare are bright). Speckles are drawn on the crop itself; blobs on a
// virtual frame of `occlusion_frame` pixels (their radii are 5-11% of its sqrt(area), as in
// `whvs study occlusion` on the paper's 1632x1280 region) drawn at half resolution, of which
// the crop is a random window, so a crop may hold part of a blob or none. The ground truth is
// unchanged and stays valid under the occluders: the network learns to carry the surface
// through them from its surroundings, as the paper asks of it.
// With CropOptions::occlusion_fill_probability > 0, that fraction of the occluded crops has
// its occluders *filled* instead of painted: each view's occluded pixels replaced by the
// smooth push-pull fill of the pixels around them (stereo/photometric.h FillMaskedPixels,
// what `whvs reconstruct --method whvs --mask-fill` and `whvs study occlusion --nn-mask known`
// do with a known mask), so the network also learns textureless patches.
#pragma once

#include <array>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <torch/torch.h>

#include "whvs/stereo/plane_prior.h"

namespace whvs::train {

struct StereoFrame {
  bool labeled = true;         // false: a pair without ground truth (LoadUnlabeledFrames)
  std::string name;            // run/NNNNNN, for messages
  std::filesystem::path file;  // its ground-truth disparity (run/gt/disparity/NNNNNN.pfm), for messages
  cv::Mat left, right;         // CV_8UC1 rectified
  cv::Mat disparity;           // CV_32FC1, NaN invalid (empty when unlabeled)
  cv::Mat valid;               // CV_8UC1, 255 = visible in both views (unlabeled: usable, see below)
  std::vector<float> extrinsics;  // [vec(R) row-major, T (m)], cam0 -> cam1
  float disparity_min = 0, disparity_max = 0;  // over valid pixels
  DisparityPlane plane;        // the sea-plane disparity d_p = a u + b v + c (see above)
  std::string run;             // unlabeled: the run folder it came from
  long index = -1;             // unlabeled: its frame number (the file name NNNNNN; -1 when not a number)
};

// Every frame of the runs under `folders`. Throws whvs::Error naming the file when something
// is missing or inconsistent (sizes, a disparity without its images, non-finite extrinsics, a
// run without disparities), or when no frame is found.
std::vector<StereoFrame> LoadStereoFrames(const std::vector<std::filesystem::path>& folders);

// Pairs without ground truth, for self-supervised training (`whvs train --unlabeled`): every
// frame of the `whvs reconstruct --write-rectified` runs under `folders` (a run, or a folder of
// runs): rectified/left|right/NNNNNN.png (left = the reference view), rectified/mask/NNNNNN.png
// when present (255 = a left pixel from inside the raw image, outside the run's masks),
// config/ext_R.xml, ext_T.xml. The frame's `valid` is where the crops may draw pixels from:
// the mask (or, without one, every pixel) where the left view is inside the rectified image
// (non-zero). Its plane is estimated from the pair (sparse matches), as at inference. Throws
// whvs::Error naming the file when a view is missing or unreadable, the views differ in size,
// the plane cannot be estimated, or no frame is found.
std::vector<StereoFrame> LoadUnlabeledFrames(const std::vector<std::filesystem::path>& folders);

struct CropOptions {
  int height = 256, width = 512;
  int residual_margin = 32;    // px, m above (the network's residual_margin)
  double plane_jitter = 4.0;   // px, see above
  double min_valid = 0.6;      // crops with fewer valid pixels are redrawn
  // Photometric augmentation, drawn independently per view: gain, gamma, additive noise.
  double gain_jitter = 0.15, gamma_jitter = 0.15, noise_dn = 2.0;
  // Occlusion augmentation (see above); 0 = off (the default, and runs that record none).
  double occlusion_probability = 0.0;
  double occlusion_max_ratio = 0.3;
  int occlusion_dn_low = 160, occlusion_dn_high = 255;
  int occlusion_frame_width = 1632, occlusion_frame_height = 1280;
  double occlusion_fill_probability = 0.0;  // of the occluded crops: filled smoothly, not painted
};

// The temporal term of `whvs train --unlabeled` (model/self_supervised_loss.h
// TemporalConsistency) needs three frames of one run in a row: the positions in `frames` of
// the unlabeled frames whose run also holds the frames numbered one before and one after
// (frames[k - 1], frames[k + 1], as LoadUnlabeledFrames orders them), all three of one size.
std::vector<int> TemporalCentres(const std::vector<StereoFrame>& frames);

struct Batch {
  torch::Tensor left, right;   // [B, 1, H, W] in [-1, 1]
  torch::Tensor disparity;     // [B, 1, H, W] residual disparity d' (see above), 0 where invalid
  torch::Tensor valid;         // [B, 1, H, W] float 0/1 (unlabeled frames: the usable pixels, d' = 0)
  torch::Tensor extrinsics;    // [B, 12]
  std::vector<DisparityPlane> base;  // per sample: the plane the right view is warped by
};

// Random crops from random frames (uniform over frames). Throws whvs::Error naming the frame
// when one is smaller than the crop or no crop with valid pixels is found in 10000 draws.
Batch SampleBatch(const std::vector<StereoFrame>& frames, int batch_size, const CropOptions& options,
                  std::mt19937_64& rng);

// Crops of three frames in a row at one place each: for each sample a centre from `centres`
// (TemporalCentres), a place where each of the three frames has at least min_valid usable
// pixels (relaxed after 100 draws as SampleBatch), and the centre frame's plane less the margin,
// its offset jittered, as the base of all three (so their residuals are comparable pixel by
// pixel); no photometric augmentation, no occluders. Returns the batches of frames t - 1, t, t + 1.
std::array<Batch, 3> SampleTemporalTriplets(const std::vector<StereoFrame>& frames, const std::vector<int>& centres,
                                            int batch_size, const CropOptions& options, std::mt19937_64& rng);

// One crop at a given place, right view warped by `base`, no augmentation (validation). With `occlusion_seed`
// >= 0 the crop gets the occluders of that seed (same generator and ranges as the
// augmentation, always applied), for a deterministic occluded validation set.
// `smooth`: those occluders filled from their surroundings instead of painted (see above).
Batch FixedCrop(const StereoFrame& frame, int u0, int v0, const DisparityPlane& base, const CropOptions& options,
                int64_t occlusion_seed = -1, bool smooth = false);

// The occluders of one view of one crop (CV_8UC1 height x width, 255 = occluded): pattern,
// ratio and layout drawn from `rng` as described above.
cv::Mat DrawCropOcclusion(const CropOptions& options, std::mt19937_64& rng);

// Deterministic validation crops: `per_frame` crops per frame on a regular layout inside the
// valid area, each warped by the frame's plane less the margin (no jitter).
// With `occluded`, the same crops with the occluders of seed 1000 + crop index. Throws
// whvs::Error naming the frame when one is smaller than the crop, or when no crop qualifies.
std::vector<Batch> ValidationCrops(const std::vector<StereoFrame>& frames, int per_frame, const CropOptions& options,
                                   bool occluded = false);

// Throws whvs::Error naming the frame's file unless a crop of `options` fits in it.
void CheckCropFits(const StereoFrame& frame, const CropOptions& options);

// 8-bit image -> float tensor [1, 1, H, W] in [-1, 1].
torch::Tensor ImageToTensor(const cv::Mat& gray8);

}  // namespace whvs::train
