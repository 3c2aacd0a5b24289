// The mean sea plane and the sea frame.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "whvs/camera/camera.h"

namespace whvs {

// Plane n . x + d = 0 with |n| = 1, in the frame of the points (cam0). The normal points
// towards the cameras' side (n . c0 + d > 0 for cam0's centre c0 = 0, i.e. d > 0).
struct Plane {
  Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  double d = 0;
  double Distance(const Eigen::Vector3d& x) const { return n.dot(x) + d; }
};

struct PlaneFitOptions {
  int ransac_iterations = 500;
  double inlier_threshold = 0.0;   // distance, same unit as the points; <= 0: automatic
                                   // (3x a robust (MAD) scale of the residuals of a first fit)
  int max_points = 200000;         // random subsample for speed
  uint64_t seed = 1;
  int refine_iterations = 5;       // iteratively reweighted least squares (Tukey) after RANSAC
};

struct PlaneFit {
  Plane plane;
  double inlier_fraction = 0;      // inliers / used
  double rms = 0;                  // rms distance of the inliers
  size_t points = 0;               // points given
  size_t used = 0;                 // finite points used (the subsample, <= max_points)
  size_t inliers = 0;              // inliers among the used points (|distance| <= threshold)
  double threshold = 0;            // inlier threshold applied (the automatic one when <= 0 was asked)
};

// RANSAC followed by weighted least-squares refinement. Throws whvs::Error when fewer than
// 100 points are given or no plane explains at least 20% of them.
// Non-finite points are ignored. Deterministic for a given seed (std::mt19937_64 with its
// own bits-to-double conversion). The automatic threshold: the first fit is the candidate
// plane with the smallest 10% quantile of |distance|; sigma is its MAD scale, trimmed at
// 3 sigma and iterated to a fixed point (uniform junk does not inflate it); threshold =
// 3 sigma. Tukey IRLS then uses c = 4.685 sigma (sigma re-estimated each iteration), or
// c = 4.685 / 3 * inlier_threshold when a threshold is given. See plane.cc.
PlaneFit FitPlane(const std::vector<Eigen::Vector3f>& points, const PlaneFitOptions& options);

// Average of several planes (normals averaged and renormalized, offsets averaged).
// Each plane is first normalized (|n| = 1) and flipped to the orientation of the first one;
// the result has d >= 0. Throws whvs::Error for an empty list or an invalid plane.
Plane AveragePlanes(const std::vector<Plane>& planes);

// How well the mean of several planes (the per-frame planes of a record) places the sea plane:
// the standard errors of the mean's height at `point` (cam0 frame, on `mean`; the unit of the
// planes) and of its tilt (deg), i.e. the planes' sample standard deviation of the height
// along mean's normal at the point, and their rms angle to mean, over sqrt(n). Fewer than 2
// planes: NaN.
struct PlaneUncertainty {
  double height = 0, tilt_deg = 0;
  int planes = 0;
};
PlaneUncertainty MeanPlaneUncertainty(const std::vector<Plane>& planes, const Plane& mean,
                                      const Eigen::Vector3d& point);

// sea_from_cam0 for a plane in cam0's frame (DESIGN.md): Z along the plane normal (towards
// the cameras), Z = 0 on the plane, origin at the orthogonal projection of cam0's centre,
// X along the projection of cam0's optical axis (+z_cam0) onto the plane, Y = Z x X.
// The plane need not be normalized or oriented (it is, first: |n| = 1, d >= 0); cam0's centre
// is then at (0, 0, d) in the sea frame. A camera looking straight down along the normal
// takes X along the projection of its image "up" direction (-y_cam0) instead.
Rigid3 SeaFromCam0(const Plane& plane_in_cam0);

}  // namespace whvs
