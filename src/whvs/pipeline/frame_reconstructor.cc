#include "whvs/pipeline/frame_reconstructor.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <opencv2/imgproc.hpp>

#include "whvs/camera/rectification.h"
#include "whvs/core/error.h"
#include "whvs/core/logging.h"
#include "whvs/geometry/gridding.h"
#include "whvs/io/image.h"
#include "whvs/stereo/photometric.h"
#include "whvs/stereo/plane_prior.h"
#include "whvs/stereo/rectified_pair.h"

namespace whvs {

namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / M_PI;
}

// Points far from the plane are not sea (ship structures, birds, mismatches): keeps
// |Z| < 8 robust standard deviations (MAD) of the elevations; returns how many went.
size_t DropOffPlanePoints(std::vector<Eigen::Vector3f>* pts) {
  std::vector<float> z(pts->size());
  for (size_t k = 0; k < pts->size(); ++k) z[k] = std::fabs((*pts)[k].z());
  if (z.empty()) return 0;
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  const double limit = 8 * 1.4826 * z[z.size() / 2];
  size_t m = 0;
  for (const auto& p : *pts)
    if (std::fabs(p.z()) < limit) (*pts)[m++] = p;
  const size_t dropped = pts->size() - m;
  pts->resize(m);
  return dropped;
}

}  // namespace

FrameReconstructor::FrameReconstructor(const ReconstructOptions& options, const StereoSequence& sequence,
                                       const RectifiedGeometry& geometry)
    : o_(options), seq_(sequence), geo_(geometry) {}

void FrameReconstructor::SetEstimator(std::unique_ptr<DisparityEstimator> estimator, bool plane_prior, bool guided) {
  estimator_ = std::move(estimator);
  plane_prior_ = plane_prior;
  guided_ = guided;
}

void FrameReconstructor::Rectify(const StereoFrame& fr, cv::Mat* left, cv::Mat* right) {
  WHVS_CHECK(!fr.cam0.empty() && !fr.cam1.empty(), "no ", fr.cam0.empty() ? "cam0" : "cam1",
             " image (missing partner of ", (fr.cam0.empty() ? fr.cam1 : fr.cam0).string(), ")");
  const cv::Mat a = ReadGrayImage(fr.cam0), b = ReadGrayImage(fr.cam1);
  const cv::Size size = geo_.image_size;
  if (a.size() != size || b.size() != size) {
    stage_ = FrameFailure::kImageSize;
    WHVS_THROW(fr.cam0.string(), ", ", fr.cam1.string(), ": image size ", a.cols, "x", a.rows, " / ", b.cols, "x",
               b.rows, ", expected the calibration's ", size.width, "x", size.height);
  }
  cv::Mat a8, b8;
  if (a.depth() == CV_16U) a.convertTo(a8, CV_8U, 1.0 / 256); else a8 = a;
  if (b.depth() == CV_16U) b.convertTo(b8, CV_8U, 1.0 / 256); else b8 = b;
  RectifyPair(geo_.rect, a8, b8, left, right);  // swaps so that `left` is the left camera
  if (o_.match_focus) {
    const FocusMatch fm = MatchFocus(left, right, geo_.triangulation.region);
    std::lock_guard<std::mutex> lock(focus_mutex_);
    focus_sigmas_.push_back(fm.blurred_left ? -fm.sigma : fm.sigma);
  }
}

