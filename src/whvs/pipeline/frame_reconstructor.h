// The per-frame stage of `whvs reconstruct` (pipeline/reconstruct.h): one frame's images ->
// one frame record.
//   Rectify      read the pair, check the size, undistort + rectify (left = reference),
//                blur the sharper view to the other's focus
//   Masks        the frame's sea mask before disparity (MasksOf): the user's masks, the range
//                the stereo resolves about the frame's sea-plane disparity, the still pixels
//                (against the frames motion_gap before and after, raw images) -> FrameMasks
//                (geometry/sea_mask.h)
//   Process      disparity (plane-prior residual search, full search, or a guided method with
//                temporal fusion of t-1, t, t+1; a guided method with --mask-fill sees the
//                frame's masks filled), masked pixels dropped, the photometric check of the
//                map (its uncertainty, stereo/disparity_check.h), triangulation, outlier
//                removal -> FrameData
//   Reconstruct  the frame's plane ("frame" mode), sea frame, off-sea blocks and points, grid
//                with each point's height uncertainty (the disparity's through the geometry) ->
//                FrameRecord (a failure: a NaN frame with its FrameFailure code) and the
//                frame's optional outputs (disparity, rectified pair, points)
// Frames are processed in order: a guided method's raw disparities of t-1 and t+1 are
// computed once (cached), and the pair of t+1 rectified for them is not rectified again.
#pragma once

#include <deque>
#include <map>
#include <optional>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <utility>
#include <vector>

#include "whvs/geometry/point_cloud.h"
#include "whvs/geometry/sea_mask.h"
#include "whvs/io/sequence.h"
#include "whvs/pipeline/frame_store.h"
#include "whvs/pipeline/reconstruct.h"
#include "whvs/pipeline/reconstruct_setup.h"
#include "whvs/stereo/disparity_check.h"
#include "whvs/stereo/disparity_estimator.h"
#include "whvs/stereo/left_right_check.h"
#include "whvs/stereo/plane_prior.h"

namespace whvs {

// Everything one frame needs, computed once.
struct FrameData {
  PointCloud cloud;        // cam0 frame, after filters and outlier removal
  cv::Mat disparity;       // rectified left
  cv::Mat sigma_d;         // its 1-sigma uncertainty, px (stereo/disparity_check.h)
  DisparityCheckSummary check;  // the photometric check's frame summary
  std::optional<LeftRightSummary> left_right;  // the left-right check, on the frames it runs on
  double left_right_seconds = 0;                // its time (the frame's data may be made in the calibration pass)
  cv::Mat left, right;     // the rectified pair (kept only with write_rectified)
  cv::Mat judged;          // with write_rectified: rectified left, 255 = in view, outside the masks
  cv::Mat sea_mask;        // with write_masks: rectified left, 255 = sea, 0 = not sea, 128 = not
                           // judged (outside the region, the view or the resolved range)
  SeaMaskShares shares;    // what the pixel cues removed (off_sea: set by Reconstruct)
};

// A frame's sea mask before disparity, in rectified geometry (255 = may be sea; empty: none).
struct FrameMasks {
  cv::Mat left, right;
  cv::Mat drop_left, drop_right;          // grown by --mask-drop-margin
  std::optional<DisparityPlaneFit> plane; // the frame's sea-plane disparity (when fitted)
  cv::Mat range_left;                     // the range cue alone (empty: none)
  SeaMaskShares shares;                   // user, range, still; kept = the rest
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
  cv::Mat judged;                       // rectified left, 255 = in view, outside the masks
  cv::Mat sigma_d;                      // the disparity's 1-sigma uncertainty, px
  cv::Mat sea_mask;                     // rectified left (write_masks)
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
  // A second instance of the frame's method for the left-right check (--left-right-every): it
  // is given the mirrored pair, so it keeps its own masks and guess.
  void SetMirrorEstimator(std::unique_ptr<DisparityEstimator> estimator);

  // left_right: run the left-right check when the frame is one of --left-right-every's (the
  // calibration pass skips it for the frames whose data it does not keep).
  FrameData Process(int position, bool left_right = true);
  // The frame's masks (cached for the frames around the current one); left, right: its
  // rectified pair.
  const FrameMasks& MasksOf(int position, const cv::Mat& left, const cv::Mat& right);
  // The off-sea judgement of a frame's points (sea frame) with the run's options.
  OffSeaResult JudgeOffSea(const std::vector<Eigen::Vector3f>& points_in_sea, const std::vector<cv::Point>& pixels) const;
  // The frame's record (position, report, eta, failure, stage times); `data`: the frame's
  // FrameData when the calibration pass kept it (moved from), else null.
  FrameRecord Reconstruct(int position, FrameData* data, const ReconstructSetup& setup, FrameOutputs* outputs);

  FrameFailure stage() const { return stage_; }   // where the frame being processed is
  void set_stage(FrameFailure f) { stage_ = f; }
  StageSeconds& seconds() { return seconds_; }
  double first_focus_sigma() const { return focus_sigmas_.empty() ? 0.0 : focus_sigmas_[0]; }

