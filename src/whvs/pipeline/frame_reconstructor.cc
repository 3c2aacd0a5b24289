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
size_t DropOffPlanePoints(std::vector<Eigen::Vector3f>* pts, std::vector<Eigen::Vector3f>* moves) {
  std::vector<float> z(pts->size());
  for (size_t k = 0; k < pts->size(); ++k) z[k] = std::fabs((*pts)[k].z());
  if (z.empty()) return 0;
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  const double limit = 8 * 1.4826 * z[z.size() / 2];
  size_t m = 0;
  for (size_t k = 0; k < pts->size(); ++k)
    if (std::fabs((*pts)[k].z()) < limit) (*moves)[m] = (*moves)[k], (*pts)[m++] = (*pts)[k];
  const size_t dropped = pts->size() - m;
  pts->resize(m);
  moves->resize(m);
  return dropped;
}

}  // namespace

FrameReconstructor::FrameReconstructor(const ReconstructOptions& options, const StereoSequence& sequence,
                                       const RectifiedGeometry& geometry)
    : o_(options), seq_(sequence), geo_(geometry), check_(ResolvedCheckOptions(options)) {}

void FrameReconstructor::SetEstimator(std::unique_ptr<DisparityEstimator> estimator, bool plane_prior, bool guided) {
  estimator_ = std::move(estimator);
  plane_prior_ = plane_prior;
  guided_ = guided;
}

std::pair<cv::Mat, cv::Mat> FrameReconstructor::ReadPair(const StereoFrame& fr) {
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
  return {a8, b8};
}

void FrameReconstructor::RectifyRaw(const std::pair<cv::Mat, cv::Mat>& raw, cv::Mat* left, cv::Mat* right) {
  RectifyPair(geo_.rect, raw.first, raw.second, left, right);  // swaps so that `left` is the left camera
  if (o_.match_focus) {
    const FocusMatch fm = MatchFocus(left, right, geo_.triangulation.region);
    std::lock_guard<std::mutex> lock(focus_mutex_);
    focus_sigmas_.push_back(fm.blurred_left ? -fm.sigma : fm.sigma);
  }
}

void FrameReconstructor::Rectify(const StereoFrame& fr, cv::Mat* left, cv::Mat* right) {
  RectifyRaw(ReadPair(fr), left, right);
}

const std::pair<cv::Mat, cv::Mat>& FrameReconstructor::Raw(int j) {
  if (auto it = raw_images_.find(j); it != raw_images_.end()) return it->second;
  auto pair = ReadPair(seq_.frames[size_t(j)]);
  // Keep the frames the motion cue of the frames around j reads (a few), not the record.
  constexpr size_t kKeep = 8;
  raw_order_.push_back(j);
  while (raw_order_.size() > kKeep) raw_images_.erase(raw_order_.front()), raw_order_.pop_front();
  return raw_images_[j] = std::move(pair);
}

int FrameReconstructor::MotionNeighbour(int j, int step) const {
  const double t = seq_.frames[size_t(j)].time, gap = o_.motion_gap * (1 - 1e-9);
  int farthest = -1;
  for (int m = j + step; m >= 0 && m < int(seq_.frames.size()); m += step) {
    if (std::fabs(seq_.frames[size_t(m)].time - t) >= gap) return m;
    farthest = m;
  }
  // Near the ends of the record: the farthest frame on that side, if at least half the gap away.
  return farthest >= 0 && std::fabs(seq_.frames[size_t(farthest)].time - t) >= 0.5 * gap ? farthest : -1;
}

cv::Mat FrameReconstructor::RawNeighbour(int j, int cam) {
  if (j < 0 || j >= int(seq_.frames.size())) return {};
  const FrameFailure stage = stage_;
  try {
    const auto& raw = Raw(j);
    return cam == 0 ? raw.first : raw.second;
  } catch (const Error& e) {
    WHVS_LOG_DEBUG("frame ", j, ": not used for the motion cue (", e.what(), ")");
    stage_ = stage;
    return {};
  }
}