// A guided method's raw disparity of frame j (the pair given, or read and rectified here and
// kept for Process). With --mask-fill the network sees the masked pixels as a smooth fill (with
// --mask-paint-radius, wide masked regions painted as the training occluders), not as they
// are; their disparities are dropped afterwards, as for SGBM (stereo/photometric.h
// PrepareMaskedPixels). With --mask-cross-fill, masked pixels whose sea-plane match is kept
// in the other view show that view's pixel first (plane_prior.h CrossFillMaskedPixels); the
// plane is the guess of the smoothly filled pair.
cv::Mat FrameReconstructor::RawDisparity(int j, const cv::Mat* l, const cv::Mat* r) {
  if (auto it = raw_cache_.find(j); it != raw_cache_.end()) return it->second;
  cv::Mat lj, rj;
  if (!l) {
    const auto t0 = Clock::now();
    Rectify(seq_.frames[size_t(j)], &lj, &rj);
    rectified_ahead_[j] = {lj, rj};
    seconds_.rectify += Since(t0);
    l = &lj, r = &rj;
  }
  cv::Mat lf, rf;
  const bool fill = o_.mask_fill && (!geo_.mask_left.empty() || !geo_.mask_right.empty());
  MaskFillOptions mf;
  mf.paint_radius = o_.mask_paint_radius, mf.paint_dn = o_.mask_paint_dn;
  if (fill) {
    lf = l->clone(), rf = r->clone();
    PrepareMaskedPair(&lf, &rf, geo_.mask_left, geo_.mask_right, mf, nullptr);
  }
  std::optional<DisparityPlane> guess;
  try {
    guess = EstimateDisparityPlane(fill ? lf : *l, fill ? rf : *r, geo_.band).plane;
    estimator_->SetDisparityGuess(*guess);
  } catch (const Error& e) {
    WHVS_LOG_DEBUG("frame ", j, ": no sea-plane disparity guess (", e.what(), "); shift from the sparse range");
  }
  if (fill && o_.mask_cross_fill && guess) {
    mf.cross = true;
    lf = l->clone(), rf = r->clone();
    PrepareMaskedPair(&lf, &rf, geo_.mask_left, geo_.mask_right, mf, &*guess);
  }
  if (fill) l = &lf, r = &rf;
  cv::Mat d = estimator_->Compute(*l, *r);
  for (auto it = raw_cache_.begin(); it != raw_cache_.end();) it = it->first < j - 2 ? raw_cache_.erase(it) : std::next(it);
  raw_cache_[j] = d;
  return d;
}

cv::Mat FrameReconstructor::Neighbour(int j) {
  if (j < 0 || j >= int(seq_.frames.size())) return {};
  try {
    return RawDisparity(j, nullptr, nullptr);
  } catch (const Error& e) {
    WHVS_LOG_WARN("frame ", j, ": not used for temporal fusion (", e.what(), ")");
    return {};
  }
}

cv::Mat FrameReconstructor::DisparityOf(int i, const cv::Mat& left, const cv::Mat& right) {
  if (plane_prior_) {
    const DisparityPlaneFit fit = EstimateDisparityPlane(left, right, geo_.band);
    return AddPlaneDisparity(estimator_->Compute(left, WarpRightByPlane(right, fit.plane)), fit.plane);
  }
  if (guided_) {
    const cv::Mat cur = RawDisparity(i, &left, &right);
    return estimator_->temporal() ? estimator_->Fuse(Neighbour(i - 1), cur, Neighbour(i + 1)) : cur.clone();
  }
  return estimator_->Compute(left, right);
}

void FrameReconstructor::DropMaskedDisparities(cv::Mat* disparity) const {
  if (!geo_.mask_left.empty()) {
    // A masked left pixel has no value (so the written disparity shows what can give points).
    disparity->setTo(std::numeric_limits<float>::quiet_NaN(), geo_.drop_left == 0);
  }
  if (geo_.mask_right.empty()) return;
  // A left pixel whose match lands on a masked pixel of the right view is not sea.
  for (int v = 0; v < disparity->rows; ++v) {
    float* d = disparity->ptr<float>(v);
    const uint8_t* m = geo_.drop_right.ptr<uint8_t>(v);
    for (int u = 0; u < disparity->cols; ++u) {
      if (!std::isfinite(d[u])) continue;
      const long ur = std::lround(u - d[u]);
      if (ur < 0 || ur >= disparity->cols || !m[ur]) d[u] = std::numeric_limits<float>::quiet_NaN();
    }
  }
}

FrameData FrameReconstructor::Process(int i) {
  FrameData fd;
  auto t0 = Clock::now();
  cv::Mat left, right;
  const StereoFrame& fr = seq_.frames[size_t(i)];
  stage_ = fr.cam0.empty() || fr.cam1.empty() ? FrameFailure::kMissingPartner : FrameFailure::kUnreadableImage;
  if (auto it = rectified_ahead_.find(i); it != rectified_ahead_.end()) {
    left = it->second.first, right = it->second.second;
    rectified_ahead_.erase(it);
  } else {
    Rectify(fr, &left, &right);
  }
  for (auto it = rectified_ahead_.begin(); it != rectified_ahead_.end();)
    it = it->first < i ? rectified_ahead_.erase(it) : std::next(it);
  stage_ = FrameFailure::kDisparity;
  seconds_.rectify += Since(t0);
  t0 = Clock::now();
  if (o_.write_rectified) {
    fd.left = left;
    fd.right = right;
  }
  fd.disparity = DisparityOf(i, left, right);
  DropMaskedDisparities(&fd.disparity);
  seconds_.disparity += Since(t0);
  t0 = Clock::now();
  stage_ = FrameFailure::kTriangulation;
  fd.cloud = TriangulateDisparity(fd.disparity, geo_.rect, left, geo_.inside, geo_.triangulation);
  RemoveOutliers(&fd.cloud, geo_.triangulation.stride, o_.outliers);
  seconds_.triangulate += Since(t0);
  return fd;
}

