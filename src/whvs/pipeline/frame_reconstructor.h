// The per-frame stage of `whvs reconstruct` (pipeline/reconstruct.h): one frame's images ->
// one frame record.
//   Rectify      read the pair, check the size, undistort + rectify (left = reference),
//                blur the sharper view to the other's focus
//   Process      disparity (plane-prior residual search, full search, or a guided method with
//                temporal fusion of t-1, t, t+1), masked pixels dropped, triangulation,
//                outlier removal -> FrameData
//   Reconstruct  the frame's plane ("frame" mode), sea frame, off-plane points, grid ->
//                FrameRecord (a failure: a NaN frame with its FrameFailure code) and the
//                frame's optional outputs (disparity, rectified pair, points)
// Frames are processed in order: a guided method's raw disparities of t-1 and t+1 are
// computed once (cached), and the pair of t+1 rectified for them is not rectified again.
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <utility>
#include <vector>

#include "whvs/geometry/point_cloud.h"
#include "whvs/io/sequence.h"
#include "whvs/pipeline/frame_store.h"
#include "whvs/pipeline/reconstruct.h"
#include "whvs/pipeline/reconstruct_setup.h"
#include "whvs/stereo/disparity_estimator.h"

namespace whvs {

// Everything one frame needs, computed once.
struct FrameData {
  PointCloud cloud;        // cam0 frame, after filters and outlier removal
  cv::Mat disparity;       // rectified left
  cv::Mat left, right;     // the rectified pair (kept only with write_rectified)
};

// Seconds spent in each stage, summed over the frames processed.
struct StageSeconds {
  double rectify = 0, disparity = 0, triangulate = 0, plane = 0, grid = 0;
};

// The optional per-frame outputs, written once the frame is done (a failure to write them
// stops the run; it does not make a NaN frame).
struct FrameOutputs {
  bool gridded = false;
  cv::Mat disparity, left, right;
  std::vector<Eigen::Vector3f> points;  // sea frame
};

class FrameReconstructor {
 public:
  FrameReconstructor(const ReconstructOptions& options, const StereoSequence& sequence,
                     const RectifiedGeometry& geometry);

  // Reads and rectifies a frame's pair (left = reference camera).
  void Rectify(const StereoFrame& frame, cv::Mat* left, cv::Mat* right);
  // The estimator of the frame loop and how it searches (plane_prior: residual about the
  // sea plane's disparity; guided: the method searches rows itself with the plane as guess).
  void SetEstimator(std::unique_ptr<DisparityEstimator> estimator, bool plane_prior, bool guided);
  DisparityEstimator& estimator() { return *estimator_; }

  FrameData Process(int position);
  // The frame's record (position, report, eta, failure, stage times); `data`: the frame's
  // FrameData when the calibration pass kept it (moved from), else null.
  FrameRecord Reconstruct(int position, FrameData* data, const ReconstructSetup& setup, FrameOutputs* outputs);

  FrameFailure stage() const { return stage_; }   // where the frame being processed is
  void set_stage(FrameFailure f) { stage_ = f; }
  StageSeconds& seconds() { return seconds_; }
  double first_focus_sigma() const { return focus_sigmas_.empty() ? 0.0 : focus_sigmas_[0]; }

 private:
  cv::Mat RawDisparity(int position, const cv::Mat* left, const cv::Mat* right);
  cv::Mat Neighbour(int position);
  cv::Mat DisparityOf(int position, const cv::Mat& left, const cv::Mat& right);
  void DropMaskedDisparities(cv::Mat* disparity) const;
  void GridFrame(FrameData& fd, const ReconstructSetup& setup, FrameRecord* rec, Plane* plane,
                 FrameOutputs* outputs);

  const ReconstructOptions& o_;
  const StereoSequence& seq_;
  const RectifiedGeometry& geo_;
  std::unique_ptr<DisparityEstimator> estimator_;
  bool plane_prior_ = false, guided_ = false;
  FrameFailure stage_ = FrameFailure::kOther;
  StageSeconds seconds_;
  std::mutex focus_mutex_;
  std::vector<double> focus_sigmas_;  // per rectified pair: > 0 right blurred, < 0 left blurred
  // Raw disparities of the frames around the current one (temporal fusion needs t-1, t+1).
  std::map<int, cv::Mat> raw_cache_;
  // The rectified pair of frame t+1, rectified for its raw disparity before frame t is done.
  std::map<int, std::pair<cv::Mat, cv::Mat>> rectified_ahead_;
};

}  // namespace whvs
