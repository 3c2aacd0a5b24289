// The mean sea plane: RANSAC + Tukey IRLS, plane averaging, the sea frame (plane.h).
//
// FitPlane, step by step (all in double, about the centroid of the subsample):
//  1. the finite points, a random subsample S of at most max_points (partial Fisher-Yates
//     from std::mt19937_64(seed)), and its first <= 5000 points as the scoring set T;
//  2. ransac_iterations candidate planes through 3 distinct points of S (nearly collinear
//     triples are redrawn);
//  3. automatic threshold (inlier_threshold <= 0): the first fit is the candidate with the
//     smallest 10% quantile of |r| over T (a least-quantile-of-squares fit that tolerates up
//     to 90% outliers); its residual scale over S is a trimmed MAD, iterated to a fixed
//     point: sigma <- 1.4826 k * median(|r| : |r| < 3 sigma), starting from the plain MAD of
//     all points (k = 1.005 corrects the median of a Gaussian truncated at 3 sigma), so that
//     uniform junk does not inflate it; the threshold is 3 sigma;
//  4. the candidate with the lowest MSAC cost sum min(r^2, t^2) over T; least squares on its
//     inliers in S;
//  5. refine_iterations of IRLS with Tukey's biweight, c = 4.685 sigma (sigma re-estimated
//     as in 3 from the current residuals when automatic; t / 3 otherwise); each step is a
//     weighted total-least-squares fit (smallest eigenvector of the weighted covariance);
//  6. the inliers (|r| <= t, t re-estimated as 3 sigma when automatic) give inlier_fraction and
//     rms; fewer than 20% of S is an error.
#include "whvs/geometry/plane.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <limits>
#include <random>

#include "whvs/core/error.h"

namespace whvs {

namespace {

// Deterministic random numbers (the same on every platform: std::mt19937_64 is fully
// specified, and the conversions below are ours, not the library's distributions).
class Rng {
 public:
  explicit Rng(uint64_t seed) : gen_(seed) {}
  // Uniform in [0, 1): the top 53 bits.
  double Uniform() { return double(gen_() >> 11) * 0x1.0p-53; }
  // Uniform integer in [0, n).
  size_t Index(size_t n) { return std::min(n - 1, size_t(Uniform() * double(n))); }

 private:
  std::mt19937_64 gen_;
};

struct PlaneD {
  Eigen::Vector3d n;
  double d;
};

double Quantile(std::vector<double>* v, double q) {
  if (v->empty()) return 0;
  const size_t k = std::min(v->size() - 1, size_t(q * double(v->size() - 1) + 0.5));
  std::nth_element(v->begin(), v->begin() + k, v->end());
  return (*v)[k];
}

// Robust scale of residuals (see the file comment, step 3). `work` is reused.
double TrimmedScale(const std::vector<double>& abs_r, std::vector<double>* work) {
  *work = abs_r;
  double sigma = 1.4826 * Quantile(work, 0.5);
  for (int it = 0; it < 50 && sigma > 0; ++it) {
    work->clear();
    const double cut = 3 * sigma;
    for (double r : abs_r)
      if (r < cut) work->push_back(r);
    if (work->size() < 3) break;
    const double next = 1.4826 * 1.005 * Quantile(work, 0.5);
    const bool done = std::fabs(next - sigma) <= 1e-6 * sigma;
    sigma = next;
    if (done) break;
  }
  return sigma;
}

// Weighted total least squares plane (weights may be null: all 1). Returns false when the
// weights vanish.
bool FitWeighted(const std::vector<Eigen::Vector3d>& p, const std::vector<double>* w, PlaneD* plane) {
  double sw = 0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < p.size(); ++i) {
    const double wi = w ? (*w)[i] : 1.0;
    if (wi <= 0) continue;
    sw += wi;
    mean += wi * p[i];
  }
  if (!(sw > 0)) return false;
  mean /= sw;
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < p.size(); ++i) {
    const double wi = w ? (*w)[i] : 1.0;
    if (wi <= 0) continue;
    const Eigen::Vector3d q = p[i] - mean;
    C.noalias() += wi * q * q.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  Eigen::Vector3d n = es.eigenvectors().col(0);  // smallest eigenvalue first
  if (plane->n.dot(n) < 0) n = -n;              // keep the orientation of the previous plane
  plane->n = n;
  plane->d = -n.dot(mean);
  return true;
}

void Residuals(const std::vector<Eigen::Vector3d>& p, const PlaneD& plane, std::vector<double>* abs_r) {
  abs_r->resize(p.size());
  for (size_t i = 0; i < p.size(); ++i) (*abs_r)[i] = std::fabs(plane.n.dot(p[i]) + plane.d);
}

}  // namespace