 private:
  // Reads a frame's pair as 8-bit images of the calibration's size.
  std::pair<cv::Mat, cv::Mat> ReadPair(const StereoFrame& frame);
  void RectifyRaw(const std::pair<cv::Mat, cv::Mat>& raw, cv::Mat* left, cv::Mat* right);
  // The raw 8-bit pair of a frame (cached for the frames around the current one).
  const std::pair<cv::Mat, cv::Mat>& Raw(int position);
  // The nearest frame at least motion_gap s before (step -1) or after (+1) frame j; else the
  // farthest on that side if at least half of motion_gap away; -1: none.
  int MotionNeighbour(int j, int step) const;
  // Camera `cam`'s raw image of frame `position`, empty when out of the record or unreadable.
  cv::Mat RawNeighbour(int position, int cam);
  cv::Mat RectifiedMotion(int position, int cam, int window);
  // The moving pixels of the rectified left (returned) and right views; empty when the frame
  // has no neighbour in time.
  cv::Mat MovingPixels(int position, cv::Mat* moving_right);
  // The frame's disparity map; *plane (when given) gets the sea-plane disparity its search
  // was made about (plane prior) or guided by (empty: none, e.g. a full-range search).
  cv::Mat DisparityOf(int position, const cv::Mat& left, const cv::Mat& right, const FrameMasks& masks,
                      std::optional<DisparityPlane>* plane);
  // A guided method's map of one frame before temporal fusion, and the plane that guided it.
  struct RawResult {
    cv::Mat disparity;
    std::optional<DisparityPlane> guess;
  };
  RawResult RawDisparity(int position, const cv::Mat* left, const cv::Mat* right);
  // The pair a guided method sees: with --mask-fill the masked pixels prepared, from the other
  // view through `plane` first with --mask-cross-fill (null: no plane yet); as given otherwise
  // (filled false: the views are the caller's).
  struct PreparedPair {
    cv::Mat left, right;
    bool filled = false;
  };
  PreparedPair FilledPair(const cv::Mat& left, const cv::Mat& right, const cv::Mat& mask_left,
                          const cv::Mat& mask_right, const DisparityPlane* plane) const;
  // The right view's disparity (its pixel grid) by the mirror estimator, searched as the
  // frame's own map was: about the mirrored `plane` (the one DisparityOf gave), guided by it
  // with the masks mirrored, or over the same range; masked pixels dropped as for the left map.
  cv::Mat RightViewDisparity(int position, const cv::Mat& left, const cv::Mat& right, const FrameMasks& masks,
                             const std::optional<DisparityPlane>& plane);
  cv::Mat Neighbour(int position);
  void DropMaskedDisparities(const FrameMasks& masks, cv::Mat* disparity) const;
  cv::Mat JudgedMask(const cv::Mat& keep, const FrameMasks& masks) const;
  size_t DropOffSeaPoints(FrameData* fd, std::vector<Eigen::Vector3f>* pts, std::vector<Eigen::Vector3f>* moves,
                          SeaMaskShares* shares) const;
  // Each point's move in the sea frame (m) when its disparity changes by its 1 sigma, in the
  // cloud's order (NaN: no sigma).
  std::vector<Eigen::Vector3f> PointMoves(const FrameData& fd, const Rigid3& sea_from_cam0) const;
  // eta and its eta_std on the grid from the points and their moves.
  GriddedSurface GridWithErrors(const std::vector<Eigen::Vector3f>& pts, const std::vector<Eigen::Vector3f>& moves,
                                const GridSpec& grid) const;
  void GridFrame(FrameData& fd, const ReconstructSetup& setup, FrameRecord* rec, Plane* plane,
                 FrameOutputs* outputs);

  const ReconstructOptions& o_;
  const StereoSequence& seq_;
  const RectifiedGeometry& geo_;
  const DisparityCheckOptions check_;   // ResolvedCheckOptions
  std::unique_ptr<DisparityEstimator> estimator_;
  std::unique_ptr<DisparityEstimator> mirror_;   // the left-right check's (null: off)
  bool plane_prior_ = false, guided_ = false;
  FrameFailure stage_ = FrameFailure::kOther;
  StageSeconds seconds_;
  std::mutex focus_mutex_;
  std::vector<double> focus_sigmas_;  // per rectified pair: > 0 right blurred, < 0 left blurred
  // Raw disparities of the frames around the current one (temporal fusion needs t-1, t+1).
  std::map<int, RawResult> raw_cache_;
  std::map<int, std::pair<cv::Mat, cv::Mat>> raw_images_;  // 8-bit raw cam0, cam1
  std::deque<int> raw_order_;                               // their positions, oldest first
  std::map<int, FrameMasks> masks_;
  // The rectified pair of frame t+1, rectified for its raw disparity before frame t is done.
  std::map<int, std::pair<cv::Mat, cv::Mat>> rectified_ahead_;
};

}  // namespace whvs