// Camera `cam`'s temporal correlation of frame j with the frames motion_gap before and after
// (raw images) in rectified geometry (outside the raw image: 1, still).
cv::Mat FrameReconstructor::RectifiedMotion(int j, int cam, int window) {
  const cv::Mat motion = TemporalZncc(RawNeighbour(j, cam), RawNeighbour(MotionNeighbour(j, -1), cam),
                                      RawNeighbour(MotionNeighbour(j, +1), cam), window);
  if (motion.empty()) return {};
  cv::Mat rect;
  cv::remap(motion, rect, cam == 0 ? geo_.rect.map0x : geo_.rect.map1x, cam == 0 ? geo_.rect.map0y : geo_.rect.map1y,
            cv::INTER_LINEAR, cv::BORDER_CONSTANT, 1);
  return rect;
}

cv::Mat FrameReconstructor::MovingPixels(int j, cv::Mat* moving_right) {
  const int window = o_.motion_window > 0 ? o_.motion_window : (geo_.image_size.width / 80) | 1;
  const int left_cam = geo_.swap ? 1 : 0;
  const cv::Mat zncc_left = RectifiedMotion(j, left_cam, window);
  if (zncc_left.empty()) {
    WHVS_LOG_DEBUG("frame ", j, ": no frame ", o_.motion_gap, " s before or after it, no motion cue");
    return {};
  }
  *moving_right = MovingMask(RectifiedMotion(j, 1 - left_cam, window), o_.still_zncc, window);
  return MovingMask(zncc_left, o_.still_zncc, window);
}

namespace {

void AndInto(cv::Mat* mask, const cv::Mat& other) {
  if (other.empty()) return;
  if (mask->empty()) *mask = other.clone();
  else *mask = *mask & other;
}

// The shares of the region's pixels that `inside` (the raw image and the user's mask),
// then `range`, then `moving` (each may be empty: all kept) remove.
SeaMaskShares PixelShares(const cv::Rect& region, const cv::Mat& inside, const cv::Mat& range, const cv::Mat& moving) {
  SeaMaskShares s;
  const double n = double(region.area());
  if (n <= 0) return s;
  cv::Mat kept = inside(region).clone();
  s.user = 1 - cv::countNonZero(kept) / n;
  double before = cv::countNonZero(kept);
  if (!range.empty()) kept &= range(region);
  s.range = (before - cv::countNonZero(kept)) / n;
  before = cv::countNonZero(kept);
  if (!moving.empty()) kept &= moving(region);
  s.still = (before - cv::countNonZero(kept)) / n;
  s.kept = cv::countNonZero(kept) / n;
  return s;
}

}  // namespace

const FrameMasks& FrameReconstructor::MasksOf(int j, const cv::Mat& left, const cv::Mat& right) {
  if (auto it = masks_.find(j); it != masks_.end()) return it->second;
  FrameMasks m;
  m.left = geo_.mask_left, m.right = geo_.mask_right;
  cv::Mat& range_left = m.range_left;
  cv::Mat moving_left;
  if (o_.auto_mask || o_.max_height_error > 0) {
    try {
      m.plane = EstimateDisparityPlane(left, right, geo_.band);
    } catch (const Error& e) {
      WHVS_LOG_DEBUG("frame ", j, ": no sea-plane disparity for the range cue (", e.what(), ")");
    }
  }
  if (o_.max_height_error > 0 && m.plane) {
    // d_p < 1 / max_height_error: one pixel of disparity is more than that share of the
    // cameras' height. The right view's pixel u_r = u - d_p(u, v) sees d_p = (a u_r + b v + c) / (1 - a).
    const DisparityPlane& p = m.plane->plane;
    const double dmin = 1 / o_.max_height_error, k = 1 / (1 - p.a);
    range_left = RangeMask(left.size(), p.a, p.b, p.c, dmin);
    AndInto(&m.left, range_left);
    AndInto(&m.right, RangeMask(left.size(), p.a * k, p.b * k, p.c * k, dmin));
  }
  if (o_.auto_mask) {
    cv::Mat moving_right;
    moving_left = MovingPixels(j, &moving_right);
    AndInto(&m.left, moving_left);
    AndInto(&m.right, moving_right);
  }
  m.shares = PixelShares(geo_.triangulation.region, geo_.inside, range_left, moving_left);
  const bool own = m.left.data != geo_.mask_left.data || m.right.data != geo_.mask_right.data;
  m.drop_left = own ? GrowLargeMaskedRegions(m.left, o_.mask_drop_margin) : geo_.drop_left;
  m.drop_right = own ? GrowLargeMaskedRegions(m.right, o_.mask_drop_margin) : geo_.drop_right;
  for (auto it = masks_.begin(); it != masks_.end();) it = it->first < j - 2 ? masks_.erase(it) : std::next(it);
  return masks_[j] = std::move(m);
}