PlaneFit FitPlane(const std::vector<Eigen::Vector3f>& points, const PlaneFitOptions& options) {
  WHVS_CHECK(options.ransac_iterations >= 1, "plane fit: ransac_iterations must be >= 1, got ",
             options.ransac_iterations);
  WHVS_CHECK(std::isfinite(options.inlier_threshold), "plane fit: inlier_threshold must be finite");
  WHVS_CHECK(options.max_points >= 100, "plane fit: max_points must be >= 100, got ", options.max_points);
  WHVS_CHECK(options.refine_iterations >= 0, "plane fit: refine_iterations must be >= 0, got ",
             options.refine_iterations);

  // 1. Finite points, random subsample S, scoring set T.
  std::vector<uint32_t> idx;
  idx.reserve(points.size());
  WHVS_CHECK(points.size() < (size_t(1) << 32), "plane fit: too many points (", points.size(), ")");
  for (size_t i = 0; i < points.size(); ++i)
    if (points[i].allFinite()) idx.push_back(uint32_t(i));
  WHVS_CHECK(idx.size() >= 100, "plane fit: need at least 100 finite points, got ", idx.size(), " (of ",
             points.size(), ")");
  Rng rng(options.seed);
  const size_t m = std::min(idx.size(), size_t(options.max_points));
  for (size_t i = 0; i < m; ++i) std::swap(idx[i], idx[i + rng.Index(idx.size() - i)]);
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < m; ++i) centre += points[idx[i]].cast<double>();
  centre /= double(m);
  std::vector<Eigen::Vector3d> S(m);
  double spread2 = 0;
  for (size_t i = 0; i < m; ++i) {
    S[i] = points[idx[i]].cast<double>() - centre;
    spread2 += S[i].squaredNorm();
  }
  const double spread = std::sqrt(spread2 / double(m));  // rms distance from the centroid
  WHVS_CHECK(spread > 0, "plane fit: all points coincide");
  const size_t nt = std::min(m, size_t(5000));
  const std::vector<Eigen::Vector3d> T(S.begin(), S.begin() + nt);

  // 2. Candidate planes.
  std::vector<PlaneD> candidates;
  candidates.reserve(options.ransac_iterations);
  const int max_draws = 20 * options.ransac_iterations + 100;
  for (int draw = 0; draw < max_draws && int(candidates.size()) < options.ransac_iterations; ++draw) {
    const size_t a = rng.Index(m), b = rng.Index(m), c = rng.Index(m);
    if (a == b || b == c || a == c) continue;
    const Eigen::Vector3d e1 = S[b] - S[a], e2 = S[c] - S[a];
    const Eigen::Vector3d nn = e1.cross(e2);
    const double nn_norm = nn.norm();
    if (!(nn_norm > 1e-6 * e1.norm() * e2.norm())) continue;  // nearly collinear
    PlaneD p{nn / nn_norm, 0};
    p.d = -p.n.dot(S[a]);
    candidates.push_back(p);
  }
  WHVS_CHECK(!candidates.empty(), "plane fit: the points are degenerate (collinear); no plane through them");

  std::vector<double> abs_r, work;
  const bool automatic = options.inlier_threshold <= 0;
  const double tiny = 1e-9 * spread;  // floor of the threshold (noise-free data)
  double threshold = options.inlier_threshold;

  // 3. Automatic threshold from the least-quantile first fit.
  if (automatic) {
    double best_q = std::numeric_limits<double>::infinity();
    size_t best = 0;
    for (size_t k = 0; k < candidates.size(); ++k) {
      Residuals(T, candidates[k], &abs_r);
      const double q = Quantile(&abs_r, 0.1);
      if (q < best_q) {
        best_q = q;
        best = k;
      }
    }
    Residuals(S, candidates[best], &abs_r);
    threshold = std::max(3 * TrimmedScale(abs_r, &work), tiny);
  }

  // 4. MSAC selection, least squares on the inliers.
  const double t2 = threshold * threshold;
  double best_cost = std::numeric_limits<double>::infinity();
  PlaneD plane = candidates[0];
  for (const PlaneD& cand : candidates) {
    double cost = 0;
    for (const Eigen::Vector3d& p : T) {
      const double r = cand.n.dot(p) + cand.d;
      cost += std::min(r * r, t2);
    }
    if (cost < best_cost) {
      best_cost = cost;
      plane = cand;
    }
  }
  {
    Residuals(S, plane, &abs_r);
    std::vector<double> w(m);
    for (size_t i = 0; i < m; ++i) w[i] = abs_r[i] <= threshold ? 1.0 : 0.0;
    FitWeighted(S, &w, &plane);
  }

  // 5. IRLS with Tukey's biweight.
  std::vector<double> w(m);
  for (int it = 0; it < options.refine_iterations; ++it) {
    Residuals(S, plane, &abs_r);
    const double sigma = automatic ? std::max(TrimmedScale(abs_r, &work), tiny / 3) : threshold / 3;
    const double c = 4.685 * sigma;
    for (size_t i = 0; i < m; ++i) {
      const double u = abs_r[i] / c;
      w[i] = u < 1 ? (1 - u * u) * (1 - u * u) : 0.0;
    }
    const Eigen::Vector3d n_old = plane.n;
    const double d_old = plane.d;
    if (!FitWeighted(S, &w, &plane)) break;
    if ((plane.n - n_old).norm() < 1e-12 && std::fabs(plane.d - d_old) < 1e-12 * spread) break;
  }

  // 6. Inliers and statistics.
  Residuals(S, plane, &abs_r);
  if (automatic) threshold = std::max(3 * TrimmedScale(abs_r, &work), tiny);
  size_t inliers = 0;
  double sum2 = 0;
  for (double r : abs_r)
    if (r <= threshold) {
      ++inliers;
      sum2 += r * r;
    }
  const double fraction = double(inliers) / double(m);
  WHVS_CHECK(fraction >= 0.2, "plane fit: no plane explains at least 20% of the ", m,
             " points (best: ", 100 * fraction, "% within ", threshold, ")");

  PlaneFit fit;
  fit.plane.n = plane.n;
  fit.plane.d = plane.d - plane.n.dot(centre);  // back from centroid coordinates
  if (fit.plane.d < 0) {
    fit.plane.n = -fit.plane.n;
    fit.plane.d = -fit.plane.d;
  }
  fit.inlier_fraction = fraction;
  fit.rms = inliers ? std::sqrt(sum2 / double(inliers)) : 0.0;
  fit.points = points.size();
  fit.used = m;
  fit.inliers = inliers;
  fit.threshold = threshold;
  return fit;
}

