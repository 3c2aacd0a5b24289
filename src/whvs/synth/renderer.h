// Physically based stereo renderer of the synthetic sea.
//
// Every pixel's ray (through the distorted lens, exactly as Camera::PixelToRay) is cast onto
// the moving height field eta(X, Y, t) of SeaSurface: a conservative march on the coarse
// cascade brackets the first crossing of the full surface, then safeguarded Newton on the
// full surface finds it to < 1e-6 m along the ray (so crests hide the troughs behind them).
// Radiance at the hit point, with n the surface normal from the exact slopes and r the
// reflected view ray:
//   L = F(theta) * L_sky(r) + (1 - F(theta)) * L_water  (+ F * sun disk, + foam)
// F: unpolarized Fresnel reflectance of water (n = 1.34); L_sky: horizon-to-zenith gradient,
// a sun halo, and procedural clouds on a layer at cloud_height (a tiled fBm texture);
// sun glint: the finite sun disk seen in reflection (soft-edged); foam (optional): whitecaps
// on the highest crests, a texture advected with the peak phase speed. Both cameras see the
// same scene from their own positions, so reflections are view dependent, as at sea.
// Sensor: auto exposure on the first frame, vignetting (cos^4 blend), shot noise (Poisson,
// as Gaussian), gamma encoding, read noise, rounding to 8 bits, clipping (saturation).
// Optional variations (scene.light.sky, turbidity, spray_density; scene.sensor defocus,
// motion blur, cam1 gain and gamma, 10-16 bits, Bayer and JPEG round trips): the sky model
// and turbidity in the radiance, the image-space effects from sensor_effects.h in the order
// radiance + spray -> blur -> vignetting -> exposure -> noise, gamma, quantization -> Bayer
// -> JPEG. All off by default, where the images are those of the model above.
//
// Solid objects (scene.objects; geometry in objects.h): each ray's first hit is the nearest of
// the sea's and every object's; objects occlude the sea and the sky. They are static, so each
// camera's object hits are traced once and reused for every frame, and a pixel whose object
// lies above the highest crest skips the sea. An object is a textured diffuse surface:
//   L = albedo * texture(p) * (A (1 + n_z) / 2 + S max(0, n . sun))
// with A = 0.75 (clear sky), 2 (overcast) or 1 (uniform) and S = 1.5 under the clear sky with
// the sun above the horizon (else 0); texture(p) is fixed to the surface point, so both
// cameras see the same pattern. Not rendered: reflections of objects in the sea, their
// shadows on the sea or on each other, light between them. Without objects none of this
// runs and the images are those of the sea alone.
// Far field: where a ray meets the mean sea level at a grazing angle (|d_z| < 0.03, beyond
// ~33 camera heights) the waves are far below a pixel; the sea there is the plane Z = 0, and
// its disparity ground truth is invalid (NaN) although the pixel sees the sea. There and
// wherever rays meet the sea at |d_z| < 0.08, a pixel's radiance is the mean of the model
// above over 8 points spread along its footprint (t / (f |d_z|) long), weighted by the area
// their facets show the camera.
#pragma once

#include <cmath>
#include <opencv2/core.hpp>
#include <vector>

#include "whvs/camera/rectification.h"
#include "whvs/synth/objects.h"
#include "whvs/synth/scene.h"
#include "whvs/synth/sea_surface.h"

namespace whvs {

// Result of casting one ray on the surface.
struct RayHit {
  bool hit = false;
  double t = 0;               // distance along the (unit) ray, m
  Eigen::Vector3d point;      // sea frame, m
  SurfaceSample sample;       // eta and slopes at the hit
  double eta_coarse = 0;      // coarse-cascade elevation at the hit (foam)
  bool filtered = false;      // sample slopes already footprint-filtered (see Shade)
  int object = -1;            // >= 0: the first hit is this object (scene.objects), not the sea
  bool far = false;           // the sea in the far field: the plane Z = 0 (see above)
};

// The turbidity patches: smooth value noise in [0, 1] of the sea-frame point (x, y) in m
// (features of ~10 m, two octaves), fixed to the water, from the light seed.
double TurbidityPatch(double x, double y, uint64_t seed);

class StereoRenderer {
 public:
  // sea == nullptr renders the flat sea Z = 0 (scene.flat_sea).
  StereoRenderer(const Scene& scene, const SceneGeometry& geometry, const Rectification& rectification);