OffSeaResult FrameReconstructor::JudgeOffSea(const std::vector<Eigen::Vector3f>& pts,
                                             const std::vector<cv::Point>& pixels) const {
  OffSeaOptions off = o_.off_sea;
  if (off.block <= 0) off.block = std::max(4, geo_.image_size.width / 128);
  return KeepSeaPoints(pts, pixels, off);
}

// A guided method's raw disparity of frame j (the pair given, or read and rectified here and
// kept for Process). With --mask-fill the network sees the masked pixels as a smooth fill (with
// --mask-paint-radius, wide masked regions painted as the training occluders), not as they
// are; their disparities are dropped afterwards, as for SGBM (stereo/photometric.h
// PrepareMaskedPixels). With --mask-cross-fill, masked pixels whose sea-plane match is kept
// in the other view show that view's pixel first (plane_prior.h CrossFillMaskedPixels); the
// plane is the guess of the smoothly filled pair.
FrameReconstructor::RawResult FrameReconstructor::RawDisparity(int j, const cv::Mat* l, const cv::Mat* r) {
  if (auto it = raw_cache_.find(j); it != raw_cache_.end()) return it->second;
  cv::Mat lj, rj;
  if (!l) {
    const auto t0 = Clock::now();
    RectifyRaw(Raw(j), &lj, &rj);
    rectified_ahead_[j] = {lj, rj};
    seconds_.rectify += Since(t0);
    l = &lj, r = &rj;
  }
  const FrameMasks& masks = MasksOf(j, *l, *r);
  PreparedPair pair = FilledPair(*l, *r, masks.left, masks.right, nullptr);
  RawResult out;
  try {
    out.guess = !pair.filled && masks.plane ? masks.plane->plane : EstimateDisparityPlane(pair.left, pair.right, geo_.band).plane;
    estimator_->SetDisparityGuess(*out.guess);
  } catch (const Error& e) {
    WHVS_LOG_DEBUG("frame ", j, ": no sea-plane disparity guess (", e.what(), "); shift from the sparse range");
  }
  if (pair.filled && o_.mask_cross_fill && out.guess) pair = FilledPair(*l, *r, masks.left, masks.right, &*out.guess);
  // The frame's masks, not only the user's: no attention keys on what is not sea. Set for every
  // frame when they may differ from frame to frame (a frame without its own masks must not
  // keep the previous frame's).
  if (o_.auto_mask || o_.max_height_error > 0) estimator_->SetMasks(masks.left, masks.right);
  out.disparity = estimator_->Compute(pair.left, pair.right);
  for (auto it = raw_cache_.begin(); it != raw_cache_.end();) it = it->first < j - 2 ? raw_cache_.erase(it) : std::next(it);
  raw_cache_[j] = out;
  return out;
}

cv::Mat FrameReconstructor::Neighbour(int j) {
  if (j < 0 || j >= int(seq_.frames.size())) return {};
  try {
    return RawDisparity(j, nullptr, nullptr).disparity;
  } catch (const Error& e) {
    WHVS_LOG_WARN("frame ", j, ": not used for temporal fusion (", e.what(), ")");
    return {};
  }
}

FrameReconstructor::PreparedPair FrameReconstructor::FilledPair(const cv::Mat& l, const cv::Mat& r, const cv::Mat& mask_l,
                                                                const cv::Mat& mask_r, const DisparityPlane* plane) const {
  if (!o_.mask_fill || (mask_l.empty() && mask_r.empty())) return {l, r, false};
  MaskFillOptions mf;
  mf.paint_radius = o_.mask_paint_radius, mf.paint_dn = o_.mask_paint_dn;
  mf.cross = o_.mask_cross_fill && plane;
  PreparedPair p{l.clone(), r.clone(), true};
  PrepareMaskedPair(&p.left, &p.right, mask_l, mask_r, mf, mf.cross ? plane : nullptr);
  return p;
}