PlaneUncertainty MeanPlaneUncertainty(const std::vector<Plane>& planes, const Plane& mean,
                                      const Eigen::Vector3d& point) {
  PlaneUncertainty u;
  u.planes = int(planes.size());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (planes.size() < 2) {
    u.height = u.tilt_deg = nan;
    return u;
  }
  const Eigen::Vector3d nm = mean.n.normalized();
  std::vector<double> h;
  double tilt2 = 0;
  for (const Plane& p : planes) {
    const double len = p.n.norm();
    WHVS_CHECK(len > 0 && std::isfinite(len) && std::isfinite(p.d), "MeanPlaneUncertainty: invalid plane");
    Eigen::Vector3d n = p.n / len;
    double d = p.d / len;
    if (n.dot(nm) < 0) n = -n, d = -d;  // the orientation of the mean
    // The plane's point on the line point + t nm: n . (point + t nm) + d = 0.
    h.push_back(-(n.dot(point) + d) / n.dot(nm));
    const double angle = std::acos(std::clamp(n.dot(nm), -1.0, 1.0)) * 180 / M_PI;
    tilt2 += angle * angle;
  }
  double mh = 0;
  for (double v : h) mh += v / double(h.size());
  double var = 0;
  for (double v : h) var += (v - mh) * (v - mh) / double(h.size() - 1);
  const double n = double(planes.size());
  u.height = std::sqrt(var / n);
  u.tilt_deg = std::sqrt(tilt2 / n) / std::sqrt(n);
  return u;
}

