#include "whvs/synth/objects.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "whvs/synth/sensor_effects.h"

namespace whvs {
namespace {

using synth_random::SplitMix;
using synth_random::Uniform01;

inline double Smooth(double t) { return t * t * (3 - 2 * t); }

inline double Smoothstep(double a, double b, double x) { return Smooth(std::clamp((x - a) / (b - a), 0.0, 1.0)); }

inline double Lattice3(int64_t i, int64_t j, int64_t k, uint64_t seed) {
  return Uniform01(SplitMix(seed ^ (uint64_t(i) * 0x9E3779B97F4A7C15ull) ^ (uint64_t(j) * 0xC2B2AE3D27D4EB4Full) ^
                            (uint64_t(k) * 0x165667B19E3779F9ull)));
}

// Value noise in [0, 1] on the unit lattice (smoothstep-trilinear); |grad| <= 1.5 sqrt(3).
double ValueNoise3(const Eigen::Vector3d& p, uint64_t seed) {
  const double fx = std::floor(p.x()), fy = std::floor(p.y()), fz = std::floor(p.z());
  const int64_t i = int64_t(fx), j = int64_t(fy), k = int64_t(fz);
  const double ax = Smooth(p.x() - fx), ay = Smooth(p.y() - fy), az = Smooth(p.z() - fz);
  auto plane = [&](int64_t kk) {
    const double a = Lattice3(i, j, kk, seed), b = Lattice3(i + 1, j, kk, seed);
    const double c = Lattice3(i, j + 1, kk, seed), d = Lattice3(i + 1, j + 1, kk, seed);
    return (a + (b - a) * ax) * (1 - ay) + (c + (d - c) * ax) * ay;
  };
  const double lo = plane(k), hi = plane(k + 1);
  return lo + (hi - lo) * az;
}

// Value noise in [0, 1] on the unit lattice (smoothstep-bilinear); |grad| <= 1.5 sqrt(2).
double ValueNoise2(double x, double y, uint64_t seed) {
  const double fx = std::floor(x), fy = std::floor(y);
  const int64_t i = int64_t(fx), j = int64_t(fy);
  const double ax = Smooth(x - fx), ay = Smooth(y - fy);
  const double a = Lattice3(i, j, 0, seed), b = Lattice3(i + 1, j, 0, seed);
  const double c = Lattice3(i, j + 1, 0, seed), d = Lattice3(i + 1, j + 1, 0, seed);
  return (a + (b - a) * ax) * (1 - ay) + (c + (d - c) * ax) * ay;
}

// The rock's radial displacement noise on the unit sphere: two low octaves and a weak third
// (crags).
constexpr int kRockOctaves = 3;
constexpr double kRockFreq[kRockOctaves] = {1.3, 2.9, 6.5}, kRockWeight[kRockOctaves] = {0.6, 0.28, 0.12};
// The land's height noise: cells (m, times max(1, roughness / 1 m)) and weights.
constexpr double kLandCell[3] = {14.0, 5.0, 2.0}, kLandWeight[3] = {0.55, 0.3, 0.15};
// The texture: cells (m) and weights of the octaves.
constexpr double kTexCell[5] = {1.5, 0.5, 0.18, 0.08, 0.035}, kTexWeight[5] = {0.28, 0.24, 0.2, 0.16, 0.12};
const double kNoiseGrad3 = 1.5 * std::sqrt(3.0), kNoiseGrad2 = 1.5 * std::sqrt(2.0);

Eigen::Matrix3d Yaw(double yaw) { return Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

}  // namespace

namespace {

// IntersectBox with the yaw's cosine and sine.
bool IntersectBoxCS(const Eigen::Vector3d& centre, const Eigen::Vector3d& size, double c, double s,
                    const Eigen::Vector3d& o, const Eigen::Vector3d& d, double* t_near, double* t_far) {
  const Eigen::Vector3d r = o - centre;
  // The ray in the box's axes (the inverse yaw).
  const double q0[3] = {c * r.x() + s * r.y(), -s * r.x() + c * r.y(), r.z()};
  const double qd[3] = {c * d.x() + s * d.y(), -s * d.x() + c * d.y(), d.z()};
  double tn = -1e300, tf = 1e300;
  for (int i = 0; i < 3; ++i) {
    const double h = 0.5 * size[i];
    if (std::fabs(qd[i]) < 1e-15) {
      if (std::fabs(q0[i]) > h) return false;
      continue;
    }
    double t1 = (-h - q0[i]) / qd[i], t2 = (h - q0[i]) / qd[i];
    if (t1 > t2) std::swap(t1, t2);
    tn = std::max(tn, t1);
    tf = std::min(tf, t2);
    if (tn > tf) return false;
  }
  if (tf <= 0) return false;
  *t_near = tn;
  *t_far = tf;
  return true;
}

}  // namespace

bool IntersectBox(const Eigen::Vector3d& centre, const Eigen::Vector3d& size, double yaw, const Eigen::Vector3d& o,
                  const Eigen::Vector3d& d, double* t_near, double* t_far) {
  return IntersectBoxCS(centre, size, std::cos(yaw), std::sin(yaw), o, d, t_near, t_far);
}

SceneObjects::SceneObjects(const std::vector<SceneObject>& objects, double z_floor) : z_floor_(z_floor) {
  for (const SceneObject& o : objects) {
    Item it;
    it.o = o;
    if (o.type == "box" || o.type == "rock") it.centre = Eigen::Vector3d(o.centre[0], o.centre[1], o.centre[2]);
    if (o.type == "box") {
      it.size = Eigen::Vector3d(o.size[0], o.size[1], o.size[2]);
      it.cos_yaw = std::cos(o.yaw), it.sin_yaw = std::sin(o.yaw);
      it.bound_radius = 0.5 * it.size.norm();
    }
    if (o.type == "rock") {
      const Eigen::Vector3d inv(1 / o.radii[0], 1 / o.radii[1], 1 / o.radii[2]);
      it.object_from_sea = inv.asDiagonal() * Yaw(o.yaw).transpose();
      // |grad F| <= 1 (radial) + 2 roughness |grad n| / |q| (tangential), |q| >= 1 - roughness
      // outside the surface.
      double gn = 0;
      for (int k = 0; k < kRockOctaves; ++k) gn += kNoiseGrad3 * kRockWeight[k] * kRockFreq[k];
      it.lipschitz = 1 + 2 * o.roughness * gn / (1 - o.roughness);
    }
    if (o.type == "land") {
      it.rise = Eigen::Vector2d(std::cos(o.azimuth), std::sin(o.azimuth));
      it.cell_scale = std::max(1.0, o.roughness);  // rougher land: larger features, bounded slopes
      double gn = 0;
      for (int k = 0; k < 3; ++k) gn += kLandWeight[k] * kNoiseGrad2 / (kLandCell[k] * it.cell_scale);
      it.lipschitz = o.slope + 2 * o.roughness * gn;
    }
    items_.push_back(it);
  }
}

double SceneObjects::RockFunction(int index, const Eigen::Vector3d& p) const {
  const Item& it = items_[index];
  const Eigen::Vector3d q = it.object_from_sea * (p - it.centre);
  const double r = q.norm();
  if (r < 1e-12) return -1;
  const Eigen::Vector3d u = q / r;
  double n = 0;
  for (int k = 0; k < kRockOctaves; ++k)
    n += kRockWeight[k] * ValueNoise3(kRockFreq[k] * u + Eigen::Vector3d(11.3 * k, 5.7, 3.1), it.o.seed * 7 + k);
  return r - (1 + it.o.roughness * (2 * n - 1));
}

double SceneObjects::LandHeight(int index, double x, double y) const {
  const Item& it = items_[index];
  const SceneObject& o = it.o;
  const double s = (x - o.shore_point[0]) * it.rise.x() + (y - o.shore_point[1]) * it.rise.y();
  double n = 0;
  if (o.roughness > 0)
    for (int k = 0; k < 3; ++k) {
      const double cell = kLandCell[k] * it.cell_scale;
      n += kLandWeight[k] * ValueNoise2(x / cell, y / cell, o.seed * 5 + k);
    }
  return std::min(o.slope * s, o.height_max) + o.roughness * (2 * n - 1);
}

bool SceneObjects::IntersectRock(const Item& it, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                                 double* t_hit) const {
  // The bounding ellipsoid |q| <= 1 + roughness, analytically.
  const Eigen::Vector3d q0 = it.object_from_sea * (o - it.centre), qd = it.object_from_sea * d;
  const double R = 1 + it.o.roughness + 1e-9;
  const double a = qd.squaredNorm(), b = q0.dot(qd), c = q0.squaredNorm() - R * R;
  const double disc = b * b - a * c;
  if (disc <= 0) return false;
  const double sq = std::sqrt(disc);
  double t = std::max((-b - sq) / a, 1e-9);
  const double t1 = std::min((-b + sq) / a, t_max);
  if (t >= t1) return false;
  const int index = int(&it - items_.data());
  // Sphere tracing in the unit frame: a step of F / L there never crosses the surface. Steps
  // of at least 1% of the radius, with bisection when one ends inside, can only miss slivers
  // less than 1e-4 of the radius deep at the silhouette.
  const double qn = std::sqrt(a), min_dq = 0.01;
  double F = RockFunction(index, o + t * d);
  if (F <= 0) {  // the bounding volume's entry is already inside (grazing numerics)
    *t_hit = t;
    return true;
  }
  for (int iter = 0; iter < 4000; ++iter) {
    const double dq = F / it.lipschitz;
    if (dq < 1e-6) {
      *t_hit = t;
      return true;
    }
    const double te = std::min(t + std::max(dq, min_dq) / qn, t1);
    const double Fn = RockFunction(index, o + te * d);
    if (Fn <= 0) {  // crossed within a minimum step: bisection
      double lo = t, hi = te;
      for (int k = 0; k < 40 && hi - lo > 1e-7; ++k) {
        const double mid = 0.5 * (lo + hi);
        (RockFunction(index, o + mid * d) > 0 ? lo : hi) = mid;
      }
      *t_hit = hi;
      return true;
    }
    t = te;
    F = Fn;
    if (t >= t1) return false;
  }
  return false;
}

bool SceneObjects::IntersectLand(const Item& it, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                                 double* t_hit) const {
  const SceneObject& x = it.o;
  const double zmax = x.height_max + x.roughness, zf = z_floor_;
  double lo = 1e-9, hi = std::min(t_max, 1e6);
  // Heights zf <= z <= zmax.
  if (std::fabs(d.z()) < 1e-15) {
    if (o.z() < zf || o.z() > zmax) return false;
  } else {
    double ta = (zf - o.z()) / d.z(), tb = (zmax - o.z()) / d.z();
    if (ta > tb) std::swap(ta, tb);
    lo = std::max(lo, ta), hi = std::min(hi, tb);
  }
  // The land can only reach the ray where slope s + roughness >= z: k t >= m.
  const double s0 = (o.x() - x.shore_point[0]) * it.rise.x() + (o.y() - x.shore_point[1]) * it.rise.y();
  const double ds = d.x() * it.rise.x() + d.y() * it.rise.y();
  const double k = x.slope * ds - d.z(), m = o.z() - x.roughness - x.slope * s0;
  if (std::fabs(k) < 1e-15) {
    if (m > 0) return false;
  } else if (k > 0) {
    lo = std::max(lo, m / k);
  } else {
    hi = std::min(hi, m / k);
  }
  if (lo >= hi) return false;
  const int index = int(&it - items_.data());
  auto gap = [&](double t) { return o.z() + t * d.z() - LandHeight(index, o.x() + t * d.x(), o.y() + t * d.y()); };
  // The gap z_ray - h closes at most at rate L |d_xy| - d_z.
  const double rate = it.lipschitz * std::hypot(d.x(), d.y()) - d.z();
  double t = lo, g = gap(t);
  if (g <= 0) {
    *t_hit = t;
    return true;
  }
  if (rate <= 0) return false;
  for (int iter = 0; iter < 20000; ++iter) {
    // (Steps of at least 2 mm + 3e-4 t, below a pixel's footprint, with bisection.)
    const double te = std::min(t + std::max(g / rate, 2e-3 + 3e-4 * t), hi);
    const double ge = gap(te);
    if (ge <= 0) {
      double a = t, b = te;
      for (int n = 0; n < 50 && b - a > 1e-6; ++n) {
        const double mid = 0.5 * (a + b);
        (gap(mid) > 0 ? a : b) = mid;
      }
      *t_hit = b;
      return true;
    }
    if (te >= hi) return false;
    t = te;
    g = ge;
  }
  return false;
}

bool SceneObjects::Intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max, ObjectHit* hit) const {
  double best = t_max;
  int best_index = -1;
  for (size_t i = 0; i < items_.size(); ++i) {
    const Item& it = items_[i];
    double t = 0;
    bool found = false;
    if (it.o.type == "box") {
      // The bounding sphere first: most rays pass far from most boxes.
      const Eigen::Vector3d oc = it.centre - o;
      const double b = oc.dot(d), r = it.bound_radius;
      if (b + r < 0 || b - r > best || oc.squaredNorm() - b * b > r * r) continue;
      double tn = 0, tf = 0;
      found = IntersectBoxCS(it.centre, it.size, it.cos_yaw, it.sin_yaw, o, d, &tn, &tf) && tn > 1e-9 && tn < best;
      t = tn;
    } else if (it.o.type == "rock") {
      found = IntersectRock(it, o, d, best, &t);
    } else {
      found = IntersectLand(it, o, d, best, &t);
    }
    if (found && t < best && o.z() + t * d.z() >= z_floor_) {
      best = t;
      best_index = int(i);
    }
  }
  if (best_index < 0) return false;
  hit->t = best;
  hit->index = best_index;
  return true;
}

Eigen::Vector3d SceneObjects::Normal(int index, const Eigen::Vector3d& p) const {
  const Item& it = items_[index];
  if (it.o.type == "box") {
    const Eigen::Matrix3d R = Yaw(it.o.yaw);
    const Eigen::Vector3d q = R.transpose() * (p - it.centre);
    int axis = 0;
    double best = -1;
    for (int i = 0; i < 3; ++i) {
      const double f = std::fabs(q[i]) / (0.5 * it.size[i]);
      if (f > best) best = f, axis = i;
    }
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    n[axis] = q[axis] >= 0 ? 1 : -1;
    return R * n;
  }
  if (it.o.type == "rock") {
    // Central differences in the unit frame; the sea-frame gradient is A^T grad_q F.
    const Eigen::Matrix3d sea_from_object = it.object_from_sea.inverse();
    const double h = 1e-4;
    Eigen::Vector3d g;
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector3d e = sea_from_object.col(i) * h;
      g[i] = (RockFunction(index, p + e) - RockFunction(index, p - e)) / (2 * h);
    }
    return (it.object_from_sea.transpose() * g).normalized();
  }
  const double h = 0.02;
  const double hx = (LandHeight(index, p.x() + h, p.y()) - LandHeight(index, p.x() - h, p.y())) / (2 * h);
  const double hy = (LandHeight(index, p.x(), p.y() + h) - LandHeight(index, p.x(), p.y() - h)) / (2 * h);
  return Eigen::Vector3d(-hx, -hy, 1).normalized();
}

double SceneObjects::Texture(int index, const Eigen::Vector3d& p, double footprint) const {
  const uint64_t seed = items_[index].o.seed * 0x2545F4914F6CDD1Dull + 17;
  double fbm = 0;
  for (int k = 0; k < 5; ++k) {
    const double fade = Smoothstep(1.5, 3.0, kTexCell[k] / std::max(footprint, 1e-9));
    const double n = fade > 0 ? ValueNoise3(p / kTexCell[k] + Eigen::Vector3d(0.37 * k, 0.71 * k, 0.13 * k), seed + k)
                              : 0.5;
    fbm += kTexWeight[k] * (fade * n + (1 - fade) * 0.5);
  }
  return std::clamp(1 + 1.8 * (fbm - 0.5), 0.4, 1.6);
}

}  // namespace whvs