// The plane of the frame ("frame" mode; the mean plane when its own is too far from it), the
// points in its sea frame without the off-plane ones, the grid, the report's statistics.
void FrameReconstructor::GridFrame(FrameData& fd, const ReconstructSetup& setup, FrameRecord* rec, Plane* plane,
                                   FrameOutputs* outputs) {
  FrameReport& rep = rec->report;
  auto t0 = Clock::now();
  stage_ = FrameFailure::kPlaneFit;
  if (setup.mode == "frame") {
    const PlaneFit pf = FitPlane(fd.cloud.points, o_.plane_fit);
    rep.plane_rms = pf.rms;
    rep.inlier_fraction = pf.inlier_fraction;
    if (AngleDeg(pf.plane.n, setup.mean_plane.n) <= o_.max_plane_tilt_deg) {
      *plane = pf.plane;
    } else {
      WHVS_LOG_WARN("frame ", rep.index, ": its plane is ", AngleDeg(pf.plane.n, setup.mean_plane.n),
                    " deg from the mean plane; using the mean plane");
    }
  }
  seconds_.plane += Since(t0);
  t0 = Clock::now();
  stage_ = FrameFailure::kOther;
  const Rigid3 sea_from_cam0 = SeaFromCam0(*plane);
  std::vector<Eigen::Vector3f> pts;
  pts.reserve(fd.cloud.points.size());
  for (const auto& p : fd.cloud.points) pts.push_back((sea_from_cam0 * p.cast<double>()).cast<float>());
  rep.off_plane_points = DropOffPlanePoints(&pts);
  const GriddedSurface gs = GridPoints(pts, setup.grid, o_.gridding);
  rec->eta = gs.eta;
  seconds_.grid += Since(t0);
  outputs->gridded = true;
  outputs->disparity = fd.disparity, outputs->left = fd.left, outputs->right = fd.right;
  if (o_.write_ply) outputs->points = pts;
  long valid = 0;
  double s1 = 0, s2 = 0;
  for (float e : rec->eta)
    if (std::isfinite(e)) ++valid, s1 += e, s2 += double(e) * e;
  rep.ok = valid > 0;
  if (!rep.ok) rep.error = "no grid cell received a point", rec->failure = FrameFailure::kNoGridPoints;
  rep.points = pts.size();
  rep.valid_grid_fraction = double(valid) / rec->eta.size();
  rep.eta_std = valid > 1 ? std::sqrt(std::max(0.0, s2 / valid - (s1 / valid) * (s1 / valid))) : 0;
}

FrameRecord FrameReconstructor::Reconstruct(int i, FrameData* data, const ReconstructSetup& setup,
                                            FrameOutputs* outputs) {
  FrameRecord rec;
  rec.position = i;
  FrameReport& rep = rec.report;
  rep.index = seq_.frames[size_t(i)].index;
  rep.time = seq_.frames[size_t(i)].time;
  const size_t ncells = size_t(setup.grid.nx) * size_t(setup.grid.ny);
  const std::vector<float> nan_frame(ncells, std::numeric_limits<float>::quiet_NaN());
  rec.eta = nan_frame;
  Plane plane = setup.mean_plane;
  const StageSeconds before = seconds_;
  try {
    FrameData fd = data ? std::move(*data) : Process(i);
    GridFrame(fd, setup, &rec, &plane, outputs);
  } catch (const Error& e) {
    if (o_.fail_on_bad_frame) throw;
    rep.ok = false;
    rep.error = e.what();
    rec.failure = stage_;
    rec.eta = nan_frame;
    WHVS_LOG_WARN("frame ", rep.index, ": ", e.what(), " (written as NaN)");
  }
  rep.plane = plane;
  rec.t_rectify = seconds_.rectify - before.rectify, rec.t_disparity = seconds_.disparity - before.disparity;
  rec.t_triangulate = seconds_.triangulate - before.triangulate;
  rec.t_plane = seconds_.plane - before.plane, rec.t_grid = seconds_.grid - before.grid;
  return rec;
}

}  // namespace whvs