Plane AveragePlanes(const std::vector<Plane>& planes) {
  WHVS_CHECK(!planes.empty(), "AveragePlanes: no planes given");
  Eigen::Vector3d n_sum = Eigen::Vector3d::Zero(), ref = Eigen::Vector3d::Zero();
  double d_sum = 0;
  for (size_t i = 0; i < planes.size(); ++i) {
    const double norm = planes[i].n.norm();
    WHVS_CHECK(std::isfinite(norm) && norm > 0 && std::isfinite(planes[i].d), "AveragePlanes: plane ", i,
               " has an invalid normal or offset");
    Eigen::Vector3d n = planes[i].n / norm;
    double d = planes[i].d / norm;
    if (i == 0) ref = n;
    if (n.dot(ref) < 0) {  // same orientation as the first plane
      n = -n;
      d = -d;
    }
    n_sum += n;
    d_sum += d;
  }
  const double norm = n_sum.norm();
  WHVS_CHECK(norm > 1e-12 * double(planes.size()), "AveragePlanes: the normals cancel out");
  Plane out;
  out.n = n_sum / norm;
  out.d = d_sum / double(planes.size());
  if (out.d < 0) {
    out.n = -out.n;
    out.d = -out.d;
  }
  return out;
}

Rigid3 SeaFromCam0(const Plane& plane_in_cam0) {
  const double norm = plane_in_cam0.n.norm();
  WHVS_CHECK(std::isfinite(norm) && norm > 0 && std::isfinite(plane_in_cam0.d),
             "SeaFromCam0: the plane has an invalid normal or offset");
  Eigen::Vector3d z = plane_in_cam0.n / norm;
  double d = plane_in_cam0.d / norm;
  if (d < 0) {  // cam0's centre on the positive side: Z towards the cameras
    z = -z;
    d = -d;
  }
  // X: cam0's optical axis projected onto the plane; for a camera looking straight down,
  // the image "up" direction (-y_cam0) projected instead (continuous with a pitched camera).
  Eigen::Vector3d x = Eigen::Vector3d::UnitZ() - z.z() * z;
  if (x.norm() < 1e-9) x = -Eigen::Vector3d::UnitY() - (-z.y()) * z;
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Rigid3 sea_from_cam0;
  sea_from_cam0.R.row(0) = x.transpose();
  sea_from_cam0.R.row(1) = y.transpose();
  sea_from_cam0.R.row(2) = z.transpose();
  // The origin o = -d z (foot of cam0's centre) maps to 0: t = -R o = (0, 0, d).
  sea_from_cam0.t = Eigen::Vector3d(0, 0, d);
  return sea_from_cam0;
}

}  // namespace whvs
