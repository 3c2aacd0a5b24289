#include "whvs/synth/renderer.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "whvs/core/error.h"
#include "whvs/synth/sensor_effects.h"

namespace whvs {
namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr int kCloudN = 512;       // cloud texture size (periodic; 1 MB stays in cache)
constexpr double kWaterIndex = 1.34;
// Angular spacing of the robust-cast lattice of TraceGrid (6 px of the default 2460 px lens;
// measured fastest among 4, 6, 8, 12 px on the default A1 scene).
constexpr double kLatticeAngle = 6.0 / 2460.0;
// Rays that meet the sea more grazing than this (|d_z|) see the far-field sea (renderer.h).
constexpr double kFarIncidence = 0.03;
// Rays that meet the sea more grazing than this are shaded from several points of their
// footprint (Shade).
constexpr double kGrazingShade = 0.08;

inline double Smoothstep(double a, double b, double x) {
  const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// Unpolarized Fresnel reflectance of the air-water interface for incidence cosine c.
inline double Fresnel(double c) {
  c = std::clamp(c, 1e-6, 1.0);
  const double s2 = 1 - c * c;
  const double ct = std::sqrt(std::max(0.0, 1 - s2 / (kWaterIndex * kWaterIndex)));
  const double rs = (c - kWaterIndex * ct) / (c + kWaterIndex * ct);
  const double rp = (kWaterIndex * c - ct) / (kWaterIndex * c + ct);
  return 0.5 * (rs * rs + rp * rp);
}

using synth_random::SplitMix;
using synth_random::Uniform01;

// Periodic fBm value noise on a kCloudN^2 grid, normalized to [0, 1].
std::vector<float> MakeCloudTexture(uint64_t seed) {
  std::vector<float> tex(kCloudN * kCloudN, 0.f);
  double amp = 1.0, total = 0;
  for (int octave = 0; octave < 6; ++octave) {
    const int cells = 8 << octave;  // lattice cells per period
    const int step = kCloudN / cells;
    std::vector<float> lattice(cells * cells);
    for (int i = 0; i < cells * cells; ++i)
      lattice[i] = static_cast<float>(Uniform01(SplitMix(seed * 1315423911ull + octave * 2654435761ull + i)));
    for (int y = 0; y < kCloudN; ++y) {
      const int iy = y / step;
      double fy = double(y % step) / step;
      fy = fy * fy * (3 - 2 * fy);
      for (int x = 0; x < kCloudN; ++x) {
        const int ix = x / step;
        double fx = double(x % step) / step;
        fx = fx * fx * (3 - 2 * fx);
        const float a = lattice[iy * cells + ix], b = lattice[iy * cells + (ix + 1) % cells];
        const float c = lattice[((iy + 1) % cells) * cells + ix], d = lattice[((iy + 1) % cells) * cells + (ix + 1) % cells];
        tex[y * kCloudN + x] += amp * ((a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy);
      }
    }
    total += amp;
    amp *= 0.5;
  }
  float lo = 1e9f, hi = -1e9f;
  for (float v : tex) lo = std::min(lo, v), hi = std::max(hi, v);
  for (float& v : tex) v = (v - lo) / (hi - lo);
  (void)total;
  return tex;
}

// Inverse standard normal CDF (Acklam's rational approximation; |error| < 1e-8).
double NormalQuantile(double p) {
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
                             1.383577518672690e+02, -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                             6.680131188771972e+01, -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                             3.754408661907416e+00};
  if (p < 0.02425) {
    const double q = std::sqrt(-2 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  if (p > 1 - 0.02425) return -NormalQuantile(1 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

// Smooth value noise in [0, 1] on a lattice of `cell` m (smoothstep interpolation).
double ValueNoise(double x, double y, double cell, uint64_t seed) {
  const double gx = x / cell, gy = y / cell;
  const double fx = std::floor(gx), fy = std::floor(gy);
  const int64_t ix = int64_t(fx), iy = int64_t(fy);
  double ax = gx - fx, ay = gy - fy;
  ax = ax * ax * (3 - 2 * ax);
  ay = ay * ay * (3 - 2 * ay);
  auto at = [&](int64_t i, int64_t j) {
    return Uniform01(SplitMix(seed ^ (uint64_t(i) * 0x9E3779B97F4A7C15ull) ^ (uint64_t(j) * 0xC2B2AE3D27D4EB4Full)));
  };
  return (at(ix, iy) * (1 - ax) + at(ix + 1, iy) * ax) * (1 - ay) + (at(ix, iy + 1) * (1 - ax) + at(ix + 1, iy + 1) * ax) * ay;
}

// Sea hits of one thread's row waiting to be shaded together (StereoRenderer::ShadeLanes).
struct ShadeQueue {
  int n = 0;
  size_t index[StereoRenderer::kShadeLanes];
  RayHit hit[StereoRenderer::kShadeLanes];
  Eigen::Vector3d dir[StereoRenderer::kShadeLanes];
};

// The flat sea Z = 0 through the same interface as SeaSurface (sea == nullptr).
struct Surface {
  const SeaSurface* sea;
  SurfaceSample Full(double x, double y) const { return sea ? sea->Evaluate(x, y) : SurfaceSample{}; }
  double Coarse(double x, double y) const { return sea ? sea->HeightCoarse(x, y) : 0.0; }
  double Height(double x, double y) const { return sea ? sea->Height(x, y) : 0.0; }
  double Bound() const { return sea ? sea->MaxAbsHeight() : 0.0; }
  double FineBound() const { return sea ? sea->FineHeightBound() : 0.0; }
};

}  // namespace

StereoRenderer::StereoRenderer(const Scene& scene, const SceneGeometry& geometry,
                               const Rectification& rectification)
    : scene_(scene), geometry_(geometry), rect_(rectification) {
  const auto& l = scene_.light;
  const double el = l.sun_elevation_deg * kDeg, az = l.sun_azimuth_deg * kDeg;
  sun_ = Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  glint_cos_outer_ = std::cos(1.3 * l.sun_radius_deg * kDeg);
  glint_cos_inner_ = std::cos(0.7 * l.sun_radius_deg * kDeg);
  clouds_ = MakeCloudTexture(l.seed);
  sky_ = l.sky == "overcast" ? SkyModel::kOvercast : l.sky == "uniform" ? SkyModel::kUniform : SkyModel::kClear;
  if (!scene_.sensor.auto_exposure) exposure_ = scene_.sensor.exposure;
  // Geometric-mean wavenumber of each cascade band (for the footprint filter in Shade).
  for (const auto& c : scene_.sea.EffectiveCascades())
    fine_kc_.push_back(std::sqrt(std::max(c.k_min, 1e-3) * std::min(c.k_max, scene_.sea.k_cutoff)));

  // Per-pixel rays in the sea frame and vignetting, for both cameras (fixed rig).
  for (int cam = 0; cam < 2; ++cam) {
    const Camera& c = cam == 0 ? geometry_.rig.cam0 : geometry_.rig.cam1;
    const Eigen::Matrix3d sea_from_cam = (cam == 0 ? geometry_.cam0_from_sea : geometry_.cam1_from_sea).R.transpose();
    rays_[cam].resize(size_t(3) * c.width * c.height);
    vignette_[cam].resize(size_t(c.width) * c.height);
    const double f = c.K(0, 0);
#pragma omp parallel for schedule(static)
    for (int v = 0; v < c.height; ++v) {
      for (int u = 0; u < c.width; ++u) {
        const Eigen::Vector3d ray_cam = c.PixelToRay(Eigen::Vector2d(u, v));
        const Eigen::Vector3d d = sea_from_cam * ray_cam;
        const size_t i = size_t(v) * c.width + u;
        rays_[cam][3 * i] = float(d.x());
        rays_[cam][3 * i + 1] = float(d.y());
        rays_[cam][3 * i + 2] = float(d.z());
        const double du = (u - c.K(0, 2)) / f, dv = (v - c.K(1, 2)) / f;
        const double cos2 = 1.0 / (1.0 + du * du + dv * dv);
        vignette_[cam][i] = float(1.0 - scene_.sensor.vignetting * (1.0 - cos2 * cos2));
      }
    }
  }

  // Foam: the fraction `foam_coverage` of the sea surface above a Gaussian quantile of eta.
  const double sigma = scene_.sea.spectrum.hs / 4.0;
  if (l.foam_coverage > 0) foam_threshold_ = sigma * NormalQuantile(1.0 - l.foam_coverage);
  const double kp = std::pow(2 * M_PI / scene_.sea.spectrum.tp, 2) / kGravity;
  const double cp = std::sqrt(kGravity / kp);
  foam_speed_x_ = cp * std::cos(scene_.sea.spectrum.mean_direction);
  foam_speed_y_ = cp * std::sin(scene_.sea.spectrum.mean_direction);

  // Objects: nothing below the lowest trough can be seen (the sea covers it).
  if (!scene_.objects.empty()) {
    objects_ = SceneObjects(scene_.objects, scene_.flat_sea ? -0.5 : -(3 * scene_.sea.spectrum.hs + 0.5));
    object_ambient_ = sky_ == SkyModel::kOvercast ? 2.0 : sky_ == SkyModel::kUniform ? 1.0 : 0.75;
    object_sun_ = sky_ == SkyModel::kClear && sun_.z() > 0 ? 1.5 : 0.0;
  }
}

cv::Mat StereoRenderer::last_sea_mask(int cam) const {
  const Camera& c = cam == 0 ? geometry_.rig.cam0 : geometry_.rig.cam1;
  cv::Mat mask(c.height, c.width, CV_8UC1, cv::Scalar(0));
  const std::vector<uint8_t>& m = seamap_[cam];
  if (m.size() != size_t(c.width) * c.height) return mask;
  for (int v = 0; v < c.height; ++v) {
    uint8_t* row = mask.ptr<uint8_t>(v);
    for (int u = 0; u < c.width; ++u) row[u] = m[size_t(v) * c.width + u] ? 255 : 0;
  }
  return mask;
}

double StereoRenderer::ShadeObject(const ObjectHit& h, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                   double pixel_angle) const {
  const Eigen::Vector3d p = o + h.t * d;
  Eigen::Vector3d n = objects_.Normal(h.index, p);
  if (n.dot(d) > 0) n = -n;  // seen from inside (numerics at edges): the face towards the camera
  const double footprint = h.t * pixel_angle / std::max(0.2, -n.dot(d));
  const double tex = objects_.Texture(h.index, p, footprint);
  return objects_.object(h.index).albedo * tex *
         (object_ambient_ * 0.5 * (1 + n.z()) + object_sun_ * std::max(0.0, n.dot(sun_)));
}

template <class RayFn>
const StereoRenderer::ObjectView* StereoRenderer::TraceObjects(int view, const Eigen::Vector3d& o, int W, int H,
                                                               const RayFn& ray, double pixel_angle) {
  if (objects_.empty()) return nullptr;
  ObjectView& ov = object_views_[view];
  if (ov.ready && ov.t.size() == size_t(W) * H) return &ov;
  ov.t.assign(size_t(W) * H, std::numeric_limits<float>::infinity());
  ov.index.assign(size_t(W) * H, -1);
  ov.radiance.assign(pixel_angle > 0 ? size_t(W) * H : 0, 0.f);
#pragma omp parallel for schedule(dynamic, 4)
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const Eigen::Vector3d d = ray(u, v);
      ObjectHit h;
      if (!objects_.Intersect(o, d, std::numeric_limits<double>::infinity(), &h)) continue;
      const size_t i = size_t(v) * W + u;
      ov.t[i] = float(h.t);
      ov.index[i] = h.index;
      if (pixel_angle > 0) ov.radiance[i] = float(ShadeObject(h, o, d, pixel_angle));
    }
  ov.ready = true;
  return &ov;
}

float StereoRenderer::CloudTexture(double x, double y) const {
  const double fx = std::floor(x), fy = std::floor(y);
  const double ax = x - fx, ay = y - fy;
  const int ix = static_cast<long>(fx) & (kCloudN - 1), iy = static_cast<long>(fy) & (kCloudN - 1);
  const int jx = (ix + 1) & (kCloudN - 1), jy = (iy + 1) & (kCloudN - 1);
  const float* t = clouds_.data();
  return float((t[iy * kCloudN + ix] * (1 - ax) + t[iy * kCloudN + jx] * ax) * (1 - ay) +
               (t[jy * kCloudN + ix] * (1 - ax) + t[jy * kCloudN + jx] * ax) * ay);
}

double TurbidityPatch(double x, double y, uint64_t seed) {
  // Two octaves (10 m and 5 m cells), normalized back to [0, 1].
  const uint64_t key = SplitMix(seed ^ 0x7475726269646974ull);
  return (ValueNoise(x, y, 10.0, key) + 0.5 * ValueNoise(x, y, 5.0, key + 1)) / 1.5;
}

double StereoRenderer::SkyRadiance(const Eigen::Vector3d& r) const {
  double L;
  SkyRadianceLanes(&r, 1, &L);
  return L;
}

void StereoRenderer::SkyRadianceLanes(const Eigen::Vector3d* r, int lanes, double* L) const {
  const auto& l = scene_.light;
  double rz[kShadeLanes];
  for (int k = 0; k < lanes; ++k) rz[k] = std::max(r[k].z(), 0.0);
  if (sky_ == SkyModel::kUniform) {
    for (int k = 0; k < lanes; ++k) L[k] = 1.0;
    return;
  }
  if (sky_ == SkyModel::kOvercast) {
    for (int k = 0; k < lanes; ++k) L[k] = 1.0 + 2.0 * std::min(rz[k] / std::max(r[k].norm(), 1e-12), 1.0);
    return;
  }
  double elev[kShadeLanes];
  for (int k = 0; k < lanes; ++k) elev[k] = std::asin(std::min(rz[k], 1.0));
  for (int k = 0; k < lanes; ++k) L[k] = l.sky_zenith + (1.0 - l.sky_zenith) * std::exp(-elev[k] / 0.3);
  // Aureole around the sun (beyond 1 - cos = 0.6 it is below 1e-17 and left out).
  for (int k = 0; k < lanes; ++k) {
    const double cos_sun = r[k].dot(sun_);
    if (cos_sun > 0.4) L[k] += 0.8 * std::exp(-(1.0 - cos_sun) / 0.015);
  }
  if (!(l.cloud_cover > 0)) return;
  // Both texture lookups of every lane first, so that their cache misses overlap.
  float n[kShadeLanes], tex[kShadeLanes];
  for (int k = 0; k < lanes; ++k) {
    if (!(rz[k] > 1e-3)) continue;
    const double s = l.cloud_height / std::max(rz[k], 0.02) / l.cloud_scale * (kCloudN / 8.0);
    n[k] = CloudTexture(r[k].x() * s, r[k].y() * s);
    tex[k] = CloudTexture(r[k].x() * s * 3.1 + 17.0, r[k].y() * s * 3.1 + 5.0);
  }
  const double edge = 1.0 - l.cloud_cover;
  for (int k = 0; k < lanes; ++k) {
    if (!(rz[k] > 1e-3)) continue;
    const double c = Smoothstep(edge - 0.08, edge + 0.08, double(n[k])) * Smoothstep(0.0, 0.06, rz[k]);
    const double shade = 0.75 + 0.5 * tex[k];
    L[k] = L[k] * (1 - c) + c * l.cloud_brightness * shade;
  }
}

RayHit StereoRenderer::Cast(const SeaSurface* sea, const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
  RayHit hit;
  if (d.z() >= -1e-9) return hit;  // above the horizon: sky
  const Surface s{sea};
  if (d.z() > -kFarIncidence) {  // the far field: the mean plane, shaded with the sea's slopes there
    hit.hit = hit.far = true;
    hit.t = o.z() / -d.z();
    hit.point = o + hit.t * d;
    hit.point.z() = 0;
    hit.sample = s.Full(hit.point.x(), hit.point.y());
    hit.eta_coarse = s.Coarse(hit.point.x(), hit.point.y());
    return hit;
  }
  const double bound = s.Bound() + 1e-4, fine = s.FineBound() + 1e-5;
  const double t_in = std::max(0.0, (o.z() - bound) / -d.z());
  const double t_out = (o.z() + bound) / -d.z();
  const double horiz = std::max(1e-6, std::hypot(d.x(), d.y()));
  auto gap_full = [&](double t, SurfaceSample* sample) {
    *sample = s.Full(o.x() + t * d.x(), o.y() + t * d.y());
    return o.z() + t * d.z() - sample->eta;
  };
  // 1. Conservative (Lipschitz) march on the coarse cascade. The full surface lies within
  // +-fine of it, and along the ray the coarse gap g = z_ray - eta_coarse shrinks at most at
  // rate |d_z| + S |d_xy| (S: max coarse slope), so stepping (g - fine) / that rate can never
  // jump over the first crossing of the full surface.
  const double slope = sea ? sea->MaxCoarseSlope() : 0.0;
  const double rate = -d.z() + slope * horiz;
  const double step_scale = std::max(horiz, -d.z());
  const double min_dt = 0.01 / step_scale;
  double a = t_in;
  while (a < t_out) {
    const double g = o.z() + a * d.z() - s.Coarse(o.x() + a * d.x(), o.y() + a * d.y());
    if (g <= 2 * fine) break;
    a += std::max((g - fine) / rate, min_dt);
  }
  if (a > t_out) a = t_out;
  // 2. Walk the full surface from a in short steps (4 cm horizontally, below half the
  // shortest wavelength that can occlude at these angles) to bracket the first crossing.
  auto gap_height = [&](double t) { return o.z() + t * d.z() - s.Height(o.x() + t * d.x(), o.y() + t * d.y()); };
  SurfaceSample sa;
  double fa = gap_height(a);
  while (fa <= 0 && a > t_in) {  // a margin case: step back until above the surface
    a = std::max(t_in, a - 0.04 / step_scale);
    fa = gap_height(a);
  }
  if (fa <= 0) {  // at the surface already
    gap_full(a, &sa);
    hit.hit = true;
    hit.t = a;
    hit.sample = sa;
  } else {
    const double dt2 = 0.04 / step_scale;
    double b = a, fb = fa;
    bool bracketed = false;
    // The walk needs only the sign of the gap: heights, no slopes.
    while (a < t_out + dt2) {
      b = a + dt2;
      if (sea) sea->Prefetch(o.x() + (b + dt2) * d.x(), o.y() + (b + dt2) * d.y());  // the next step's cells
      fb = gap_height(b);
      if (fb <= 0) {
        bracketed = true;
        break;
      }
      a = b;
      fa = fb;
    }
    if (!bracketed) return hit;
    // 3. Safeguarded Newton in [a, b]: f(a) > 0 >= f(b), f'(t) = d_z - grad(eta) . d_xy.
    double x = a - fa * (b - a) / (fb - fa);
    SurfaceSample sx;
    for (int it = 0; it < 30; ++it) {
      const double fx = gap_full(x, &sx);
      if (fx > 0) {
        a = x;
      } else {
        b = x;
      }
      if (std::fabs(fx) < 1e-7 || b - a < 1e-7) break;
      const double dfx = d.z() - (sx.eta_x * d.x() + sx.eta_y * d.y());
      double xn = (dfx < 0) ? x - fx / dfx : 0.5 * (a + b);
      if (!(xn > a && xn < b)) xn = 0.5 * (a + b);
      x = xn;
    }
    hit.hit = true;
    hit.t = x;
    hit.sample = sx;
  }
  hit.point = o + hit.t * d;
  hit.eta_coarse = s.Coarse(hit.point.x(), hit.point.y());
  return hit;
}

RayHit StereoRenderer::CastFirst(const SeaSurface* sea, const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
  RayHit hit = Cast(sea, o, d);
  ObjectHit oh;
  if (!objects_.empty() &&
      objects_.Intersect(o, d, hit.hit ? hit.t : std::numeric_limits<double>::infinity(), &oh)) {
    hit = RayHit();
    hit.hit = true;
    hit.t = oh.t;
    hit.point = o + oh.t * d;
    hit.object = oh.index;
  }
  return hit;
}

void StereoRenderer::FootprintWeights(double t, const Eigen::Vector3d& view_dir, double pixel_angle,
                                      float* w) const {
  const double F = t * pixel_angle / std::sqrt(std::max(0.05, -view_dir.z()));
  w[0] = 1.f;
  for (size_t c = 1; c < fine_kc_.size() && c < 8; ++c) w[c] = float(1.0 / (1.0 + std::pow(F * fine_kc_[c] / M_PI, 2)));
}

double StereoRenderer::Shade(const SeaSurface* sea, const RayHit& hit, const Eigen::Vector3d& view_dir,
                             double time, double pixel_angle) const {
  if (!ShadedAtOnePoint(sea, view_dir, pixel_angle)) {
    // Grazing views (never in the Table 1 presets, whose rays all meet the sea at |d_z| >
    // 0.1) and the far field: the pixel's footprint is t / (f |d_z|) long along the view. The
    // mean of kFarSamples points spread along it, each shaded with the slopes filtered to its
    // share of the footprint (share_angle makes FootprintWeights' footprint that share) and
    // weighted by its facet's area seen from the camera, max(0, n . v) / n_z, so that the
    // sub-pixel waves neither alias into sparkle nor show facets turned away from the camera.
    constexpr int kFarSamples = 8;
    const double dz = std::max(-view_dir.z(), 1e-3);
    const double along = hit.t * pixel_angle / dz;
    const double share_angle = pixel_angle * std::sqrt(std::max(0.05, dz)) / (dz * kFarSamples);
    const Eigen::Vector2d dir = Eigen::Vector2d(view_dir.x(), view_dir.y()).normalized();
    float fw[8];
    const bool filter = sea->CascadeCount() <= 8;
    if (filter) FootprintWeights(hit.t, view_dir, share_angle, fw);
    double sum = 0, plain = 0, weights = 0;
    for (int j = 0; j < kFarSamples; ++j) {
      RayHit h = hit;
      h.far = false;
      const double off = ((j + 0.5) / kFarSamples - 0.5) * along;
      h.point.x() += off * dir.x();
      h.point.y() += off * dir.y();
      h.sample = filter ? sea->EvaluateFiltered(h.point.x(), h.point.y(), fw) : sea->Evaluate(h.point.x(), h.point.y());
      h.filtered = filter;
      const Eigen::Vector3d n = Eigen::Vector3d(-h.sample.eta_x, -h.sample.eta_y, 1).normalized();
      const double w = std::max(0.0, -n.dot(view_dir)) / n.z();
      const double L = ShadeAt(sea, h, view_dir, time, share_angle);
      sum += w * L, plain += L, weights += w;
    }
    return weights > 0 ? sum / weights : plain / kFarSamples;
  }
  return ShadeAt(sea, hit, view_dir, time, pixel_angle);
}

double StereoRenderer::ShadeAt(const SeaSurface* sea, const RayHit& hit, const Eigen::Vector3d& view_dir,
                               double time, double pixel_angle) const {
  const RayHit* h = &hit;
  const Eigen::Vector3d* d = &view_dir;
  double L;
  ShadeLanes(sea, &h, &d, 1, time, pixel_angle, &L);
  return L;
}

bool StereoRenderer::ShadedAtOnePoint(const SeaSurface* sea, const Eigen::Vector3d& view_dir,
                                      double pixel_angle) const {
  return !(sea && pixel_angle > 0 && -view_dir.z() < kGrazingShade);
}

void StereoRenderer::ShadeLanes(const SeaSurface* sea, const RayHit* const* hits, const Eigen::Vector3d* const* view_dirs,
                                int lanes, double time, double pixel_angle, double* out) const {
  WHVS_CHECK(lanes >= 1 && lanes <= kShadeLanes, "StereoRenderer::ShadeLanes: 1 to ", kShadeLanes, " lanes, got ", lanes);
  const auto& l = scene_.light;
  // Pixel footprint filtering of the short waves: a pixel integrates over a patch of about
  // F = (t / f) / sqrt(cos incidence) metres, which averages out the slopes of waves much
  // shorter than F. The fine cascades' slopes are weighted by 1 / (1 + (F k_c / pi)^2), k_c
  // the geometric-mean wavenumber of each cascade's band (slope energy is flat in log k
  // there), instead of being point-sampled (which aliases into sparkle in the far field).
  // The geometry (hit point, ground truth) is not filtered.
  double sx[kShadeLanes], sy[kShadeLanes];
  for (int k = 0; k < lanes; ++k) {
    const RayHit& hit = *hits[k];
    sx[k] = hit.sample.eta_x, sy[k] = hit.sample.eta_y;
    if (sea && pixel_angle > 0 && !hit.filtered && sea->CascadeCount() <= 8) {
      float w[8];
      FootprintWeights(hit.t, *view_dirs[k], pixel_angle, w);
      for (int c = 1; c < sea->CascadeCount(); ++c) {
        if (w[c] > 0.98f) continue;
        const SurfaceSample fine = sea->EvaluateCascade(c, hit.point.x(), hit.point.y());
        sx[k] -= (1 - w[c]) * fine.eta_x;
        sy[k] -= (1 - w[c]) * fine.eta_y;
      }
    }
  }
  // Each step over all lanes before the next: the lanes' long chains (square roots,
  // divisions, libm calls, texture loads) overlap. Every lane computes exactly what one
  // pixel alone would.
  Eigen::Vector3d r[kShadeLanes];
  double F[kShadeLanes];
  for (int k = 0; k < lanes; ++k) {
    const Eigen::Vector3d v = -*view_dirs[k];  // towards the camera
    Eigen::Vector3d n(-sx[k], -sy[k], 1.0);
    n.normalize();
    double c = n.dot(v);
    if (c < 1e-3) c = 1e-3;  // grazing/back-facing facet (sub-pixel occlusion): treat as grazing
    r[k] = 2 * c * n - v;
    if (r[k].z() < 0) r[k].z() = -r[k].z();  // reflected ray into the water: second reflection off the surface
    F[k] = Fresnel(c);
  }
  double sky[kShadeLanes];
  SkyRadianceLanes(r, lanes, sky);
  for (int k = 0; k < lanes; ++k) {
    const RayHit& hit = *hits[k];
    // Turbid water: brighter and patchy, a function of the surface point (stereo-consistent).
    const double water = l.turbidity > 0 ? l.water_radiance *
                                               (1 + 2 * l.turbidity * (TurbidityPatch(hit.point.x(), hit.point.y(), l.seed) - 0.5)) *
                                               (1 + l.turbidity)
                                         : l.water_radiance;
    out[k] = F[k] * sky[k] + (1 - F[k]) * water;
  }
  // Sun glint: the sun disk (soft-edged) seen in the reflected direction (clear sky only).
  if (sky_ == SkyModel::kClear)
    for (int k = 0; k < lanes; ++k) {
      const double cs = r[k].normalized().dot(sun_);
      if (cs > glint_cos_outer_) out[k] += F[k] * l.sun_radiance * Smoothstep(glint_cos_outer_, glint_cos_inner_, cs);
    }
  if (!(l.foam_coverage > 0)) return;
  for (int k = 0; k < lanes; ++k) {
    const RayHit& hit = *hits[k];
    if (!(hit.eta_coarse > foam_threshold_)) continue;
    const double sigma = scene_.sea.spectrum.hs / 4.0;
    const double w = Smoothstep(foam_threshold_, foam_threshold_ + 0.5 * sigma, hit.eta_coarse);
    const double fx = (hit.point.x() - foam_speed_x_ * time) / 0.8 * 16.0;
    const double fy = (hit.point.y() - foam_speed_y_ * time) / 0.8 * 16.0;
    const double tex = Smoothstep(0.35, 0.65, CloudTexture(fx, fy));
    const double a = w * tex;
    out[k] = out[k] * (1 - a) + a * 1.1;
  }
}

namespace {
constexpr double kSmoothJump = 0.012;   // max relative spread of the 4 neighbour distances
constexpr double kMinIncidence = 0.05;  // min |f'| = |d_z - grad(eta) . d_xy| (about 3 degrees)

// A cell of TraceGrid's robust-cast lattice: whether its pixels may start from the bilinear
// guess of its four corners, and the range of hit distances a refined hit must fall in.
struct LatticeCell {
  bool ok = false;
  double tmin = 0, tmax = 0;
};

// The (LW - 1) x (LH - 1) cells of a lattice of hit distances lt, flat-sea distances lflat
// and usable corners lok (LW x LH, row-major): a cell is ok when its four corners are usable
// and their distances spread by at most kSmoothJump plus twice the flat sea's spread; its
// range is the corners' [min, max] widened by that allowance beyond kSmoothJump.
std::vector<LatticeCell> LatticeCells(const std::vector<float>& lt, const std::vector<float>& lflat,
                                      const std::vector<uint8_t>& lok, int LW, int LH) {
  std::vector<LatticeCell> cells(size_t(LW - 1) * (LH - 1));
  for (int j = 0; j + 1 < LH; ++j)
    for (int i = 0; i + 1 < LW; ++i) {
      const size_t q00 = size_t(j) * LW + i, q10 = q00 + 1, q01 = q00 + LW, q11 = q01 + 1;
      LatticeCell& cell = cells[size_t(j) * (LW - 1) + i];
      if (!(lok[q00] && lok[q10] && lok[q01] && lok[q11])) continue;
      const double t00 = lt[q00], t10 = lt[q10], t01 = lt[q01], t11 = lt[q11];
      const double tmin = std::min(std::min(t00, t10), std::min(t01, t11));
      const double tmax = std::max(std::max(t00, t10), std::max(t01, t11));
      const double f00 = lflat[q00], f10 = lflat[q10], f01 = lflat[q01], f11 = lflat[q11];
      const double flat_spread = (std::max(std::max(f00, f10), std::max(f01, f11)) -
                                  std::min(std::min(f00, f10), std::min(f01, f11))) /
                                 std::min(std::min(f00, f10), std::min(f01, f11));
      const double allowed = kSmoothJump + 2 * (std::isfinite(flat_spread) ? flat_spread : 0.0);
      if (tmax - tmin > allowed * tmin) continue;
      cell.ok = true;
      cell.tmin = tmin * (1 - allowed + kSmoothJump);
      cell.tmax = tmax * (1 + allowed - kSmoothJump);
    }
  return cells;
}
}  // namespace

template <class RayFn, class GuessFn, class PixelFn>
void StereoRenderer::TraceWithGuess(const SeaSurface* sea, const Eigen::Vector3d& o, int W, int H, const RayFn& ray,
                                    const GuessFn& guess, const PixelFn& on_pixel, std::vector<float>* tmap,
                                    double tolerance, double pixel_angle, const ObjectView* objects,
                                    std::vector<uint8_t>* sea_map) {
  const Surface surf{sea};
  const int ncasc = sea ? sea->CascadeCount() : 0;
  const bool need_coarse = scene_.light.foam_coverage > 0;  // eta_coarse only feeds the foam
  tmap->resize(size_t(W) * H);  // every pixel is written below
  if (sea_map) sea_map->resize(size_t(W) * H);
  const float* tobj = objects ? objects->t.data() : nullptr;
  const double crest = surf.Bound() + 1e-4;  // no sea above this height
  // The hit of an object at distance t (pixel i).
  auto object_hit = [&](size_t i, double t, const Eigen::Vector3d& d) {
    RayHit h;
    h.hit = true;
    h.t = t;
    h.point = o + t * d;
    h.object = objects->index[i];
    return h;
  };
  // A pixel's ray and guessed start (the far field takes the robust Cast, its plane, always).
  struct PixelStart {
    Eigen::Vector3d d;
    bool guessed = false;
    double t = 0, tmin = 0, tmax = 0;
  };
  auto start_of = [&](int u, int v) {
    PixelStart s;
    s.d = ray(u, v);
    s.guessed = s.d.z() < -kFarIncidence && guess(u, v, &s.t, &s.tmin, &s.tmax);
    return s;
  };
  long refined = 0, robust = 0;
#pragma omp parallel for schedule(dynamic, 8) reduction(+ : refined, robust)
  for (int v = 0; v < H; ++v) {
    // Row coherence: the exact hit of the previous pixel plus the change of the guess
    // between the two pixels is a much closer start than the guess alone (one Newton
    // evaluation instead of two for most pixels).
    double prev_t = NAN, prev_guess = NAN;
    // Each pixel's guess is made one pixel ahead, so that the cells where the next pixel's
    // Newton will start are prefetched while this pixel is traced and shaded.
    PixelStart next = start_of(0, v);
    for (int u = 0; u < W; ++u) {
      const PixelStart cur = next;
      if (u + 1 < W) {
        next = start_of(u + 1, v);
        if (sea && next.guessed && cur.guessed && std::isfinite(prev_t)) {
          const double tp = prev_t + (next.t - prev_guess);
          sea->Prefetch(o.x() + tp * next.d.x(), o.y() + tp * next.d.y());
        }
      }
      const Eigen::Vector3d& d = cur.d;
      const size_t i = size_t(v) * W + u;
      RayHit hit;
      if (tobj && tobj[i] < (d.z() < -1e-9 ? (o.z() - crest) / -d.z() : 1e300)) {
        // The object comes before the ray can reach the highest crest: no sea to trace.
        hit = object_hit(i, tobj[i], d);
        (*tmap)[i] = float(hit.t);
        if (sea_map) (*sea_map)[i] = 0;
        on_pixel(u, v, hit, d);
        prev_t = prev_guess = NAN;
        continue;
      }
      bool done = false;
      double t = cur.t;
      const double tmin = cur.tmin, tmax = cur.tmax;
      const bool guessed = cur.guessed;
      const double raw_guess = t;
      if (guessed && std::isfinite(prev_t)) t = prev_t + (raw_guess - prev_guess);
      if (guessed) {
        // Rendering: evaluate the surface with the footprint-filtered slopes at once (see
        // Shade); Newton then steps with them (a quasi-Newton step; heights are exact).
        float weights[8];
        const bool filter = sea && pixel_angle > 0 && ncasc <= 8;
        if (filter) FootprintWeights(t, d, pixel_angle, weights);
        for (int it = 0; it < 6; ++it) {
          const SurfaceSample sm = filter ? sea->EvaluateFiltered(o.x() + t * d.x(), o.y() + t * d.y(), weights)
                                          : surf.Full(o.x() + t * d.x(), o.y() + t * d.y());
          const double f = o.z() + t * d.z() - sm.eta;
          const double fp = d.z() - (sm.eta_x * d.x() + sm.eta_y * d.y());
          if (fp > -kMinIncidence) break;
          // Converged when the residual is below `tolerance` (the last Newton step is
          // still applied: its error is second order in f).
          const bool converged = std::fabs(f) < tolerance;
          t -= f / fp;
          if (converged) {
            if (t >= tmin * (1 - kSmoothJump) && t <= tmax * (1 + kSmoothJump)) {
              hit.hit = true;
              hit.t = t;
              hit.sample = sm;
              hit.filtered = filter;
              done = true;
            }
            break;
          }
        }
      }
      if (done) {
        hit.point = o + hit.t * d;
        if (need_coarse) hit.eta_coarse = surf.Coarse(hit.point.x(), hit.point.y());
        ++refined;
        prev_t = hit.t;
        prev_guess = raw_guess;
      } else {
        hit = Cast(sea, o, d);
        ++robust;
        prev_t = prev_guess = NAN;
      }
      if (tobj && tobj[i] < (hit.hit ? hit.t : 1e300)) hit = object_hit(i, tobj[i], d);
      (*tmap)[i] = hit.hit ? float(hit.t) : NAN;
      if (sea_map) (*sea_map)[i] = hit.hit && hit.object < 0;
      on_pixel(u, v, hit, d);
    }
  }
  stats_.refined = refined;
  stats_.robust = robust;
}

template <class RayFn, class PixelFn>
void StereoRenderer::TraceGrid(const SeaSurface* sea, const Eigen::Vector3d& o, int W, int H, const RayFn& ray,
                               const PixelFn& on_pixel, std::vector<float>* tmap, double tolerance,
                               double pixel_angle, const ObjectView* objects, std::vector<uint8_t>* sea_map) {
  // Lattice spacing: a fixed angle (kLatticeAngle), so that the features it can resolve do
  // not depend on the image resolution.
  const int kLattice = std::max(1, int(std::lround(kLatticeAngle * geometry_.rig.cam0.K(0, 0))));
  const int LW = (W - 1 + kLattice - 1) / kLattice + 1, LH = (H - 1 + kLattice - 1) / kLattice + 1;
  auto lattice_u = [&](int i) { return std::min(i * kLattice, W - 1); };
  auto lattice_v = [&](int j) { return std::min(j * kLattice, H - 1); };
  std::vector<float> lt(size_t(LW) * LH), lflat(size_t(LW) * LH);
  std::vector<uint8_t> lok(size_t(LW) * LH);
#pragma omp parallel for schedule(dynamic, 4)
  for (int j = 0; j < LH; ++j)
    for (int i = 0; i < LW; ++i) {
      const Eigen::Vector3d d = ray(lattice_u(i), lattice_v(j));
      const RayHit h = Cast(sea, o, d);
      const size_t q = size_t(j) * LW + i;
      lt[q] = h.hit ? float(h.t) : NAN;
      lflat[q] = d.z() < -1e-6 ? float(o.z() / -d.z()) : NAN;  // distance to the plane Z = 0
      lok[q] = h.hit && !h.far && (d.z() - (h.sample.eta_x * d.x() + h.sample.eta_y * d.y())) < -kMinIncidence;
    }
  // Guess: bilinear interpolation of the lattice, where the four neighbours all hit with
  // comfortable incidence and their spread is at most kSmoothJump plus twice what the flat
  // sea would give between them (near the horizon, neighbouring rays 6 px apart differ by
  // ~1% in distance on a flat sea already). The test and the accepted range [tmin, tmax]
  // belong to a lattice cell, so they are made once per cell (LatticeCell).
  const std::vector<LatticeCell> cells = LatticeCells(lt, lflat, lok, LW, LH);
  auto guess = [&](int u, int v, double* t, double* tmin, double* tmax) {
    const int j = std::min(v / kLattice, LH - 2), i = std::min(u / kLattice, LW - 2);
    const LatticeCell& cell = cells[size_t(j) * (LW - 1) + i];
    if (!cell.ok) return false;
    const size_t q00 = size_t(j) * LW + i, q10 = q00 + 1, q01 = q00 + LW, q11 = q01 + 1;
    const int u0 = lattice_u(i), u1 = lattice_u(i + 1), v0 = lattice_v(j), v1 = lattice_v(j + 1);
    const double fx = u1 > u0 ? double(u - u0) / (u1 - u0) : 0.0;
    const double fy = v1 > v0 ? double(v - v0) / (v1 - v0) : 0.0;
    const double t00 = lt[q00], t10 = lt[q10], t01 = lt[q01], t11 = lt[q11];
    *t = (t00 * (1 - fx) + t10 * fx) * (1 - fy) + (t01 * (1 - fx) + t11 * fx) * fy;
    *tmin = cell.tmin;
    *tmax = cell.tmax;
    return true;
  };
  TraceWithGuess(sea, o, W, H, ray, guess, on_pixel, tmap, tolerance, pixel_angle, objects, sea_map);
}

cv::Mat StereoRenderer::Render(const SeaSurface* sea, int cam, long frame_index, double time) {
  WHVS_CHECK(cam == 0 || cam == 1, "StereoRenderer::Render: camera index must be 0 or 1");
  const Camera& c = cam == 0 ? geometry_.rig.cam0 : geometry_.rig.cam1;
  const Eigen::Vector3d o = cam == 0 ? geometry_.cam0_centre : geometry_.cam1_centre;
  const int W = c.width, H = c.height;
  radiance_.resize(size_t(W) * H);
  const float* rays = rays_[cam].data();
  const float* vig = vignette_[cam].data();
  const double pixel_angle = 1.0 / c.K(0, 0);  // rad per pixel
  auto ray = [&](int u, int v) {
    const size_t i = size_t(v) * W + u;
    return Eigen::Vector3d(rays[3 * i], rays[3 * i + 1], rays[3 * i + 2]);
  };
  // Without spray or blur, vignetting is applied at once; else after them (ApplyOptics).
  const auto& sn = scene_.sensor;
  const bool optics = scene_.light.spray_density > 0 || sn.defocus_px[cam] > 0 || sn.motion_blur_px > 0;
  const ObjectView* objects = TraceObjects(cam, o, W, H, ray, pixel_angle);
  auto store = [&](size_t i, double L) { radiance_[i] = optics ? float(L) : float(L * vig[i]); };
  // Sea hits shaded at one point wait in their thread's queue and are shaded kShadeLanes at
  // a time (ShadeLanes); each row is traced by one thread in order, and its end empties the
  // queue.
  std::vector<ShadeQueue> queues(std::max(1, omp_get_max_threads()));
  auto flush = [&](ShadeQueue& q) {
    if (q.n == 0) return;
    const RayHit* hits[kShadeLanes];
    const Eigen::Vector3d* dirs[kShadeLanes];
    for (int k = 0; k < q.n; ++k) hits[k] = &q.hit[k], dirs[k] = &q.dir[k];
    double L[kShadeLanes];
    ShadeLanes(sea, hits, dirs, q.n, time, pixel_angle, L);
    for (int k = 0; k < q.n; ++k) store(q.index[k], L[k]);
    q.n = 0;
  };
  auto on_pixel = [&](int u, int v, const RayHit& hit, const Eigen::Vector3d& d) {
    const size_t i = size_t(v) * W + u;
    ShadeQueue& q = queues[omp_get_thread_num()];
    if (hit.hit && hit.object < 0 && ShadedAtOnePoint(sea, d, pixel_angle)) {
      q.index[q.n] = i, q.hit[q.n] = hit, q.dir[q.n] = d;
      if (++q.n == kShadeLanes) flush(q);
    } else {
      store(i, !hit.hit ? SkyRadiance(d) : hit.object >= 0 ? double(objects->radiance[i]) : Shade(sea, hit, d, time, pixel_angle));
    }
    if (u == W - 1) flush(q);
  };
  // Images: a residual of 5 mm before the last Newton step leaves the hit within ~0.1 mm of
  // the surface along the ray, far below a pixel footprint, with mostly one evaluation.
  TraceGrid(sea, o, W, H, ray, on_pixel, &tmap_[cam], 5e-3, pixel_angle, objects, &seamap_[cam]);
  tmap_time_[cam] = sea ? sea->time() : 0.0;
  cv::Mat radiance(H, W, CV_32FC1, radiance_.data());
  if (optics) ApplyOptics(&radiance, cam, frame_index);
  if (exposure_ < 0) {  // auto exposure from the median of cam0's reconstruction region
    std::vector<float> region;
    const auto& g = scene_.region;
    for (int v = g.v0; v < g.v1; v += 2)
      for (int u = g.u0; u < g.u1; u += 2) region.push_back(radiance_[size_t(v) * W + u]);
    std::nth_element(region.begin(), region.begin() + region.size() / 2, region.end());
    const double median = std::max(1e-6, double(region[region.size() / 2]));
    exposure_ = std::pow(sn.target_dn / 255.0, sn.gamma) / median;
  }
  SensorEncoding e;
  e.exposure = cam == 1 ? exposure_ * sn.gain1 : exposure_;
  e.full_well = sn.full_well;
  e.gamma = cam == 1 && sn.gamma1 > 0 ? sn.gamma1 : sn.gamma;
  e.read_noise_dn = sn.read_noise_dn;
  e.bits = sn.bits;
  e.noise_key = SplitMix(sn.seed * 0x100000001B3ull + uint64_t(frame_index) * 4 + cam);
  cv::Mat image = EncodeSensor(radiance, e);
  if (sn.bayer) image = BayerRoundTrip(image, sn.bits, sn.white_balance[cam][0], sn.white_balance[cam][1]);
  if (sn.jpeg_quality > 0) image = JpegRoundTrip(image, sn.jpeg_quality);
  return image;
}

void StereoRenderer::ApplyOptics(cv::Mat* radiance, int cam, long frame_index) const {
  const auto& l = scene_.light;
  const auto& sn = scene_.sensor;
  // Drops first (they are near the lens, so they blur with the scene), then the optics.
  AddSprayDrops(radiance, l.spray_density,
                SplitMix(l.seed * 0x2545F4914F6CDD1Dull + uint64_t(frame_index) * 4 + cam + 0x7370726179ull));
  GaussianDefocus(radiance, sn.defocus_px[cam]);
  MotionBlur(radiance, sn.motion_blur_px, sn.motion_blur_deg);
  const float* vig = vignette_[cam].data();
  float* L = radiance->ptr<float>();
  const size_t n = radiance->total();
  for (size_t i = 0; i < n; ++i) L[i] *= vig[i];
}

void StereoRenderer::GroundTruthDisparity(const SeaSurface* sea, cv::Mat* disparity, cv::Mat* valid) {
  WHVS_CHECK(rect_.cam0_is_left, "synthetic rig: cam0 must be the left camera");
  const int W = rect_.width, H = rect_.height;
  *disparity = cv::Mat(H, W, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  *valid = cv::Mat(H, W, CV_8UC1, cv::Scalar(0));
  const Camera& c1 = geometry_.rig.cam1;
  const Eigen::Vector3d o0 = geometry_.cam0_centre, o1 = geometry_.cam1_centre;
  // cam1's hit distances at this time (from its render, or traced now).
  const double now = sea ? sea->time() : 0.0;
  if (!(tmap_time_[1] == now) || tmap_[1].size() != size_t(c1.width) * c1.height) {
    const float* rays = rays_[1].data();
    auto ray1 = [&](int u, int v) {
      const size_t i = size_t(v) * c1.width + u;
      return Eigen::Vector3d(rays[3 * i], rays[3 * i + 1], rays[3 * i + 2]);
    };
    const ObjectView* objects1 = TraceObjects(1, o1, c1.width, c1.height, ray1, 1.0 / c1.K(0, 0));
    TraceGrid(sea, o1, c1.width, c1.height, ray1, [](int, int, const RayHit&, const Eigen::Vector3d&) {},
              &tmap_[1], 5e-3, 0.0, objects1, &seamap_[1]);
    tmap_time_[1] = now;
  }
  const std::vector<float>& t1 = tmap_[1];
  const bool has_objects = !objects_.empty();
  const uint8_t* s1 = seamap_[1].data();
  const Eigen::Matrix3d sea_from_rect0 = geometry_.cam0_from_sea.R.transpose() * rect_.rect0_from_cam0.transpose();
  const Eigen::Matrix3d Kinv = rect_.Kr.inverse();
  const Eigen::Matrix3d rect1_from_sea = rect_.rect1_from_cam1 * geometry_.cam1_from_sea.R;
  const double f = rect_.Kr(0, 0), cx = rect_.Kr(0, 2);
  auto ray = [&](int u, int v) { return (sea_from_rect0 * (Kinv * Eigen::Vector3d(u, v, 1))).normalized(); };
  auto on_pixel = [&](int u, int v, const RayHit& hit, const Eigen::Vector3d&) {
    if (!hit.hit || hit.object >= 0 || hit.far) return;
    // The rectified pixel must come from inside the raw cam0 image.
    const float mx = rect_.map0x.at<float>(v, u), my = rect_.map0y.at<float>(v, u);
    if (!(mx >= 0 && my >= 0 && mx <= W - 1 && my <= H - 1)) return;
    const Eigen::Vector3d p_cam1 = geometry_.cam1_from_sea * hit.point;
    if (p_cam1.z() <= 0) return;
    const Eigen::Vector2d px1 = c1.Project(p_cam1);
    if (!(px1.x() >= 0 && px1.y() >= 0 && px1.x() <= c1.width - 1 && px1.y() <= c1.height - 1)) return;
    // Visible from cam1 when cam1's ray through px1 ends at the point: compare with the
    // bilinear interpolation of cam1's hit distances where they are smooth; otherwise (and
    // when they disagree) cast cam1's ray to the point exactly.
    const Eigen::Vector3d to = hit.point - o1;
    const double dist = to.norm();
    const int iu = std::min(int(px1.x()), c1.width - 2), iv = std::min(int(px1.y()), c1.height - 2);
    const double ax = px1.x() - iu, ay = px1.y() - iv;
    const size_t q = size_t(iv) * c1.width + iu;
    const double a = t1[q], b = t1[q + 1], c = t1[q + c1.width], e = t1[q + c1.width + 1];
    bool visible = false, decided = false;
    // (With objects, the four must see the sea: an object edge between them is decided exactly.)
    if (std::isfinite(a) && std::isfinite(b) && std::isfinite(c) && std::isfinite(e) &&
        (!has_objects || (s1[q] && s1[q + 1] && s1[q + c1.width] && s1[q + c1.width + 1]))) {
      const double lo = std::min(std::min(a, b), std::min(c, e)), hi = std::max(std::max(a, b), std::max(c, e));
      const double ti = (a * (1 - ax) + b * ax) * (1 - ay) + (c * (1 - ax) + e * ax) * ay;
      if (hi - lo < 0.01 * lo && std::fabs(dist - ti) < 0.003 + 2e-4 * dist) visible = decided = true;
    }
    if (!decided) {
      const RayHit h1 = Cast(sea, o1, to / dist);
      visible = h1.hit && std::fabs(h1.t - dist) < 1e-3;
      ObjectHit oh;
      if (visible && has_objects && objects_.Intersect(o1, to / dist, dist - 1e-3, &oh)) visible = false;
    }
    if (!visible) return;
    const Eigen::Vector3d p_rect1 = rect1_from_sea * (hit.point - o1);
    disparity->at<float>(v, u) = float(u - (f * p_rect1.x() / p_rect1.z() + cx));
    valid->at<uint8_t>(v, u) = 255;
  };
  std::vector<float>& tmap0 = tmap_gt_;  // reused between frames (no fresh pages to fault in)
  const ObjectView* objects0 = TraceObjects(2, o0, W, H, ray, 0.0);
  if (tmap_time_[0] == now && tmap_[0].size() == size_t(W) * H) {
    // The rectified ray through (u, v) is cam0's ray through the raw pixel (map0x, map0y):
    // start Newton from cam0's hit distances there (where they are smooth).
    const std::vector<float>& t0 = tmap_[0];
    const uint8_t* s0 = seamap_[0].data();
    auto guess = [&](int u, int v, double* t, double* tmin, double* tmax) {
      const float mx = rect_.map0x.at<float>(v, u), my = rect_.map0y.at<float>(v, u);
      if (!(mx >= 0 && my >= 0 && mx < W - 1 && my < H - 1)) return false;
      const int iu = int(mx), iv = int(my);
      const double ax = mx - iu, ay = my - iv;
      const size_t q = size_t(iv) * W + iu;
      const double a = t0[q], b = t0[q + 1], c = t0[q + W], e = t0[q + W + 1];
      if (!(std::isfinite(a) && std::isfinite(b) && std::isfinite(c) && std::isfinite(e))) return false;
      if (has_objects && !(s0[q] && s0[q + 1] && s0[q + W] && s0[q + W + 1])) return false;  // start from the sea only
      *tmin = std::min(std::min(a, b), std::min(c, e));
      *tmax = std::max(std::max(a, b), std::max(c, e));
      if (*tmax - *tmin > kSmoothJump * *tmin) return false;
      *t = (a * (1 - ax) + b * ax) * (1 - ay) + (c * (1 - ax) + e * ax) * ay;
      return true;
    };
    // Ground truth: a residual below 0.1 mm before the last Newton step leaves ~1e-5 m.
    TraceWithGuess(sea, o0, W, H, ray, guess, on_pixel, &tmap0, 1e-4, 0.0, objects0, nullptr);
  } else {
    TraceGrid(sea, o0, W, H, ray, on_pixel, &tmap0, 1e-4, 0.0, objects0, nullptr);
  }
}

}  // namespace whvs
