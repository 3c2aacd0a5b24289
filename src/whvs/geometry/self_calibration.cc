// Extrinsic self-calibration:
//   SIFT (or AKAZE) keypoints per image, spread over a grid -> mutual ratio-test matches of
//   each pair, accumulated over the frames -> undistorted normalized points (K^-1, then
//   Camera::Undistort) -> essential matrix (RANSAC/USAC, threshold px / focal) ->
//   recoverPose (cheirality: the sign of T) -> Levenberg-Marquardt on the Sampson distances
//   in undistorted pixels, alternated with inlier re-selection ->
//   guided matching along the epipolar lines of that estimate + sub-pixel Lucas-Kanade of
//   the cam1 positions (x2 passes) -> LM again -> cheirality of the refined pose (points
//   clearly behind a camera dropped, T flipped if most are behind) -> parallax check.
// Why Lucas-Kanade: a sea seen from a rig is nearly a plane, which leaves the forward
// component of T (epipole position) weakly determined; keypoint positions (~0.3-0.4 px rms)
// then move T by 0.2-0.5 deg, LK-refined ones (~0.08 px on the synthetic sea) by ~0.01 deg.
#include "whvs/geometry/self_calibration.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <exception>
#include <limits>
#include <cmath>
#include <numeric>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>
#include <utility>

#include "whvs/core/error.h"
#include "whvs/core/logging.h"

namespace whvs {

void SelfCalibrationOptions::Check() const {
  WHVS_CHECK(max_features >= 16, "self_calibration.max_features: must be >= 16, got ", max_features);
  WHVS_CHECK(std::isfinite(ransac_threshold_px) && ransac_threshold_px > 0,
             "self_calibration.ransac_threshold_px: must be > 0 px, got ", ransac_threshold_px);
  WHVS_CHECK(std::isfinite(baseline), "self_calibration.baseline: must be finite (m, <= 0 for unit length), got ",
             baseline);
  WHVS_CHECK(min_inliers >= 5, "self_calibration.min_inliers: must be >= 5, got ", min_inliers);
  WHVS_CHECK(detector == "sift" || detector == "akaze",
             "self_calibration.detector: expected sift or akaze, got '", detector, "'");
  WHVS_CHECK(sift_contrast_threshold > 0 && sift_contrast_threshold < 1,
             "self_calibration.sift_contrast_threshold: must be in (0, 1), got ", sift_contrast_threshold);
  WHVS_CHECK(ratio > 0 && ratio <= 1, "self_calibration.ratio: must be in (0, 1], got ", ratio);
  WHVS_CHECK(grid >= 1 && grid <= 64, "self_calibration.grid: must be in [1, 64], got ", grid);
  WHVS_CHECK(robust == "ransac" || robust == "usac", "self_calibration.robust: expected ransac or usac, got '",
             robust, "'");
  WHVS_CHECK(ransac_iterations >= 100, "self_calibration.ransac_iterations: must be >= 100, got ",
             ransac_iterations);
  WHVS_CHECK(first_pass_features >= 16, "self_calibration.first_pass_features: must be >= 16, got ",
             first_pass_features);
  WHVS_CHECK(guided_passes >= 1 && guided_passes <= 10, "self_calibration.guided_passes: must be in [1, 10], got ",
             guided_passes);
  WHVS_CHECK(lk_window == 0 || (lk_window >= 5 && lk_window <= 101),
             "self_calibration.lk_window: must be 0 (off) or in [5, 101] px, got ", lk_window);
  WHVS_CHECK(lk_max_error_px > 0, "self_calibration.lk_max_error_px: must be > 0 px, got ", lk_max_error_px);
  WHVS_CHECK(lk_blur_sigma >= 0 && lk_blur_sigma <= 10, "self_calibration.lk_blur_sigma: must be in [0, 10] px, got ",
             lk_blur_sigma);
  WHVS_CHECK(std::isfinite(min_parallax_deg) && min_parallax_deg >= 0,
             "self_calibration.min_parallax_deg: must be >= 0 degrees, got ", min_parallax_deg);
}

cv::Mat AutoMask(const cv::Mat& image, double dark_dn, double min_std_dn, int window) {
  WHVS_CHECK(!image.empty() && image.type() == CV_8UC1, "AutoMask: expected a non-empty 8-bit gray image");
  WHVS_CHECK(window >= 2, "AutoMask: window must be >= 2 px, got ", window);
  const int bw = (image.cols + window - 1) / window, bh = (image.rows + window - 1) / window;
  cv::Mat good(bh, bw, CV_8UC1);
  for (int by = 0; by < bh; ++by) {
    for (int bx = 0; bx < bw; ++bx) {
      const cv::Rect r(bx * window, by * window, std::min(window, image.cols - bx * window),
                       std::min(window, image.rows - by * window));
      cv::Scalar mean, stddev;
      cv::meanStdDev(image(r), mean, stddev);
      good.at<uint8_t>(by, bx) = (mean[0] >= dark_dn && stddev[0] >= min_std_dn) ? 255 : 0;
    }
  }
  cv::erode(good, good, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));  // grow the bad blocks by one
  cv::Mat mask;
  cv::resize(good, mask, cv::Size(bw * window, bh * window), 0, 0, cv::INTER_NEAREST);
  return mask(cv::Rect(0, 0, image.cols, image.rows)).clone();
}

namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point a) { return std::chrono::duration<double>(Clock::now() - a).count(); }

struct Features {
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  std::vector<Eigen::Vector2d> normalized;  // undistorted normalized coordinates (NaN: invalid)
  std::vector<Eigen::Vector3d> undistorted; // K * (normalized, 1): undistorted pixels
};

cv::Mat To8Bit(const cv::Mat& image, const char* cam, size_t i) {
  WHVS_CHECK(!image.empty(), "self-calibration: ", cam, " image ", i, " is empty");
  WHVS_CHECK(image.channels() == 1, "self-calibration: ", cam, " image ", i, " has ", image.channels(),
             " channels, expected a gray image");
  if (image.depth() == CV_8U) return image;
  WHVS_CHECK(image.depth() == CV_16U, "self-calibration: ", cam, " image ", i,
             " must be 8- or 16-bit gray (got OpenCV type ", image.type(), ")");
  double lo = 0, hi = 0;
  cv::minMaxLoc(image, &lo, &hi);
  cv::Mat out;
  image.convertTo(out, CV_8U, hi > lo ? 255.0 / (hi - lo) : 1.0, hi > lo ? -lo * 255.0 / (hi - lo) : 0.0);
  return out;
}

