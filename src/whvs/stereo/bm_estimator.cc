#include "whvs/stereo/bm_estimator.h"

#include "whvs/core/error.h"
#include "whvs/stereo/estimator_util.h"

namespace whvs {

BmEstimator::BmEstimator(const DisparityOptions& options) : options_(options) {
  options_.method = "bm";  // BM's own limits (block size >= 5, prefilter cap <= 63) apply
  options_.Check();
  WHVS_CHECK(options_.num_disparities > 0, "bm: disparity.num_disparities: the search range is not set (got ",
             options_.num_disparities, ")");
  options_.num_disparities = RoundedNumDisparities(options_.num_disparities);
  const BlockMatchingOptions& b = options_.block;
  const BmOptions& m = options_.bm;
  bm_ = cv::StereoBM::create(options_.num_disparities, b.block_size);
  bm_->setMinDisparity(options_.min_disparity);
  bm_->setPreFilterType(m.prefilter == "xsobel" ? cv::StereoBM::PREFILTER_XSOBEL
                                                : cv::StereoBM::PREFILTER_NORMALIZED_RESPONSE);
  bm_->setPreFilterSize(m.prefilter_size);
  bm_->setPreFilterCap(b.prefilter_cap);
  bm_->setTextureThreshold(m.texture_threshold);
  bm_->setUniquenessRatio(b.uniqueness_ratio);
  bm_->setSpeckleWindowSize(b.speckle_window);
  // BM filters speckles on the fixed-point map (1/16 px) without scaling the range, unlike
  // SGBM: scaled here so that speckle_range means pixels for both.
  bm_->setSpeckleRange(16 * b.speckle_range);
  bm_->setDisp12MaxDiff(b.disp12_max_diff);
}

cv::Mat BmEstimator::Compute(const cv::Mat& left, const cv::Mat& right) {
  CheckStereoPair(left, right, "bm");
  stereo_internal::ScopedCvThreads threads(options_.threads);
  cv::Mat raw;
  try {
    bm_->compute(stereo_internal::Equalize(left, options_), stereo_internal::Equalize(right, options_), raw);
  } catch (const cv::Exception& e) {
    WHVS_THROW("bm: OpenCV failed on a ", left.cols, "x", left.rows, " pair: ", e.what());
  }
  return stereo_internal::FixedPointToFloat(raw, options_.min_disparity);
}

}  // namespace whvs
