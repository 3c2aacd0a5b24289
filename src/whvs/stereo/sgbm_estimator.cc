#include "whvs/stereo/sgbm_estimator.h"

#include "whvs/core/error.h"
#include "whvs/stereo/estimator_util.h"

namespace whvs {

SgbmEstimator::SgbmEstimator(const DisparityOptions& options) : options_(options) {
  options_.method = "sgbm";
  options_.Check();
  WHVS_CHECK(options_.num_disparities > 0, "sgbm: disparity.num_disparities: the search range is not set (got ",
             options_.num_disparities, ")");
  options_.num_disparities = RoundedNumDisparities(options_.num_disparities);
  const BlockMatchingOptions& b = options_.block;
  SgbmOptions& g = options_.sgbm;
  const int w2 = b.block_size * b.block_size;
  g.p1 = g.p1 > 0 ? g.p1 : 2 * w2;
  g.p2 = g.p2 > 0 ? g.p2 : 64 * w2;
  sgbm_ = cv::StereoSGBM::create(options_.min_disparity, options_.num_disparities, b.block_size, g.p1, g.p2,
                                 b.disp12_max_diff, b.prefilter_cap, b.uniqueness_ratio, b.speckle_window,
                                 b.speckle_range, g.full_dp ? cv::StereoSGBM::MODE_HH : cv::StereoSGBM::MODE_SGBM);
}

cv::Mat SgbmEstimator::Compute(const cv::Mat& left, const cv::Mat& right) {
  CheckStereoPair(left, right, "sgbm");
  stereo_internal::ScopedCvThreads threads(options_.threads);
  cv::Mat raw;
  try {
    sgbm_->compute(stereo_internal::Equalize(left, options_), stereo_internal::Equalize(right, options_), raw);
  } catch (const cv::Exception& e) {
    WHVS_THROW("sgbm: OpenCV failed on a ", left.cols, "x", left.rows, " pair: ", e.what());
  }
  return stereo_internal::FixedPointToFloat(raw, options_.min_disparity);
}

}  // namespace whvs
