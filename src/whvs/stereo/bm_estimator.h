// Block matching (OpenCV StereoBM): the fast local baseline. Same conventions as SGBM
// (left reference, float px, NaN invalid); normalized-response (or x-Sobel) prefilter capped
// at prefilter_cap (<= 63), odd block size 5..255, texture threshold BmOptions.texture_threshold.
// On sea images BM is much noisier than SGBM (no smoothness term): a reference, not a tool.
#pragma once

#include <opencv2/calib3d.hpp>

#include "whvs/stereo/disparity_estimator.h"

namespace whvs {

class BmEstimator : public DisparityEstimator {
 public:
  explicit BmEstimator(const DisparityOptions& options);
  cv::Mat Compute(const cv::Mat& left, const cv::Mat& right) override;
  std::string name() const override { return "bm"; }
  const DisparityOptions& options() const { return options_; }

 private:
  DisparityOptions options_;
  cv::Ptr<cv::StereoBM> bm_;
};

}  // namespace whvs