  // Casts a ray (origin and unit direction in the sea frame) on the surface at its current
  // time (sea may be null: flat sea).
  RayHit Cast(const SeaSurface* sea, const Eigen::Vector3d& origin, const Eigen::Vector3d& direction) const;
  // The first hit of the ray on the sea or an object (hit.object says which).
  RayHit CastFirst(const SeaSurface* sea, const Eigen::Vector3d& origin, const Eigen::Vector3d& direction) const;

  // Renders the raw (distorted) image of camera `cam` (0 or 1), CV_8UC1 (CV_16UC1 with
  // scene.sensor.bits > 8). frame_index seeds the sensor noise and the spray drops. The first call fixes the exposure when auto exposure is on.
  cv::Mat Render(const SeaSurface* sea, int cam, long frame_index, double time);

  // Ground truth for the rectified left image (cam0): disparity in pixels (CV_32FC1, NaN where
  // invalid) and the validity mask (CV_8UC1, 255 valid): the pixel maps into the raw cam0
  // image, its ray's first hit is the sea (not an object, not the far field), and that sea
  // point is visible from cam1 inside cam1's image (neither the sea nor an object hides it).
  // Uses cam1's hit distances from Render(sea, 1, ...) at the same time when available (else
  // traces them): a point is visible when cam1's ray to it ends there; ambiguous cases get an
  // exact cast from cam1.
  void GroundTruthDisparity(const SeaSurface* sea, cv::Mat* disparity, cv::Mat* valid);

  double exposure() const { return exposure_; }

  // Sky radiance in the direction r (sea frame; horizon = 1) of the scene's sky model.
  double SkyRadiance(const Eigen::Vector3d& r) const;

  // The radiance of the sea at hit (Cast's result, not an object) seen along view_dir at
  // `time` (foam advection), its slopes filtered to a pixel of pixel_angle rad (0: unfiltered).
  double ShadeAt(const SeaSurface* sea, const RayHit& hit, const Eigen::Vector3d& view_dir, double time,
                 double pixel_angle) const;
  // The most pixels ShadeLanes shades together.
  static constexpr int kShadeLanes = 4;
  // ShadeAt of 1 to kShadeLanes sea hits at once (out[k] for hits[k], view_dirs[k]), each
  // value the same as ShadeAt's: the pixels' computations are interleaved step by step, so
  // that their long chains (square roots, divisions, libm calls, texture loads) overlap.
  // Throws whvs::Error for another lane count.
  void ShadeLanes(const SeaSurface* sea, const RayHit* const* hits, const Eigen::Vector3d* const* view_dirs,
                  int lanes, double time, double pixel_angle, double* out) const;

  // Counters of the last traced image: pixels refined from the lattice by Newton, and
  // pixels that needed the full robust cast (lattice points, discontinuities, grazing).
  struct TraceStats {
    long refined = 0, robust = 0;
  };
  TraceStats last_trace_stats() const { return stats_; }
  // Hit distances (m along each pixel's ray, NaN = sky) of the last Render of camera `cam`.
  const std::vector<float>& last_distances(int cam) const { return tmap_[cam]; }
  // Where the first hit of each raw pixel of camera `cam` is the sea (CV_8UC1: 255) rather than
  // an object or the sky (0), from the last Render of that camera (or the ground truth's trace
  // of cam1).
  cv::Mat last_sea_mask(int cam) const;
  const SceneObjects& objects() const { return objects_; }