// Indices of at most `max` keypoints, spread over grid x grid cells: first the strongest of
// each cell up to an equal share, then the strongest of the rest (so that any prefix of the
// result is spread too).
std::vector<int> SpreadKeypoints(const std::vector<cv::KeyPoint>& kps, int max, int grid, int width, int height) {
  std::vector<int> order(kps.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return kps[a].response > kps[b].response; });
  const int cells = grid * grid;
  const int share = std::max(1, max / cells);
  std::vector<int> count(cells, 0);
  std::vector<char> taken(kps.size(), 0);
  std::vector<int> out;
  out.reserve(max);
  for (size_t r = 0; r < order.size() && int(out.size()) < max; ++r) {
    const cv::KeyPoint& k = kps[order[r]];
    const int cx = std::clamp(int(k.pt.x * grid / width), 0, grid - 1);
    const int cy = std::clamp(int(k.pt.y * grid / height), 0, grid - 1);
    int& c = count[cy * grid + cx];
    if (c < share) {
      ++c;
      taken[r] = 1;
      out.push_back(order[r]);
    }
  }
  for (size_t r = 0; r < order.size() && int(out.size()) < max; ++r)
    if (!taken[r]) out.push_back(order[r]);
  return out;
}

Eigen::Vector2d PixelToNormalized(const Camera& cam, const Eigen::Vector2d& p) {
  const Eigen::Matrix3d& K = cam.K;
  const double yd = (p.y() - K(1, 2)) / K(1, 1);
  const double xd = (p.x() - K(0, 2) - K(0, 1) * yd) / K(0, 0);
  return cam.Undistort(Eigen::Vector2d(xd, yd));
}

Features Detect(const cv::Mat& image, const cv::Mat& mask, const Camera& cam, const SelfCalibrationOptions& o) {
  cv::Mat img = image;
  if (o.clahe_clip > 0) cv::createCLAHE(o.clahe_clip, cv::Size(8, 8))->apply(image, img);
  cv::Ptr<cv::Feature2D> detector;
  if (o.detector == "sift")
    detector = cv::SIFT::create(0, 3, o.sift_contrast_threshold, 10, 1.6);
  else
    detector = cv::AKAZE::create(cv::AKAZE::DESCRIPTOR_MLDB, 0, 3, 0.0005f);
  // Descriptors of all keypoints are cheap next to the scale space: describe all, then keep
  // a spread selection.
  std::vector<cv::KeyPoint> kps;
  cv::Mat desc;
  detector->detectAndCompute(img, mask, kps, desc);
  const std::vector<int> keep = SpreadKeypoints(kps, o.max_features, o.grid, img.cols, img.rows);
  Features f;
  f.keypoints.reserve(keep.size());
  f.descriptors.create(int(keep.size()), desc.cols, desc.type());
  for (size_t r = 0; r < keep.size(); ++r) {
    f.keypoints.push_back(kps[keep[r]]);
    desc.row(keep[r]).copyTo(f.descriptors.row(int(r)));
  }
  for (const cv::KeyPoint& k : f.keypoints) {
    const Eigen::Vector2d n = PixelToNormalized(cam, {k.pt.x, k.pt.y});
    f.normalized.push_back(n);
    f.undistorted.push_back(cam.K * Eigen::Vector3d(n.x(), n.y(), 1.0));
  }
  return f;
}

// Lowe ratio test on the best match a -> b, kept when the two are mutual nearest neighbours.
// Brute force (exact and deterministic; FLANN's randomized trees change the matches from run
// to run).
// Only the first `max` keypoints of each image (the strongest, spread: see SpreadKeypoints)
// take part.
std::vector<cv::DMatch> MatchMutual(const Features& a, const Features& b, double ratio, int norm, int max) {
  std::vector<cv::DMatch> out;
  const cv::Mat da = a.descriptors.rowRange(0, std::min(a.descriptors.rows, max));
  const cv::Mat db = b.descriptors.rowRange(0, std::min(b.descriptors.rows, max));
  if (da.rows < 2 || db.rows < 2) return out;
  std::vector<std::vector<cv::DMatch>> ab, ba;
  cv::BFMatcher matcher(norm, false);
  matcher.knnMatch(da, db, ab, 2);
  matcher.knnMatch(db, da, ba, 1);
  for (const auto& m : ab) {
    if (m.size() < 2) continue;
    if (m[0].distance > ratio * m[1].distance) continue;
    const int j = m[0].trainIdx;
    if (j < 0 || j >= int(ba.size()) || ba[j].empty() || ba[j][0].trainIdx != m[0].queryIdx) continue;
    out.push_back(m[0]);
  }
  return out;
}

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

Eigen::Matrix3d ExpSO3(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-15) return Eigen::Matrix3d::Identity() + Skew(w);
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

// Correspondences as homogeneous undistorted pixels (K * normalized), per camera.
struct Correspondences {
  std::vector<Eigen::Vector3d> u0, u1;  // undistorted pixels, homogeneous
  std::vector<Eigen::Vector2d> n0, n1;  // normalized undistorted coordinates
  std::vector<cv::Point2d> p0, p1;      // raw pixels
  std::vector<int> frame;
  size_t size() const { return u0.size(); }
};

// Fundamental matrix of undistorted pixels for pose (R, t).
Eigen::Matrix3d Fundamental(const StereoRig& rig, const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  return rig.cam1.K.inverse().transpose() * Skew(t) * R * rig.cam0.K.inverse();
}

// Signed Sampson distance (px) of correspondence i under F.
double Sampson(const Eigen::Matrix3d& F, const Eigen::Vector3d& u0, const Eigen::Vector3d& u1) {
  const Eigen::Vector3d Fu0 = F * u0, Ftu1 = F.transpose() * u1;
  const double e = u1.dot(Fu0);
  const double d = Fu0.x() * Fu0.x() + Fu0.y() * Fu0.y() + Ftu1.x() * Ftu1.x() + Ftu1.y() * Ftu1.y();
  return d > 0 ? e / std::sqrt(d) : 0.0;
}