namespace {
cv::Mat Flipped(const cv::Mat& m) {
  cv::Mat f;
  if (!m.empty()) cv::flip(m, f, 1);
  return f;
}
}  // namespace

void FrameReconstructor::SetMirrorEstimator(std::unique_ptr<DisparityEstimator> estimator) {
  mirror_ = std::move(estimator);
  mirror_->SetMasks(Flipped(geo_.mask_right), Flipped(geo_.mask_left));
}

cv::Mat FrameReconstructor::RightViewDisparity(int i, const cv::Mat& left, const cv::Mat& right, const FrameMasks& masks,
                                               const std::optional<DisparityPlane>& frame_plane) {
  const MirroredPair m = MirrorPair(left, right);
  FrameMasks mm;  // the masks of the mirrored pair (what DropMaskedDisparities reads)
  mm.drop_left = Flipped(masks.drop_right), mm.drop_right = Flipped(masks.drop_left);
  const std::optional<DisparityPlane> plane =
      frame_plane ? std::optional<DisparityPlane>(MirrorPlane(*frame_plane, left.cols)) : std::nullopt;
  cv::Mat d;
  if (plane_prior_) {
    WHVS_CHECK(plane, "left-right check of frame ", i, ": the plane-prior search has no sea plane");
    d = AddPlaneDisparity(mirror_->Compute(m.left, WarpRightByPlane(m.right, *plane)), *plane);
  } else if (guided_) {
    // As RawDisparity: the masks mirrored, the plane (when the frame had one) as the guess.
    const cv::Mat ml = Flipped(masks.right), mr = Flipped(masks.left);
    if (o_.auto_mask || o_.max_height_error > 0) mirror_->SetMasks(ml, mr);
    if (plane) mirror_->SetDisparityGuess(*plane);
    const PreparedPair pair = FilledPair(m.left, m.right, ml, mr, plane ? &*plane : nullptr);
    d = mirror_->Compute(pair.left, pair.right);
  } else {
    d = mirror_->Compute(m.left, m.right);
  }
  WHVS_LOG_DEBUG("frame ", i, ": right view's disparity for the left-right check");
  DropMaskedDisparities(mm, &d);
  return RightFromMirrored(d);
}

cv::Mat FrameReconstructor::DisparityOf(int i, const cv::Mat& left, const cv::Mat& right, const FrameMasks& masks,
                                        std::optional<DisparityPlane>* plane) {
  if (plane_prior_) {
    const DisparityPlaneFit fit = masks.plane ? *masks.plane : EstimateDisparityPlane(left, right, geo_.band);
    if (plane) *plane = fit.plane;
    return AddPlaneDisparity(estimator_->Compute(left, WarpRightByPlane(right, fit.plane)), fit.plane);
  }
  if (guided_) {
    const RawResult cur = RawDisparity(i, &left, &right);
    if (plane) *plane = cur.guess;
    return estimator_->temporal() ? estimator_->Fuse(Neighbour(i - 1), cur.disparity, Neighbour(i + 1))
                                  : cur.disparity.clone();
  }
  return estimator_->Compute(left, right);
}

void FrameReconstructor::DropMaskedDisparities(const FrameMasks& masks, cv::Mat* disparity) const {
  if (!masks.drop_left.empty()) {
    // A masked left pixel has no value (so the written disparity shows what can give points).
    disparity->setTo(std::numeric_limits<float>::quiet_NaN(), masks.drop_left == 0);
  }
  if (masks.drop_right.empty()) return;
  // A left pixel whose match lands on a masked pixel of the right view is not sea.
  for (int v = 0; v < disparity->rows; ++v) {
    float* d = disparity->ptr<float>(v);
    const uint8_t* m = masks.drop_right.ptr<uint8_t>(v);
    for (int u = 0; u < disparity->cols; ++u) {
      if (!std::isfinite(d[u])) continue;
      const long ur = std::lround(u - d[u]);
      if (ur < 0 || ur >= disparity->cols || !m[ur]) d[u] = std::numeric_limits<float>::quiet_NaN();
    }
  }
}