 private:
  // Traces a W x H grid of rays from `origin` (ray(u, v) -> unit direction, sea frame): the
  // robust Cast on a lattice every kLattice pixels, and elsewhere Newton on the full surface
  // from the bilinear interpolation of the lattice distances, accepted only where the four
  // lattice neighbours all hit with comfortable incidence and agree within kSmoothJump
  // (no depth discontinuity between them) and Newton converges inside their range; every
  // other pixel gets the robust Cast. Newton stops when |z_ray - eta| < tolerance (m), after
  // one more step. pixel_angle > 0 (rendering) evaluates footprint-filtered slopes. on_pixel(u, v, hit, direction) is called once per pixel
  // (from several threads); tmap receives the hit distance (NaN for no hit).
  // The per-pixel part of TraceGrid: guess(u, v, &t, &tmin, &tmax) proposes a starting
  // distance and the range of its neighbours (false: no safe guess, use the robust Cast).
  // With `objects` (the object hits of these rays), a pixel's hit is the nearer of the sea's
  // and the object's; sea_map (optional) receives 1 where the first hit is the sea.
  struct ObjectView;
  template <class RayFn, class GuessFn, class PixelFn>
  void TraceWithGuess(const SeaSurface* sea, const Eigen::Vector3d& origin, int W, int H, const RayFn& ray,
                      const GuessFn& guess, const PixelFn& on_pixel, std::vector<float>* tmap, double tolerance,
                      double pixel_angle, const ObjectView* objects, std::vector<uint8_t>* sea_map);
  template <class RayFn, class PixelFn>
  void TraceGrid(const SeaSurface* sea, const Eigen::Vector3d& origin, int W, int H, const RayFn& ray,
                 const PixelFn& on_pixel, std::vector<float>* tmap, double tolerance, double pixel_angle,
                 const ObjectView* objects, std::vector<uint8_t>* sea_map);
  // The object hits of a W x H grid of rays from `origin` (static: traced once per view), with
  // their radiance when pixel_angle > 0.
  struct ObjectView {
    bool ready = false;
    std::vector<float> t;       // hit distance, m (+inf: none)
    std::vector<int32_t> index; // the object hit (-1: none)
    std::vector<float> radiance;
  };
  template <class RayFn>
  const ObjectView* TraceObjects(int view, const Eigen::Vector3d& origin, int W, int H, const RayFn& ray,
                                 double pixel_angle);
  // Radiance of the object hit h of the ray o + t d (see the model above).
  double ShadeObject(const ObjectHit& h, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double pixel_angle) const;
  // Footprint filter weights of the cascades' slopes for a hit at distance t (see Shade).
  void FootprintWeights(double t, const Eigen::Vector3d& view_dir, double pixel_angle, float* w) const;
  // Spray drops, defocus and motion blur of camera `cam`'s linear radiance, then vignetting.
  void ApplyOptics(cv::Mat* radiance, int cam, long frame_index) const;
  // pixel_angle: angular size of a pixel (rad), for the footprint filter of the short waves.
  double Shade(const SeaSurface* sea, const RayHit& hit, const Eigen::Vector3d& view_dir, double time,
               double pixel_angle) const;
  // Whether Shade is ShadeAt at the hit itself for this view (not a grazing footprint; Shade
  // averages ShadeAt over those).
  bool ShadedAtOnePoint(const SeaSurface* sea, const Eigen::Vector3d& view_dir, double pixel_angle) const;
  // SkyRadiance of 1 to kShadeLanes directions at once (same values).
  void SkyRadianceLanes(const Eigen::Vector3d* r, int lanes, double* out) const;
  float CloudTexture(double x, double y) const;  // fBm in [0, 1], periodic, bilinear

  Scene scene_;
  SceneGeometry geometry_;
  Rectification rect_;
  Eigen::Vector3d sun_;                       // unit vector towards the sun (sea frame)
  double glint_cos_outer_ = 1, glint_cos_inner_ = 1;  // cos(1.3 r_sun), cos(0.7 r_sun): the disk's soft edge
  enum class SkyModel { kClear, kOvercast, kUniform };
  SkyModel sky_ = SkyModel::kClear;           // scene.light.sky
  std::vector<float> rays_[2];                // per-pixel unit ray directions (sea frame), xyz
  std::vector<float> vignette_[2];            // per-pixel vignetting factor
  std::vector<double> fine_kc_;               // per cascade: geometric-mean band wavenumber
  std::vector<float> clouds_;                 // cloud texture, kCloudN x kCloudN
  std::vector<float> radiance_;               // radiance buffer reused across frames
  std::vector<float> tmap_[2];                // hit distances of the last render of each camera
  std::vector<float> tmap_gt_;                // hit distances of the ground-truth trace
  std::vector<uint8_t> seamap_[2];            // 1 where the last trace of each camera hit the sea first
  SceneObjects objects_;                      // scene.objects
  ObjectView object_views_[3];                // object hits of cam0, cam1 and the rectified cam0 rays
  double object_ambient_ = 0, object_sun_ = 0;  // A and S of the object shading
  double tmap_time_[2] = {NAN, NAN};          // sea time of those maps
  TraceStats stats_;
  double exposure_ = -1;                      // < 0: not set yet
  double foam_threshold_ = 0;                 // eta level above which foam forms, m
  double foam_speed_x_ = 0, foam_speed_y_ = 0;  // advection of the foam texture, m/s
};

}  // namespace whvs