double RmsSampson(const StereoRig& rig, const Correspondences& c, const std::vector<int>& idx,
                  const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  if (idx.empty()) return 0;
  const Eigen::Matrix3d F = Fundamental(rig, R, t);
  double s = 0;
  for (int i : idx) {
    const double r = Sampson(F, c.u0[i], c.u1[i]);
    s += r * r;
  }
  return std::sqrt(s / idx.size());
}

// Two unit vectors orthogonal to t and to each other.
void TangentBasis(const Eigen::Vector3d& t, Eigen::Vector3d* b1, Eigen::Vector3d* b2) {
  const Eigen::Vector3d a = std::fabs(t.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  *b1 = t.cross(a).normalized();
  *b2 = t.cross(*b1).normalized();
}

// Levenberg-Marquardt over (rotation increment w, unit-t tangent a, b) minimizing the sum of
// squared Sampson distances (px) of the correspondences idx. Returns the final rms.
double RefinePose(const StereoRig& rig, const Correspondences& c, const std::vector<int>& idx, Eigen::Matrix3d* R,
                  Eigen::Vector3d* t) {
  const int n = int(idx.size());
  auto pose = [&](const Eigen::Matrix<double, 5, 1>& x, Eigen::Matrix3d* Rx, Eigen::Vector3d* tx) {
    Eigen::Vector3d b1, b2;
    TangentBasis(*t, &b1, &b2);
    *Rx = ExpSO3(x.head<3>()) * (*R);
    *tx = (*t + x(3) * b1 + x(4) * b2).normalized();
  };
  auto residuals = [&](const Eigen::Matrix<double, 5, 1>& x, Eigen::VectorXd* r) {
    Eigen::Matrix3d Rx;
    Eigen::Vector3d tx;
    pose(x, &Rx, &tx);
    const Eigen::Matrix3d F = Fundamental(rig, Rx, tx);
    r->resize(n);
    for (int k = 0; k < n; ++k) (*r)(k) = Sampson(F, c.u0[idx[k]], c.u1[idx[k]]);
  };
  const Eigen::Matrix<double, 5, 1> zero = Eigen::Matrix<double, 5, 1>::Zero();
  Eigen::VectorXd r, rp, rm;
  residuals(zero, &r);
  double cost = r.squaredNorm();
  double lambda = -1;
  Eigen::MatrixXd J(n, 5);
  bool converged = false;
  for (int iter = 0; iter < 50 && !converged; ++iter) {
    const double h = 1e-7;
    for (int j = 0; j < 5; ++j) {
      Eigen::Matrix<double, 5, 1> x = zero;
      x(j) = h;
      residuals(x, &rp);
      x(j) = -h;
      residuals(x, &rm);
      J.col(j) = (rp - rm) / (2 * h);
    }
    const Eigen::Matrix<double, 5, 5> JtJ = J.transpose() * J;
    const Eigen::Matrix<double, 5, 1> g = J.transpose() * r;
    if (lambda < 0) lambda = 1e-4 * JtJ.diagonal().maxCoeff();
    bool improved = false;
    for (int tries = 0; tries < 12; ++tries) {
      Eigen::Matrix<double, 5, 5> A = JtJ;
      A.diagonal() += lambda * JtJ.diagonal().cwiseMax(1e-12);
      const Eigen::Matrix<double, 5, 1> dx = A.ldlt().solve(-g);
      Eigen::VectorXd rn;
      residuals(dx, &rn);
      const double cn = rn.squaredNorm();
      if (std::isfinite(cn) && cn < cost) {
        Eigen::Matrix3d Rn;
        Eigen::Vector3d tn;
        pose(dx, &Rn, &tn);
        *R = Rn;
        *t = tn;
        const double rel = (cost - cn) / std::max(cost, 1e-300);
        cost = cn;
        r = rn;
        lambda = std::max(lambda / 3, 1e-12);
        improved = true;
        converged = rel < 1e-10 || dx.norm() < 1e-12;
        break;
      }
      lambda *= 4;
    }
    if (!improved) break;
  }
  // Re-orthonormalize R.
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(*R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  *R = svd.matrixU() * svd.matrixV().transpose();
  return n > 0 ? std::sqrt(cost / n) : 0.0;
}

// Midpoint triangulation in cam0's frame: ray depths l0 (cam0) and l1 (cam1) along the
// normalized rays, and the angle between the rays.
void Triangulate(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const Eigen::Vector2d& n0,
                 const Eigen::Vector2d& n1, double* l0, double* l1, double* angle) {
  const Eigen::Vector3d d0(n0.x(), n0.y(), 1.0);
  const Eigen::Vector3d d1 = R.transpose() * Eigen::Vector3d(n1.x(), n1.y(), 1.0);  // in cam0 axes
  const Eigen::Vector3d c1 = -R.transpose() * t;
  // l0 d0 - l1 d1 = c1 (least squares).
  const double a = d0.dot(d0), b = d0.dot(d1), cc = d1.dot(d1);
  const double p = d0.dot(c1), q = d1.dot(c1);
  const double den = a * cc - b * b;
  *angle = std::acos(std::clamp(b / std::sqrt(a * cc), -1.0, 1.0));
  if (den <= 1e-18 * a * cc) {
    *l0 = *l1 = 0;
    return;
  }
  *l0 = (p * cc - b * q) / den;
  *l1 = (b * p - a * q) / den;
}

// Appends the match (i in a, j in b) of frame `frame` when both points are valid.
void AddMatch(const Features& a, int i, const Features& b, int j, int frame, Correspondences* c) {
  if (!a.normalized[i].allFinite() || !b.normalized[j].allFinite()) return;
  c->n0.push_back(a.normalized[i]);
  c->n1.push_back(b.normalized[j]);
  c->u0.push_back(a.undistorted[i]);
  c->u1.push_back(b.undistorted[j]);
  c->p0.emplace_back(a.keypoints[i].pt.x, a.keypoints[i].pt.y);
  c->p1.emplace_back(b.keypoints[j].pt.x, b.keypoints[j].pt.y);
  c->frame.push_back(frame);
}

// Matching guided by the epipolar geometry F (undistorted pixels): the candidates of a
// keypoint are those within `band` px (Sampson distance) of its epipolar line; the best
// candidate is kept when it passes the ratio test among the candidates and the two points
// are each other's best candidate.
std::vector<std::pair<int, int>> GuidedMatch(const Features& a, const Features& b, const Eigen::Matrix3d& F,
                                            double band, double ratio, int norm) {
  const int na = int(a.keypoints.size()), nb = int(b.keypoints.size());
  std::vector<Eigen::Vector3d> la(na), lb(nb);  // F u0 (line in b), F^T u1 (line in a)
  for (int i = 0; i < na; ++i) la[i] = F * a.undistorted[i];
  for (int j = 0; j < nb; ++j) lb[j] = F.transpose() * b.undistorted[j];
  constexpr float kInf = std::numeric_limits<float>::max();
  std::vector<float> best_a(na, kInf), second_a(na, kInf), best_b(nb, kInf);
  std::vector<int> arg_a(na, -1), arg_b(nb, -1);
  const double band2 = band * band;
  for (int i = 0; i < na; ++i) {
    if (!a.undistorted[i].allFinite()) continue;
    const Eigen::Vector3d& l = la[i];
    const double la2 = l.x() * l.x() + l.y() * l.y();
    const cv::Mat da = a.descriptors.row(i);
    for (int j = 0; j < nb; ++j) {
      const double e = b.undistorted[j].dot(l);
      const double den = la2 + lb[j].x() * lb[j].x() + lb[j].y() * lb[j].y();
      if (!(e * e <= band2 * den)) continue;
      const float d = float(cv::norm(da, b.descriptors.row(j), norm));
      if (d < best_a[i]) {
        second_a[i] = best_a[i];
        best_a[i] = d;
        arg_a[i] = j;
      } else if (d < second_a[i]) {
        second_a[i] = d;
      }
      if (d < best_b[j]) {
        best_b[j] = d;
        arg_b[j] = i;
      }
    }
  }
  std::vector<std::pair<int, int>> out;
  for (int i = 0; i < na; ++i) {
    const int j = arg_a[i];
    if (j < 0 || arg_b[j] != i) continue;
    if (second_a[i] < kInf && best_a[i] > ratio * second_a[i]) continue;
    out.emplace_back(i, j);
  }
  return out;
}

// LM refinement alternated with re-selection of the inliers (|Sampson| <= thr) until the set
// is stable. idx: the starting inliers, replaced by the final ones. Returns their rms.
double RefineWithReselection(const StereoRig& rig, const Correspondences& c, double thr, std::vector<int>* idx,
                             Eigen::Matrix3d* R, Eigen::Vector3d* t) {
  for (int round = 0; round < 6; ++round) {
    RefinePose(rig, c, *idx, R, t);
    const Eigen::Matrix3d F = Fundamental(rig, *R, *t);
    std::vector<int> next;
    for (size_t k = 0; k < c.size(); ++k)
      if (std::fabs(Sampson(F, c.u0[k], c.u1[k])) <= thr) next.push_back(int(k));
    const bool same = next == *idx;
    idx->swap(next);
    if (same) break;
  }
  return RmsSampson(rig, c, *idx, *R, *t);
}

// Bilinear sample of an 8-bit image at (x, y); the caller keeps (x, y) inside
// [0, cols - 1) x [0, rows - 1).
inline float Bilinear(const cv::Mat& im, float x, float y) {
  const int x0 = int(x), y0 = int(y);
  const float fx = x - x0, fy = y - y0;
  const uint8_t* r0 = im.ptr<uint8_t>(y0) + x0;
  const uint8_t* r1 = r0 + im.step[0];
  return (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
}

// Inverse-compositional Lucas-Kanade (Baker & Matthews) with the warp
// x' = (1 + p0) x + p1 y + p2, y' = y + p3: the position in `b` of the centre of the w x w
// patch of `a` around pa, started at *pb with an identity shape. The horizontal scale and
// shear absorb the disparity gradient of an oblique sea (a fifth of a pixel per pixel is
// common) for rigs whose baseline is roughly along the image rows. Patches are compared after removing their mean and scaling to the
// template's contrast (exposure and the view-dependent sea reflectance differ between the
// cameras). False when it does not converge, leaves the image, or the patch is flat.
bool TrackLk(const cv::Mat& a, const cv::Mat& b, cv::Point2f pa, int w, cv::Point2f* pb) {
  const int h = w / 2, n = (2 * h + 1) * (2 * h + 1);
  if (pa.x < h + 2 || pa.y < h + 2 || pa.x > a.cols - h - 3 || pa.y > a.rows - h - 3) return false;
  std::vector<float> t(n), sd(4 * size_t(n));
  double mean = 0;
  int k = 0;
  for (int y = -h; y <= h; ++y)
    for (int x = -h; x <= h; ++x, ++k) {
      const float u = pa.x + x, v = pa.y + y;
      t[k] = Bilinear(a, u, v);
      const float gx = 0.5f * (Bilinear(a, u + 1, v) - Bilinear(a, u - 1, v));
      const float gy = 0.5f * (Bilinear(a, u, v + 1) - Bilinear(a, u, v - 1));
      float* s = &sd[4 * size_t(k)];
      s[0] = gx * x, s[1] = gx * y, s[2] = gx, s[3] = gy;
      mean += t[k];
    }
  mean /= n;
  double tvar = 0;
  Eigen::Matrix4d H = Eigen::Matrix4d::Zero();
  for (k = 0; k < n; ++k) {
    t[k] -= float(mean);
    tvar += double(t[k]) * t[k];
    const Eigen::Map<const Eigen::Vector4f> s(&sd[4 * size_t(k)]);
    H.noalias() += (s * s.transpose()).cast<double>();
  }
  if (tvar < n * 1.0) return false;  // flat: standard deviation < 1 DN
  const Eigen::LDLT<Eigen::Matrix4d> Hinv(H);
  if (Hinv.info() != Eigen::Success || !(Hinv.vectorD().minCoeff() > 1e-9 * Hinv.vectorD().maxCoeff()))
    return false;
  const double tstd = std::sqrt(tvar / n);
  // Warp x -> A x + c (template offsets -> image b coordinates).
  Eigen::Matrix2d A = Eigen::Matrix2d::Identity();
  Eigen::Vector2d c(pb->x, pb->y);
  std::vector<float> iv(n);
  for (int it = 0; it < 40; ++it) {
    // Bounds: the warped corners stay inside b.
    const double ex = std::fabs(A(0, 0)) * h + std::fabs(A(0, 1)) * h, ey = std::fabs(A(1, 0)) * h + std::fabs(A(1, 1)) * h;
    if (!(c.x() - ex >= 0 && c.y() - ey >= 0 && c.x() + ex < b.cols - 1 && c.y() + ey < b.rows - 1)) return false;
    if (!((A - Eigen::Matrix2d::Identity()).cwiseAbs().maxCoeff() < 0.6)) return false;
    double im = 0;
    k = 0;
    for (int y = -h; y <= h; ++y)
      for (int x = -h; x <= h; ++x, ++k) {
        iv[k] = Bilinear(b, float(A(0, 0) * x + A(0, 1) * y + c.x()), float(A(1, 0) * x + A(1, 1) * y + c.y()));
        im += iv[k];
      }
    im /= n;
    double ivar = 0;
    for (k = 0; k < n; ++k) ivar += (iv[k] - im) * (iv[k] - im);
    if (!(ivar > 0)) return false;
    const double g = tstd / std::sqrt(ivar / n);
    Eigen::Vector4d rhs = Eigen::Vector4d::Zero();
    for (k = 0; k < n; ++k) {
      const double e = g * (iv[k] - im) - t[k];
      const Eigen::Map<const Eigen::Vector4f> s(&sd[4 * size_t(k)]);
      rhs += s.cast<double>() * e;
    }
    const Eigen::Vector4d dp = Hinv.solve(rhs);
    // Inverse composition: W <- W o W(dp)^-1, W(dp) = [I + D, dt].
    Eigen::Matrix2d D;
    D << 1 + dp(0), dp(1), 0, 1;
    const Eigen::Vector2d dt(dp(2), dp(3));
    const Eigen::Matrix2d Dinv = D.inverse();
    const Eigen::Vector2d c_new = c - A * Dinv * dt;
    A = A * Dinv;
    const double step = (c_new - c).norm();
    c = c_new;
    if (step < 1e-3) {
      *pb = cv::Point2f(float(c.x()), float(c.y()));
      return true;
    }
  }
  return false;
}

// Sub-pixel refinement of the cam1 positions by Lucas-Kanade (TrackLk, window w) started at
// the matched keypoints, with a forward-backward check. Rewrites the correspondences
// [begin, end) of c in place, dropping those that fail, move by > 3 px, or come back
// farther than max_err px. Returns how many were kept.
int RefineMatchesLk(const cv::Mat& img0, const cv::Mat& img1, const Camera& cam1, int w, double max_err,
                    size_t begin, Correspondences* c) {
  const size_t n = c->size() - begin;
  if (n == 0) return 0;
  std::vector<cv::Point2f> p0(n), p1(n);
  std::vector<char> ok(n, 0);
  cv::parallel_for_(cv::Range(0, int(n)), [&](const cv::Range& r) {
    for (int k = r.start; k < r.end; ++k) {
      p0[k] = cv::Point2f(float(c->p0[begin + k].x), float(c->p0[begin + k].y));
      const cv::Point2f start(float(c->p1[begin + k].x), float(c->p1[begin + k].y));
      cv::Point2f q = start, back = p0[k];
      if (!TrackLk(img0, img1, p0[k], w, &q) || cv::norm(q - start) > 3.0) continue;
      if (!TrackLk(img1, img0, q, w, &back) || cv::norm(back - p0[k]) > max_err) continue;
      p1[k] = q;
      ok[k] = 1;
    }
  });
  size_t out = begin;
  for (size_t k = 0; k < n; ++k) {
    const size_t i = begin + k;
    if (!ok[k]) continue;
    const Eigen::Vector2d q(p1[k].x, p1[k].y);
    const Eigen::Vector2d nn = PixelToNormalized(cam1, q);
    if (!nn.allFinite()) continue;
    c->n0[out] = c->n0[i];
    c->u0[out] = c->u0[i];
    c->p0[out] = c->p0[i];
    c->frame[out] = c->frame[i];
    c->n1[out] = nn;
    c->u1[out] = cam1.K * Eigen::Vector3d(nn.x(), nn.y(), 1.0);
    c->p1[out] = cv::Point2d(q.x(), q.y());
    ++out;
  }
  c->n0.resize(out);
  c->n1.resize(out);
  c->u0.resize(out);
  c->u1.resize(out);
  c->p0.resize(out);
  c->p1.resize(out);
  c->frame.resize(out);
  return int(out - begin);
}


// ---- stages of EstimateExtrinsics ---------------------------------------------------------

const char* const kCamNames[2] = {"cam0", "cam1"};

// The images of EstimateExtrinsics per camera (index 0: cam0, 1: cam1), checked.
struct Inputs {
  const Camera* cams[2] = {nullptr, nullptr};
  const std::vector<cv::Mat>* images[2] = {nullptr, nullptr};
  const std::vector<cv::Mat>* masks[2] = {nullptr, nullptr};
  size_t frames = 0;
};

Inputs CheckedInputs(const StereoRig& rig, const std::vector<cv::Mat>& cam0_images,
                     const std::vector<cv::Mat>& cam1_images, const std::vector<cv::Mat>& cam0_masks,
                     const std::vector<cv::Mat>& cam1_masks, const SelfCalibrationOptions& options) {
  options.Check();
  rig.cam0.Check("self-calibration: cam0");
  rig.cam1.Check("self-calibration: cam1");
  const size_t nf = cam0_images.size();
  WHVS_CHECK(nf > 0, "self-calibration: no images given");
  WHVS_CHECK(cam1_images.size() == nf, "self-calibration: ", nf, " cam0 images but ", cam1_images.size(),
             " cam1 images (expected synchronized pairs)");
  WHVS_CHECK(cam0_masks.empty() || cam0_masks.size() == nf, "self-calibration: ", cam0_masks.size(),
             " cam0 masks for ", nf, " frames (expected none or one per frame)");
  WHVS_CHECK(cam1_masks.empty() || cam1_masks.size() == nf, "self-calibration: ", cam1_masks.size(),
             " cam1 masks for ", nf, " frames (expected none or one per frame)");
  Inputs in;
  in.cams[0] = &rig.cam0, in.cams[1] = &rig.cam1;
  in.images[0] = &cam0_images, in.images[1] = &cam1_images;
  in.masks[0] = &cam0_masks, in.masks[1] = &cam1_masks;
  in.frames = nf;
  return in;
}

// The 8-bit images of one frame and their masks (the given one, and AutoMask with auto_mask).
struct FrameImages {
  cv::Mat img[2], mask[2];
};

FrameImages PrepareFrame(const Inputs& in, size_t i, const SelfCalibrationOptions& options) {
  FrameImages f;
  for (int c = 0; c < 2; ++c) {
    cv::Mat& img = f.img[c];
    img = To8Bit((*in.images[c])[i], kCamNames[c], i);
    WHVS_CHECK(img.cols == in.cams[c]->width && img.rows == in.cams[c]->height, "self-calibration: ",
               kCamNames[c], " image ", i, " is ", img.cols, "x", img.rows, ", expected the calibrated size ",
               in.cams[c]->width, "x", in.cams[c]->height);
    if (!in.masks[c]->empty() && !(*in.masks[c])[i].empty()) {
      const cv::Mat& m = (*in.masks[c])[i];
      WHVS_CHECK(m.type() == CV_8UC1 && m.size() == img.size(), "self-calibration: ", kCamNames[c], " mask ", i,
                 " must be CV_8UC1 of the image size ", img.cols, "x", img.rows, " (got ", m.cols, "x", m.rows,
                 ", type ", m.type(), ")");
      f.mask[c] = m.clone();
    }
    if (options.auto_mask) {
      const cv::Mat am = AutoMask(img);
      if (f.mask[c].empty())
        f.mask[c] = am;
      else
        f.mask[c] &= am;
    }
  }
  return f;
}

// The features of both images of a frame, the two cameras in parallel (cam1 on a second thread).
std::array<Features, 2> DetectPair(const FrameImages& f, const Inputs& in, const SelfCalibrationOptions& options) {
  std::array<Features, 2> out;
  std::exception_ptr failure;
  std::thread worker([&] {
    try {
      out[1] = Detect(f.img[1], f.mask[1], *in.cams[1], options);
    } catch (...) {
      failure = std::current_exception();
    }
  });
  try {
    out[0] = Detect(f.img[0], f.mask[0], *in.cams[0], options);
  } catch (...) {
    worker.join();
    throw;
  }
  worker.join();
  if (failure) std::rethrow_exception(failure);
  return out;
}

// The features of every frame and the putative matches of each pair.
struct Detections {
  std::vector<std::array<Features, 2>> feats;
  std::vector<std::array<cv::Mat, 2>> gray;  // 8-bit images (kept for Lucas-Kanade)
  Correspondences corr;                      // putative matches over all frames
  int features0 = 0, features1 = 0;          // keypoints over all frames, per camera
};

// first_features: the keypoints per image that take part in the putative matches.
Detections DetectAndMatch(const Inputs& in, const SelfCalibrationOptions& options, int norm, int first_features) {
  const size_t nf = in.frames;
  Detections d;
  d.feats.resize(nf);
  d.gray.resize(nf);
  double t_detect = 0, t_match = 0;
  for (size_t i = 0; i < nf; ++i) {
    const FrameImages f = PrepareFrame(in, i, options);
    d.gray[i] = {f.img[0], f.img[1]};
    const auto t0 = Clock::now();
    d.feats[i] = DetectPair(f, in, options);
    t_detect += Seconds(t0);
    d.features0 += int(d.feats[i][0].keypoints.size());
    d.features1 += int(d.feats[i][1].keypoints.size());
    const auto t1 = Clock::now();
    for (const cv::DMatch& m : MatchMutual(d.feats[i][0], d.feats[i][1], options.ratio, norm, first_features))
      AddMatch(d.feats[i][0], m.queryIdx, d.feats[i][1], m.trainIdx, int(i), &d.corr);
    t_match += Seconds(t1);
  }
  WHVS_LOG_INFO("self-calibration: ", d.features0, " / ", d.features1, " features, ", int(d.corr.size()),
                " putative matches over ", nf, " frames (detect ", t_detect, " s, match ", t_match, " s)");
  return d;
}

// A pose x1 = R x0 + t (|t| = 1), its inliers (indices into the correspondences) and their
// rms Sampson distance (px).
struct PoseEstimate {
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  std::vector<int> idx;
  double rms = 0;
};

// The essential matrix (RANSAC or USAC, threshold ransac_threshold_px / focal) of the
// normalized points and the pose recoverPose takes from it; idx: the essential matrix's
// inliers, rms not set. min_first: the fewest inliers accepted.
PoseEstimate EssentialPose(const StereoRig& rig, const Correspondences& corr, const SelfCalibrationOptions& options,
                           int min_first) {
  const int matches = int(corr.size());
  const double focal = 0.25 * (rig.cam0.K(0, 0) + rig.cam0.K(1, 1) + rig.cam1.K(0, 0) + rig.cam1.K(1, 1));
  const double thr = options.ransac_threshold_px;
  const double thr_n = thr / focal;
  std::vector<cv::Point2d> pts0(corr.size()), pts1(corr.size());
  for (size_t k = 0; k < corr.size(); ++k) {
    pts0[k] = {corr.n0[k].x(), corr.n0[k].y()};
    pts1[k] = {corr.n1[k].x(), corr.n1[k].y()};
  }
  const cv::Mat I = cv::Mat::eye(3, 3, CV_64F);
  cv::Mat inl;
  const auto t_ransac = Clock::now();
  cv::Mat E;
  if (options.robust == "usac") {
    cv::UsacParams p;
    p.sampler = cv::SAMPLING_UNIFORM;
    p.score = cv::SCORE_METHOD_MSAC;
    p.loMethod = cv::LOCAL_OPTIM_INNER_AND_ITER_LO;
    p.confidence = 0.9999;
    p.maxIterations = options.ransac_iterations;
    p.threshold = thr_n;
    p.loIterations = 10;
    p.loSampleSize = 14;
    p.isParallel = false;
    E = cv::findEssentialMat(pts0, pts1, I, I, cv::noArray(), cv::noArray(), inl, p);
  } else {
    E = cv::findEssentialMat(pts0, pts1, I, cv::RANSAC, 0.9999, thr_n, options.ransac_iterations, inl);
  }
  WHVS_CHECK(!E.empty() && E.rows >= 3 && E.cols == 3 && !inl.empty(),
             "self-calibration: no essential matrix found from ", matches, " matches (degenerate configuration)");
  if (E.rows > 3) E = E.rowRange(0, 3).clone();
  const int ransac_inliers = cv::countNonZero(inl);
  cv::Mat Rcv, tcv, pose_mask = inl.clone();
  const int good = cv::recoverPose(E, pts0, pts1, I, Rcv, tcv, pose_mask);
  WHVS_LOG_INFO("self-calibration: essential matrix with ", ransac_inliers, " / ", matches, " inliers, ", good,
                " in front of both cameras (", Seconds(t_ransac), " s)");
  WHVS_CHECK(ransac_inliers >= min_first, "self-calibration: only ", ransac_inliers, " of ", matches,
             " matches are inliers of the essential matrix (threshold ", thr, " px), need at least ", min_first);
  WHVS_CHECK(good >= std::min(min_first, ransac_inliers / 4),
             "self-calibration: degenerate: only ", good, " of ", ransac_inliers,
             " essential-matrix inliers triangulate in front of both cameras (zero baseline, pure rotation, "
             "or the points are all at infinity)");
  PoseEstimate est;
  cv::cv2eigen(Rcv, est.R);
  cv::cv2eigen(tcv, est.t);
  est.t.normalize();
  for (int k = 0; k < inl.rows; ++k)
    if (inl.at<uint8_t>(k)) est.idx.push_back(k);
  return est;
}

// Copies of the 8-bit images blurred by lk_blur_sigma for Lucas-Kanade (empty with lk_window 0).
std::vector<std::array<cv::Mat, 2>> LkImages(const std::vector<std::array<cv::Mat, 2>>& gray,
                                             const SelfCalibrationOptions& options) {
  std::vector<std::array<cv::Mat, 2>> blurred(gray.size());
  for (size_t i = 0; i < gray.size() && options.lk_window > 0; ++i)
    for (int c = 0; c < 2; ++c) {
      blurred[i][c] = gray[i][c];
      if (options.lk_blur_sigma > 0) cv::GaussianBlur(gray[i][c], blurred[i][c], cv::Size(), options.lk_blur_sigma);
    }
  return blurred;
}

// The matches of one guided pass: along the epipolar lines of F (band 2 ransac_threshold_px)
// in every frame, the cam1 positions refined by Lucas-Kanade when lk_window > 0.
struct GuidedPassMatches {
  Correspondences corr;
  int matches = 0;     // guided matches over all frames
  int lk_refined = 0;  // of those, kept by Lucas-Kanade
};

GuidedPassMatches GuidedPass(const StereoRig& rig, const Detections& det,
                             const std::vector<std::array<cv::Mat, 2>>& blurred, const Eigen::Matrix3d& F,
                             const SelfCalibrationOptions& options, int norm) {
  const double thr = options.ransac_threshold_px;
  GuidedPassMatches g;
  for (size_t i = 0; i < det.feats.size(); ++i) {
    const Features& a = det.feats[i][0];
    const Features& b = det.feats[i][1];
    const size_t begin = g.corr.size();
    for (const auto& [ia, ib] : GuidedMatch(a, b, F, 2 * thr, options.guided_ratio, norm))
      AddMatch(a, ia, b, ib, int(i), &g.corr);
    g.matches += int(g.corr.size() - begin);
    if (options.lk_window > 0)
      g.lk_refined += RefineMatchesLk(blurred[i][0], blurred[i][1], rig.cam1, options.lk_window,
                                      options.lk_max_error_px, begin, &g.corr);
  }
  return g;
}

// guided_passes rounds of guided matching and refinement, each from the estimate of the one
// before (so that the final matches depend on the refined estimate, not on the first one).
// A round's matches replace *corr and *est when they have enough inliers; otherwise the
// rounds stop. Sets res->guided_matches and res->lk_refined to the last round used.
void GuidedRefinement(const StereoRig& rig, const Detections& det, const SelfCalibrationOptions& options, int norm,
                      Correspondences* corr, PoseEstimate* est, SelfCalibrationResult* res) {
  const double thr = options.ransac_threshold_px;
  const std::vector<std::array<cv::Mat, 2>> blurred = LkImages(det.gray, options);
  for (int pass = 0; pass < options.guided_passes; ++pass) {
    const auto t0 = Clock::now();
    const Eigen::Matrix3d F = Fundamental(rig, est->R, est->t);
    GuidedPassMatches guided = GuidedPass(rig, det, blurred, F, options, norm);
    std::vector<int> gidx;
    for (size_t k = 0; k < guided.corr.size(); ++k)
      if (std::fabs(Sampson(F, guided.corr.u0[k], guided.corr.u1[k])) <= thr) gidx.push_back(int(k));
    // The guided set replaces the first one when it has enough inliers: with Lucas-Kanade
    // its points are several times more precise, so fewer of them still constrain more.
    const bool use =
        options.lk_window > 0 ? int(gidx.size()) >= options.min_inliers : gidx.size() > est->idx.size();
    if (!use) {
      WHVS_LOG_INFO("self-calibration: guided matching gave ", gidx.size(), " inliers only; keeping ",
                    est->idx.size());
      break;
    }
    res->guided_matches = guided.matches;
    res->lk_refined = guided.lk_refined;
    *corr = std::move(guided.corr);
    est->idx = std::move(gidx);
    est->rms = RefineWithReselection(rig, *corr, thr, &est->idx, &est->R, &est->t);
    WHVS_LOG_INFO("self-calibration: guided matching (pass ", pass + 1, "): ", guided.matches, " matches (",
                  guided.lk_refined, " kept by Lucas-Kanade), ", est->idx.size(), " inliers, rms ", est->rms,
                  " px (", Seconds(t0), " s)");
  }
}

// Of the inliers idx under pose (R, t): those whose rays meet at more than min_par rad
// (*parallax), and of them the ones in front of both cameras (returned).
int CountInFront(const Correspondences& corr, const std::vector<int>& idx, const Eigen::Matrix3d& R,
                 const Eigen::Vector3d& t, double min_par, int* parallax) {
  int front = 0;
  *parallax = 0;
  for (int k : idx) {
    double l0, l1, ang;
    Triangulate(R, t, corr.n0[k], corr.n1[k], &l0, &l1, &ang);
    if (ang <= min_par) continue;
    ++*parallax;
    if (l0 > 0 && l1 > 0) ++front;
  }
  return front;
}

// Cheirality of the refined pose: T takes the sign that puts more points in front of both
// cameras, the parallax check, and the points clearly behind a camera are dropped from the
// inliers (the pose refined again without them). Sets res->t_sign_flipped and
// res->parallax_inliers.
void EnforceCheirality(const StereoRig& rig, const Correspondences& corr, const SelfCalibrationOptions& options,
                       PoseEstimate* est, SelfCalibrationResult* res) {
  const double min_par = options.min_parallax_deg * M_PI / 180.0;
  int par_pos = 0, par_neg = 0;
  const int front_pos = CountInFront(corr, est->idx, est->R, est->t, min_par, &par_pos);
  const int front_neg = CountInFront(corr, est->idx, est->R, -est->t, min_par, &par_neg);
  if (front_neg > front_pos) {
    est->t = -est->t;
    res->t_sign_flipped = true;
    WHVS_LOG_WARN("self-calibration: the refined T points the other way than recoverPose's (", front_neg, " vs ",
                  front_pos, " points in front); using the cheirality-consistent sign");
  }
  res->parallax_inliers = par_pos;
  WHVS_CHECK(res->parallax_inliers >= options.min_inliers / 2, "self-calibration: degenerate: only ",
             res->parallax_inliers, " of ", est->idx.size(), " inliers have rays meeting at more than ",
             options.min_parallax_deg, " deg (zero baseline, pure rotation, or all points at infinity)");
  std::vector<int> kept;
  for (int k : est->idx) {
    double l0, l1, ang;
    Triangulate(est->R, est->t, corr.n0[k], corr.n1[k], &l0, &l1, &ang);
    if (ang > min_par && (l0 <= 0 || l1 <= 0)) continue;  // clearly behind a camera
    kept.push_back(k);
  }
  if (kept.size() != est->idx.size()) {
    est->idx.swap(kept);
    est->rms = RefinePose(rig, corr, est->idx, &est->R, &est->t);
  }
}

// The final inliers (checked against min_inliers), their pixels and frames, and the pose
// (T scaled to the baseline when one is given) into *res.
void FillResult(const Correspondences& corr, const PoseEstimate& est, const SelfCalibrationOptions& options,
                size_t frames, SelfCalibrationResult* res) {
  res->inliers = int(est.idx.size());
  res->rms_epipolar_px = est.rms;
  WHVS_CHECK(res->inliers >= options.min_inliers, "self-calibration: only ", res->inliers,
             " inliers after refinement (of ", corr.size(), " matches), need at least min_inliers = ",
             options.min_inliers);
  res->inliers_per_frame.assign(frames, 0);
  for (int k : est.idx) {
    ++res->inliers_per_frame[corr.frame[k]];
    res->inlier_pixels0.push_back(corr.p0[k]);
    res->inlier_pixels1.push_back(corr.p1[k]);
    res->inlier_frames.push_back(corr.frame[k]);
  }
  res->cam1_from_cam0.R = est.R;
  res->cam1_from_cam0.t = est.t * (options.baseline > 0 ? options.baseline : 1.0);
}

}  // namespace

SelfCalibrationResult EstimateExtrinsics(const StereoRig& rig, const std::vector<cv::Mat>& cam0_images,
                                         const std::vector<cv::Mat>& cam1_images,
                                         const std::vector<cv::Mat>& cam0_masks,
                                         const std::vector<cv::Mat>& cam1_masks,
                                         const SelfCalibrationOptions& options) {
  const auto t_start = Clock::now();
  const Inputs in = CheckedInputs(rig, cam0_images, cam1_images, cam0_masks, cam1_masks, options);
  const size_t nf = in.frames;
  const int norm = options.detector == "sift" ? cv::NORM_L2 : cv::NORM_HAMMING;
  // The first estimate matches a subset (brute force costs n^2); the guided passes use all.
  const int first_features = options.guided_matching ? std::min(options.max_features, options.first_pass_features)
                                                      : options.max_features;
  SelfCalibrationResult res;
  res.frames_used = int(nf);

  // ---- features (the two cameras of a frame in parallel) and putative matches ----------
  Detections det = DetectAndMatch(in, options, norm, first_features);
  res.features0 = det.features0;
  res.features1 = det.features1;
  res.matches = int(det.corr.size());
  // The first estimate needs fewer points than the final one (the guided pass adds more).
  const int min_first = std::min(options.min_inliers, 50);
  WHVS_CHECK(res.matches >= min_first, "self-calibration: only ", res.matches, " putative matches over ", nf,
             " frames (", res.features0, " cam0 / ", res.features1, " cam1 features), need at least ", min_first,
             ": too little texture, wrong masks, or the cameras do not overlap");

  // ---- essential matrix on normalized points -------------------------------------------
  Correspondences corr = std::move(det.corr);
  PoseEstimate est = EssentialPose(rig, corr, options, min_first);

  // ---- refinement: LM on Sampson distances, inliers re-selected --------------------------
  res.initial_rms_epipolar_px = RmsSampson(rig, corr, est.idx, est.R, est.t);
  est.rms = RefineWithReselection(rig, corr, options.ransac_threshold_px, &est.idx, &est.R, &est.t);
  WHVS_LOG_INFO("self-calibration: refined: ", est.idx.size(), " inliers, rms Sampson distance ",
                res.initial_rms_epipolar_px, " -> ", est.rms, " px");

  // ---- guided matching along the epipolar lines, then refinement again ------------------
  if (options.guided_matching) GuidedRefinement(rig, det, options, norm, &corr, &est, &res);

  // ---- cheirality of the refined pose; points behind a camera are not inliers -----------
  EnforceCheirality(rig, corr, options, &est, &res);

  FillResult(corr, est, options, nf, &res);
  const Eigen::Vector3d c1 = -est.R.transpose() * est.t;
  WHVS_LOG_INFO("self-calibration: ", res.inliers, " inliers, rms Sampson distance ", est.rms,
                " px; cam1 centre direction in cam0 (", c1.x(), ", ", c1.y(), ", ", c1.z(), ") (",
                Seconds(t_start), " s)");
  return res;
}

}  // namespace whvs