// The mask written with --write-masks: 128 outside the region, the view or the resolved
// range; within, 255 where the pixel may give sea points, 0 where a cue removed it.
cv::Mat FrameReconstructor::JudgedMask(const cv::Mat& keep, const FrameMasks& masks) const {
  cv::Mat judged = cv::Mat::zeros(keep.size(), CV_8UC1);
  const cv::Rect& region = geo_.triangulation.region;
  geo_.in_view(region).copyTo(judged(region));
  if (!masks.range_left.empty()) judged &= masks.range_left;
  cv::Mat out(keep.size(), CV_8UC1, cv::Scalar(128));
  out.setTo(0, judged);
  out.setTo(255, judged & keep);
  return out;
}

FrameData FrameReconstructor::Process(int i, bool left_right) {
  FrameData fd;
  auto t0 = Clock::now();
  cv::Mat left, right;
  const StereoFrame& fr = seq_.frames[size_t(i)];
  stage_ = fr.cam0.empty() || fr.cam1.empty() ? FrameFailure::kMissingPartner : FrameFailure::kUnreadableImage;
  if (auto it = rectified_ahead_.find(i); it != rectified_ahead_.end()) {
    left = it->second.first, right = it->second.second;
    rectified_ahead_.erase(it);
  } else {
    RectifyRaw(Raw(i), &left, &right);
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
  const FrameMasks& masks = MasksOf(i, left, right);
  std::optional<DisparityPlane> plane;
  fd.disparity = DisparityOf(i, left, right, masks, &plane);
  DropMaskedDisparities(masks, &fd.disparity);
  seconds_.disparity += Since(t0);
  if (left_right && mirror_ && i % o_.left_right_every == 0) {
    t0 = Clock::now();
    fd.left_right =
        CompareLeftRight(fd.disparity, RightViewDisparity(i, left, right, masks, plane), geo_.triangulation.region);
    fd.left_right_seconds = Since(t0);
  }
  t0 = Clock::now();
  stage_ = FrameFailure::kTriangulation;
  const DisparityCheck check = CheckDisparity(left, right, fd.disparity, geo_.triangulation.region, check_);
  fd.sigma_d = check.sigma_d;
  fd.check = SummarizeCheck(check);
  const cv::Mat keep = masks.left.empty() ? geo_.inside : (geo_.inside & masks.left);
  fd.shares = masks.shares;
  if (o_.write_masks) fd.sea_mask = JudgedMask(keep, masks);
  if (o_.write_rectified) fd.judged = keep;
  fd.cloud = TriangulateDisparity(fd.disparity, geo_.rect, left, keep, geo_.triangulation);
  RemoveOutliers(&fd.cloud, geo_.triangulation.stride, o_.outliers);
  seconds_.triangulate += Since(t0);
  return fd;
}

// The automatic mask's off-sea cue on the frame's points (sea frame, in the cloud's order):
// drops them from `pts`, draws the dropped blocks into fd->sea_mask (when kept) and gives
// the shares with off_sea; returns the number of points dropped.
size_t FrameReconstructor::DropOffSeaPoints(FrameData* fd, std::vector<Eigen::Vector3f>* pts,
                                            std::vector<Eigen::Vector3f>* moves, SeaMaskShares* shares) const {
  const OffSeaResult off = JudgeOffSea(*pts, fd->cloud.pixels);
  size_t m = 0;
  for (size_t k = 0; k < pts->size(); ++k)
    if (off.keep[k]) (*moves)[m] = (*moves)[k], (*pts)[m++] = (*pts)[k];
  pts->resize(m);
  moves->resize(m);
  if (!fd->sea_mask.empty())
    for (const cv::Rect& b : off.dropped_blocks) {
      cv::Mat block = fd->sea_mask(b & cv::Rect(0, 0, fd->sea_mask.cols, fd->sea_mask.rows));
      block.setTo(0, block == 255);
    }
  *shares = fd->shares;
  const cv::Rect& region = geo_.triangulation.region;
  const double per_point = double(geo_.triangulation.stride) * geo_.triangulation.stride;
  shares->off_sea = region.area() > 0 ? std::min(shares->kept, off.dropped * per_point / region.area()) : 0;
  shares->kept -= shares->off_sea;
  return off.dropped;
}

// A point moves along its ray when its disparity changes: from d to d + sigma_d (exact for any
// rig, plane and reference camera).
std::vector<Eigen::Vector3f> FrameReconstructor::PointMoves(const FrameData& fd, const Rigid3& sea_from_cam0) const {
  const size_t n = fd.cloud.size();
  std::vector<Eigen::Vector3f> moves(n, Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN()));
#pragma omp parallel for schedule(static)
  for (long k = 0; k < long(n); ++k) {
    const cv::Point& px = fd.cloud.pixels[size_t(k)];
    const float d = fd.disparity.at<float>(px), s = fd.sigma_d.at<float>(px);
    if (!std::isfinite(s) || !(d > 0)) continue;
    const Eigen::Vector3d moved = geo_.rect.Triangulate(px.x, px.y, double(d) + s);
    moves[size_t(k)] = (sea_from_cam0.R * (moved - fd.cloud.points[size_t(k)].cast<double>())).cast<float>();
  }
  return moves;
}

