// Disparity estimation on a rectified pair: the interface every method implements (the SGBM
// and BM baselines, WHVS-Net in a libtorch build) and its factory, which creates the methods
// registered in stereo/disparity_method.h.
// Convention: the left image is the reference; disparity d = u_left - u_right >= 0 in pixels,
// CV_32FC1, NaN where the method gives no value.
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace whvs {

// The matching window of the OpenCV block matchers (methods sgbm and bm); WASS's documented
// SGBM defaults.
struct BlockMatchingOptions {
  int block_size = 13;           // matching window, px (odd)
  int uniqueness_ratio = 1;      // percent
  int prefilter_cap = 60;
  int speckle_window = 0;        // px; 0 disables speckle filtering
  int speckle_range = 16;        // px (x16 internally, as OpenCV)
  int disp12_max_diff = -1;      // left-right check tolerance, px; < 0 disables
  void Check() const;            // throws whvs::Error naming the field
};

// StereoSGBM only.
struct SgbmOptions {
  int p1 = 0, p2 = 0;            // smoothness penalties; 0 = WASS defaults 2 w^2 and 64 w^2 (w = block size)
  bool full_dp = false;          // SGBM MODE_HH (8 paths) instead of 5-path
  void Check(const BlockMatchingOptions& block) const;  // the defaults of p1, p2 depend on the block size
};

// StereoBM only.
struct BmOptions {
  // The prefilter: "normalized" (local mean removed and divided by the local contrast over
  // prefilter_size; measured better on sea images) or "xsobel" (OpenCV's default).
  std::string prefilter = "normalized";
  int prefilter_size = 9;        // normalized prefilter window, odd, 5..255
  int texture_threshold = 10;    // minimum window texture (OpenCV's units); 0 disables
  void Check(const BlockMatchingOptions& block) const;  // also BM's limits of the block options
};

// WHVS-Net only (stereo/whvs_estimator.h).
struct WhvsNetOptions {
  std::string model;             // weights file; empty = $WHVS_MODEL or the shipped models/whvsnet.pt
  std::string device = "cpu";    // cpu | cuda
  std::string precision = "auto";  // auto | fp32 | bf16 (bfloat16 convolutions, CPU; auto: bf16 where the CPU has AVX512-BF16)
  bool temporal = true;          // fuse t-1, t, t+1 (Eqs. 15-16) in the sequence pipeline
  int strip_rows = 256, strip_overlap = 64;  // px
  std::string parallel = "auto";  // auto | strips (one thread per strip, one libtorch thread each) | ops (libtorch's threads, one strip at a time)
  bool left_context = true;      // the network's window starts left of the region (whvs_estimator.h)
  int key_mask_margin = 16;      // px: the right mask grown by this for the attention keys' matches (SetMasks)
  bool key_prior = true;         // wide masked regions' keys keep their place with the sea-plane guess as cue (whvs_estimator.h)
  int key_prior_radius = 8;      // px: ... regions that hold a disk this wide; narrower ones are no keys (0 = every masked pixel)
  void Check() const;            // throws whvs::Error naming the field
};

// The options of every method (stereo/disparity_method.h lists the methods of this build and
// the options each one uses).
struct DisparityOptions {
  std::string method = "sgbm";  // sgbm | bm | whvs (WHVS-Net, when built with libtorch)
  // Search range [min_disparity, min_disparity + num_disparities), px. num_disparities <= 0
  // means "not set": the caller (pipeline) sets it from the geometry or from sparse matches
  // (EstimateDisparityRange); Create() rejects an unset range.
  int min_disparity = 0;
  int num_disparities = 0;       // rounded up to a multiple of 16 by the estimators
  bool clahe = false;            // contrast-limited histogram equalization before matching
  double clahe_clip = 2.0;
  int threads = 0;               // 0 = all cores (cv::setNumThreads)
  cv::Rect roi;                  // compute only here (left image; empty = the whole image)
  std::vector<float> extrinsics; // [vec(R), T] cam0 -> cam1 for the FiLM layer; empty = R = I, T = (-1, 0, 0)
  BlockMatchingOptions block;    // sgbm and bm
  SgbmOptions sgbm;
  BmOptions bm;
  WhvsNetOptions whvs;
  // The common fields and the options of `method` (the other methods' are not looked at);
  // throws whvs::Error naming the field.
  void Check() const;
};

struct DisparityPlane;

class DisparityEstimator {
 public:
  virtual ~DisparityEstimator() = default;
  // left/right: rectified 8-bit grayscale images of equal size. Returns CV_32FC1 disparity
  // of the left image (NaN invalid). Throws whvs::Error on bad input (sizes, types).
  virtual cv::Mat Compute(const cv::Mat& left, const cv::Mat& right) = 0;
  virtual std::string name() const = 0;
  // A prior disparity of the frame to come (the sea plane's); methods that do not use one ignore it.
  virtual void SetDisparityGuess(const DisparityPlane& /*plane*/) {}
  // Where the rectified left / right images have no usable data (8-bit, image-sized, 0 =
  // masked: an occluder, not sea; either may be empty = nothing masked), for every frame to
  // come until set again. Methods that cannot use them ignore them; the pipeline drops the
  // disparities of masked pixels whatever the method (pipeline/reconstruct.h).
  virtual void SetMasks(const cv::Mat& /*left*/, const cv::Mat& /*right*/) {}
  // Temporal fusion (WHVS-Net, Eqs. 15-16): when temporal() is true the sequence pipeline
  // passes Fuse() the raw Compute() results of frames t-1, t, t+1 (an empty neighbour is
  // left out) and uses its result as frame t's disparity.
  virtual bool temporal() const { return false; }
  virtual cv::Mat Fuse(const cv::Mat& /*prev*/, const cv::Mat& cur, const cv::Mat& /*next*/) const { return cur.clone(); }
  // The estimator of options.method from the registry (stereo/disparity_method.h): "sgbm" ->
  // SgbmEstimator, "bm" -> BmEstimator, "whvs" -> WhvsEstimator (with libtorch); checks the
  // options first; unknown method: whvs::Error listing the known.
  static std::unique_ptr<DisparityEstimator> Create(const DisparityOptions& options);
  // The methods of this build (DisparityMethodNames).
  static std::vector<std::string> Methods();
};

struct DisparityRange {
  int min_disparity = 0;
  int num_disparities = 0;
  int matches = 0;               // sparse matches used
  // The low and high percentiles of the matches' disparities before widening, px.
  double low = 0, high = 0;
  // The matches used, (u_left, v_left, d) px, e.g. as sparse seeds or for diagnostics.
  std::vector<cv::Point3f> sparse;
};

// The knobs of EstimateDisparityRange (the defaults are what the two-argument form uses).
struct DisparityRangeOptions {
  std::string detector = "orb";  // orb | akaze (both give binary descriptors, Hamming)
  // Images wider than this are matched at working_width (INTER_AREA) and the disparities
  // scaled back: the features see the same texture scale at any camera resolution (at
  // 2456 px the soft near-field texture gave too few matches), and it is faster. 0 = never.
  int working_width = 1280;
  int max_features = 20000;      // features kept per image, spread over the grid below
  int grid = 8;                  // bucketing: the strongest max_features / grid^2 per cell of a
                                 // grid x grid partition (sea texture is uneven: glints and
                                 // far field are strong, the near field is soft)
  bool equalize = true;          // CLAHE (clip 2, 8x8 tiles) on both images before detection
  double ratio = 0.8;            // Lowe's ratio test: best Hamming distance < ratio x second best
  double row_tolerance = 1.0;    // |v_left - v_right| allowed for a match, px at working_width
  // true: each left feature is matched among the right features on its row only (ratio
  // test and mutual check within the row); false: brute force over all, then the row check.
  bool row_search = true;
  // Neighbour check: a match is kept when its d is within max(2 working px, consistency x median)
  // of the median d of the matches within neighbour_radius x max(width, height) of it.
  double consistency = 0.1;      // 0 disables
  double neighbour_radius = 0.05;
  double low_percentile = 1, high_percentile = 99;
  double margin = 0.25;          // widening, fraction of (high - low) on each side
  // false: only d > 0 is kept (left reference, parallel rectification) and min >= 0.
  // true: negative disparities are kept too (e.g. a rectification with shifted centres).
  bool allow_negative = false;
  int min_matches = 50;          // fewer is an error
  // Left-image region whose disparities the range is for (e.g. the reconstruction region);
  // empty = the whole image. Features are still detected on the whole images.
  cv::Rect region;
  void Check() const;
};

// Search range from sparse feature matches between the rectified images (same rows within
// a pixel): the 1st..99th percentiles of their disparities, widened by `margin` (fraction)
// and rounded out to multiples of 16. Throws whvs::Error when fewer than 50 matches.
// Steps: CLAHE; ORB (or AKAZE) features bucketed over a grid; matching along rows with ratio
// test and mutual check; d > 0; neighbour-consistency filter; percentiles; margin; rounding
// (min_disparity down, >= 0 unless allow_negative and negative disparities exist; the end
// min + num up, so that the widened high percentile is searched).
// Measured on the synthetic A1 sea at 1228x1029: ~2000 matches in 0.2-0.5 s (2 cores).
DisparityRange EstimateDisparityRange(const cv::Mat& left, const cv::Mat& right, double margin = 0.25);
DisparityRange EstimateDisparityRange(const cv::Mat& left, const cv::Mat& right,
                                      const DisparityRangeOptions& options);

// Checks a rectified pair for Compute(): both non-empty, CV_8UC1, same size; `who` prefixes
// the message ("sgbm: the images differ in size: left 1228x1029, right 614x514 ...").
void CheckStereoPair(const cv::Mat& left, const cv::Mat& right, const std::string& who);
// The number of disparities rounded up to a multiple of 16, at least 16 (what the estimators use).
int RoundedNumDisparities(int num_disparities);

}  // namespace whvs
