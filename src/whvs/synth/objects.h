// Geometry and texture of the solid objects of a synthetic scene (Scene::objects, scene.h):
// ray intersection, surface normals and the surface texture, all in the sea frame (m).
//   box:  exact slab intersection of the ray with the box turned by its yaw about Z.
//   rock: the ellipsoid of semi-axes radii with a radial displacement,
//         |q| = 1 + roughness (2 n(q / |q|) - 1), q the point in the ellipsoid's unit frame and
//         n a smooth 3D value noise in [0, 1] of low frequency (a solid blob, not a cloud);
//         sphere tracing with a Lipschitz bound of that implicit function inside the
//         bounding ellipsoid (1 + roughness), so no crossing is stepped over.
//   land: the height field h(x, y) of scene.h; a march with steps bounded by the height's
//         Lipschitz constant inside the slab where it can rise above the sea, then bisection.
// Rays outside an object's bounding volume cost one bound test. Nothing below z_floor (the
// sea covers it) is reported.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "whvs/synth/scene.h"

namespace whvs {

// Distances along the ray o + t d where it enters and leaves the box (centre, full edge
// lengths `size` along its own axes, turned by `yaw` rad about Z); false when it misses or
// the box lies behind the origin. t_near < 0 when the origin is inside.
bool IntersectBox(const Eigen::Vector3d& centre, const Eigen::Vector3d& size, double yaw, const Eigen::Vector3d& o,
                  const Eigen::Vector3d& d, double* t_near, double* t_far);

struct ObjectHit {
  double t = 0;    // distance along the unit ray, m
  int index = -1;  // the object (in Scene::objects)
};

class SceneObjects {
 public:
  SceneObjects() = default;
  // z_floor: the height below which the sea hides everything (below its lowest trough), m.
  SceneObjects(const std::vector<SceneObject>& objects, double z_floor);

  bool empty() const { return items_.empty(); }
  size_t size() const { return items_.size(); }
  const SceneObject& object(int index) const { return items_[index].o; }

  // The nearest hit of the ray o + t d (d unit) with 0 < t < t_max; false when none.
  bool Intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max, ObjectHit* hit) const;

  // Outward unit normal of object `index` at (or very near) its surface point p.
  Eigen::Vector3d Normal(int index, const Eigen::Vector3d& p) const;

  // Surface texture of object `index` at p, in [0.4, 1.6] (mean about 1): a 3D value-noise
  // fBm fixed to the point (features of 4 cm to 1.5 m). Octaves finer than about twice
  // `footprint` (the pixel's size on the surface, m) fade to their mean (no aliasing).
  double Texture(int index, const Eigen::Vector3d& p, double footprint) const;

  // Rock: the implicit function (< 0 inside, 0 on the surface) in the unit frame; land: the height.
  double RockFunction(int index, const Eigen::Vector3d& p) const;
  double LandHeight(int index, double x, double y) const;

 private:
  struct Item {
    SceneObject o;
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    Eigen::Vector3d size = Eigen::Vector3d::Ones();  // box
    double cos_yaw = 1, sin_yaw = 0, bound_radius = 0;  // box: its yaw, its bounding sphere
    Eigen::Matrix3d object_from_sea = Eigen::Matrix3d::Identity();  // rock: rotation then 1 / radii
    double lipschitz = 1;  // rock: of the implicit function in the unit frame; land: of h(x, y)
    Eigen::Vector2d rise = Eigen::Vector2d::UnitX();  // land: unit direction of the rise
    double cell_scale = 1;  // land: its noise cells are scaled by max(1, roughness / 1 m)
  };
  bool IntersectRock(const Item& it, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                     double* t) const;
  bool IntersectLand(const Item& it, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                     double* t) const;

  std::vector<Item> items_;
  double z_floor_ = -1;
};

}  // namespace whvs