// The error of eta at a grid node when a point moves by (dX, dY, dZ): dZ - eta_x dX - eta_y dY,
// whose variance over the sea's slopes is dZ^2 + s_x^2 dX^2 + s_y^2 dY^2 (at grazing views the
// move is mostly horizontal, and a sloped sea turns it into a height error). The slopes are
// the frame's own (MeanSquareSlopes over 1 m of the grid gridded with dZ alone: at shorter lags
// the cells' correlated errors make the noise correction unreliable). Points closer than the
// check's window share one disparity error.
GriddedSurface FrameReconstructor::GridWithErrors(const std::vector<Eigen::Vector3f>& pts,
                                                  const std::vector<Eigen::Vector3f>& moves,
                                                  const GridSpec& grid) const {
  const double stride = geo_.triangulation.stride;
  PointErrors errors{std::vector<float>(moves.size()), std::max(1.0, check_.window * check_.window / (stride * stride))};
  for (size_t k = 0; k < moves.size(); ++k) errors.sigma[k] = std::fabs(moves[k].z());
  GriddedSurface gs = GridPoints(pts, grid, o_.gridding, &errors);
  const Eigen::Vector2d slopes = MeanSquareSlopes(gs, grid, std::max(1, int(std::ceil(1.0 / grid.dx))));
  for (size_t k = 0; k < moves.size(); ++k) {
    const Eigen::Vector3f& m = moves[k];
    errors.sigma[k] = float(std::sqrt(double(m.z()) * m.z() + slopes.x() * m.x() * m.x() + slopes.y() * m.y() * m.y()));
  }
  gs.eta_std = GridPoints(pts, grid, o_.gridding, &errors).eta_std;
  return gs;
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
  std::vector<Eigen::Vector3f> moves = PointMoves(fd, sea_from_cam0);
  if (o_.auto_mask) {
    rep.off_plane_points = DropOffSeaPoints(&fd, &pts, &moves, &rep.sea_mask);
  } else {
    rep.off_plane_points = DropOffPlanePoints(&pts, &moves);
    rep.sea_mask = fd.shares;
  }
  const GriddedSurface gs = GridWithErrors(pts, moves, setup.grid);
  rec->eta = gs.eta;
  rec->eta_std = gs.eta_std;
  rep.check = fd.check;
  rep.left_right_checked = fd.left_right.has_value();
  if (fd.left_right) rep.left_right = *fd.left_right;
  rec->t_left_right = fd.left_right_seconds;
  seconds_.grid += Since(t0);
  outputs->gridded = true;
  outputs->disparity = fd.disparity, outputs->left = fd.left, outputs->right = fd.right;
  outputs->judged = fd.judged;
  outputs->sigma_d = fd.sigma_d;
  outputs->sea_mask = fd.sea_mask;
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
