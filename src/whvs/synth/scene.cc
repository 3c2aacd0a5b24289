#include "whvs/synth/scene.h"

#include <cmath>
#include <map>
#include <set>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"

namespace whvs {
namespace {

constexpr double kDeg = M_PI / 180.0;

// Reads fields of one JSON object, rejecting keys that nobody asked for.
class ObjectReader {
 public:
  ObjectReader(const nlohmann::json& j, std::string path) : j_(j), path_(std::move(path)) {
    WHVS_CHECK(j_.is_object(), path_, ": expected a JSON object");
  }
  ~ObjectReader() noexcept(false) {
    if (std::uncaught_exceptions() > 0) return;
    for (auto it = j_.begin(); it != j_.end(); ++it) {
      if (!seen_.count(it.key())) {
        std::string known;
        for (const auto& k : asked_) known += (known.empty() ? "" : ", ") + k;
        WHVS_THROW(path_, ": unknown key '", it.key(), "' (known: ", known, ")");
      }
    }
  }
  template <typename T>
  void Get(const std::string& key, T* value) {
    asked_.push_back(key);
    if (!j_.contains(key)) return;
    seen_.insert(key);
    try {
      *value = j_.at(key).get<T>();
    } catch (const nlohmann::json::exception&) {
      WHVS_THROW(path_, ".", key, ": wrong type (got ", j_.at(key).dump(), ")");
    }
  }
  // Angle given in degrees in the file, stored in radians.
  void GetDegrees(const std::string& key, double* radians) {
    double deg = *radians / kDeg;
    Get(key, &deg);
    *radians = deg * kDeg;
  }
  bool Has(const std::string& key) const { return j_.contains(key); }
  const nlohmann::json& Sub(const std::string& key) {
    asked_.push_back(key);
    seen_.insert(key);
    return j_.at(key);
  }
  std::string Path(const std::string& key) const { return path_ + "." + key; }

 private:
  const nlohmann::json& j_;
  std::string path_;
  std::set<std::string> seen_;
  std::vector<std::string> asked_;
};

void CheckFinite(double v, const std::string& field) {
  WHVS_CHECK(std::isfinite(v), field, ": must be a finite number, got ", v);
}
void CheckRange(double v, double lo, double hi, const std::string& field, const std::string& unit) {
  CheckFinite(v, field);
  WHVS_CHECK(v >= lo && v <= hi, field, ": must be in [", lo, ", ", hi, "]", unit, ", got ", v);
}

Eigen::Matrix3d RotationFromVectorDeg(const std::vector<double>& rv) {
  Eigen::Vector3d v(rv[0] * kDeg, rv[1] * kDeg, rv[2] * kDeg);
  const double a = v.norm();
  if (a < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, v / a).toRotationMatrix();
}

void CheckSensorVariations(const SensorOptions& x) {
  const std::string s = "scene.sensor.";
  WHVS_CHECK(x.defocus_px.size() == 2, s, "defocus_px: expected 2 values (cam0, cam1), got ", x.defocus_px.size());
  for (double d : x.defocus_px) CheckRange(d, 0, 20, s + "defocus_px", " px");
  CheckRange(x.motion_blur_px, 0, 100, s + "motion_blur_px", " px");
  CheckRange(x.motion_blur_deg, -360, 360, s + "motion_blur_deg", " degrees");
  CheckRange(x.gain1, 0.25, 4, s + "gain1", "");
  CheckFinite(x.gamma1, s + "gamma1");
  WHVS_CHECK(x.gamma1 == 0 || (x.gamma1 >= 0.5 && x.gamma1 <= 4), s,
             "gamma1: must be 0 (same as gamma) or in [0.5, 4], got ", x.gamma1);
  WHVS_CHECK(x.bits == 8 || x.bits == 10 || x.bits == 12 || x.bits == 16, s,
             "bits: must be 8, 10, 12 or 16, got ", x.bits);
  WHVS_CHECK(x.jpeg_quality == 0 || (x.jpeg_quality >= 30 && x.jpeg_quality <= 100), s,
             "jpeg_quality: must be 0 (off) or in [30, 100], got ", x.jpeg_quality);
  WHVS_CHECK(x.jpeg_quality == 0 || x.bits == 8, s, "jpeg_quality: JPEG needs 8-bit images, but sensor.bits is ",
             x.bits, " (set scene.sensor.bits to 8 or scene.sensor.jpeg_quality to 0)");
  WHVS_CHECK(x.white_balance.size() == 2, s, "white_balance: expected 2 pairs [r, b] (cam0, cam1), got ",
             x.white_balance.size());
  for (const auto& wb : x.white_balance) {
    WHVS_CHECK(wb.size() == 2, s, "white_balance: each camera's gains are [r, b], got ", wb.size(), " values");
    for (double g : wb) CheckRange(g, 0.25, 4, s + "white_balance", "");
  }
}

void CheckVector(const std::vector<double>& v, size_t n, bool positive, const std::string& field) {
  bool ok = v.size() == n;
  for (double x : v) ok = ok && std::isfinite(x) && (!positive || x > 0) && std::fabs(x) <= 1e5;
  WHVS_CHECK(ok, field, ": must be ", n, positive ? " values > 0 m" : " finite values (m)", ", got ",
             nlohmann::json(v).dump());
}

// Land height without its noise, plus the noise amplitude: the highest the land can be at (x, y).
double LandCeiling(const SceneObject& o, double x, double y) {
  const double s = (x - o.shore_point[0]) * std::cos(o.azimuth) + (y - o.shore_point[1]) * std::sin(o.azimuth);
  return std::min(o.slope * s, o.height_max) + o.roughness;
}

void CheckObject(const SceneObject& o, const std::string& f, const Eigen::Vector3d& cam0) {
  CheckRange(o.albedo, 0, 1, f + ".albedo", "");
  if (o.type == "box" || o.type == "rock") {
    CheckVector(o.centre, 3, false, f + ".centre");
    CheckRange(o.yaw / kDeg, -720, 720, f + ".yaw_deg", " degrees");
    const Eigen::Matrix3d sea_from_object = Eigen::AngleAxisd(o.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Vector3d q = sea_from_object.transpose() * (cam0 - Eigen::Vector3d(o.centre[0], o.centre[1], o.centre[2]));
    if (o.type == "box") {
      CheckVector(o.size, 3, true, f + ".size");
      const bool inside = std::fabs(q.x()) < 0.5 * o.size[0] && std::fabs(q.y()) < 0.5 * o.size[1] &&
                          std::fabs(q.z()) < 0.5 * o.size[2];
      WHVS_CHECK(!inside, f, ": cam0 (at 0, 0, ", cam0.z(), " m) is inside the box");
    } else {
      CheckVector(o.radii, 3, true, f + ".radii");
      CheckRange(o.roughness, 0, 0.5, f + ".roughness", " (fraction of the radius)");
      const Eigen::Vector3d n(q.x() / o.radii[0], q.y() / o.radii[1], q.z() / o.radii[2]);
      WHVS_CHECK(n.norm() > 1 + o.roughness, f, ": cam0 (at 0, 0, ", cam0.z(),
                 " m) is inside the rock (its bounding ellipsoid, radii x (1 + roughness))");
    }
  } else if (o.type == "land") {
    CheckVector(o.shore_point, 2, false, f + ".shore_point");
    CheckRange(o.azimuth / kDeg, -720, 720, f + ".azimuth_deg", " degrees");
    CheckRange(o.slope, 1e-3, 10, f + ".slope", " (rise per metre)");
    CheckRange(o.height_max, 0.01, 2000, f + ".height_max", " m");
    CheckRange(o.roughness, 0, 100, f + ".roughness", " m");
    WHVS_CHECK(LandCeiling(o, cam0.x(), cam0.y()) < cam0.z() - 0.1, f, ": the land may rise to ",
               LandCeiling(o, cam0.x(), cam0.y()), " m under cam0 (at ", cam0.z(),
               " m): cam0 must be above the land");
  } else {
    WHVS_THROW(f, ".type: expected box, rock or land, got '", o.type, "'");
  }
}

}  // namespace

SceneObject MakeBox(const Eigen::Vector3d& centre, const Eigen::Vector3d& size, double yaw_deg, double albedo,
                    uint64_t seed) {
  SceneObject o;
  o.type = "box";
  o.centre = {centre.x(), centre.y(), centre.z()};
  o.size = {size.x(), size.y(), size.z()};
  o.yaw = yaw_deg * kDeg;
  o.albedo = albedo;
  o.seed = seed;
  return o;
}

SceneObject MakeRock(const Eigen::Vector3d& centre, const Eigen::Vector3d& radii, double yaw_deg, double roughness,
                     double albedo, uint64_t seed) {
  SceneObject o;
  o.type = "rock";
  o.centre = {centre.x(), centre.y(), centre.z()};
  o.radii = {radii.x(), radii.y(), radii.z()};
  o.yaw = yaw_deg * kDeg;
  o.roughness = roughness;
  o.albedo = albedo;
  o.seed = seed;
  return o;
}

SceneObject MakeLand(const Eigen::Vector2d& shore_point, double azimuth_deg, double slope, double height_max,
                     double roughness, double albedo, uint64_t seed) {
  SceneObject o;
  o.type = "land";
  o.shore_point = {shore_point.x(), shore_point.y()};
  o.azimuth = azimuth_deg * kDeg;
  o.slope = slope;
  o.height_max = height_max;
  o.roughness = roughness;
  o.albedo = albedo;
  o.seed = seed;
  return o;
}

void Scene::Check() const {
  const std::string s = "scene.";
  if (!flat_sea) sea.Check();
  CheckRange(sea.spectrum.hs, 1e-4, 30, s + "sea.hs", " m");
  const auto& r = rig;
  WHVS_CHECK(r.width >= 64 && r.height >= 64 && r.width <= 20000 && r.height <= 20000,
             s, "rig.width/height: must be in [64, 20000] px, got ", r.width, "x", r.height);
  CheckRange(r.focal_px, 10, 1e6, s + "rig.focal_px", " px");
  CheckRange(r.focal1_ratio, 0.8, 1.25, s + "rig.focal1_ratio", "");
  WHVS_CHECK(r.distortion0.size() == 5, s, "rig.distortion0: expected 5 values (k1 k2 p1 p2 k3), got ",
             r.distortion0.size());
  WHVS_CHECK(r.distortion1.size() == 5, s, "rig.distortion1: expected 5 values (k1 k2 p1 p2 k3), got ",
             r.distortion1.size());
  for (double d : r.distortion0) CheckRange(d, -1, 1, s + "rig.distortion0", "");
  for (double d : r.distortion1) CheckRange(d, -1, 1, s + "rig.distortion1", "");
  CheckRange(r.baseline, 0.05, 100, s + "rig.baseline", " m");
  CheckFinite(r.height_above_sea, s + "rig.height_above_sea");
  const double crest = flat_sea ? 0.0 : 1.5 * sea.spectrum.hs;
  WHVS_CHECK(r.height_above_sea > crest + 0.5, s,
             "rig.height_above_sea: the cameras must be above the highest crests (> ", crest + 0.5,
             " m for hs = ", sea.spectrum.hs, " m), got ", r.height_above_sea, " m (camera under water)");
  CheckRange(r.pitch_deg, 5, 89, s + "rig.pitch_deg", " degrees");
  CheckRange(r.roll_deg, -30, 30, s + "rig.roll_deg", " degrees");
  WHVS_CHECK(r.relative_rotation_deg.size() == 3, s, "rig.relative_rotation_deg: expected 3 values");
  for (double d : r.relative_rotation_deg) CheckRange(d, -20, 20, s + "rig.relative_rotation_deg", " degrees");
  WHVS_CHECK(r.cam1_offset.size() == 3, s, "rig.cam1_offset: expected 3 values (m)");
  for (double d : r.cam1_offset) CheckRange(d, -0.5 * r.baseline, 0.5 * r.baseline, s + "rig.cam1_offset", " m");
  CheckRange(light.sun_elevation_deg, -10, 90, s + "light.sun_elevation_deg", " degrees");
  CheckFinite(light.sun_azimuth_deg, s + "light.sun_azimuth_deg");
  CheckRange(light.sun_radius_deg, 0.01, 5, s + "light.sun_radius_deg", " degrees");
  CheckRange(light.sun_radiance, 0, 1e5, s + "light.sun_radiance", "");
  CheckRange(light.sky_zenith, 0, 10, s + "light.sky_zenith", "");
  CheckRange(light.cloud_cover, 0, 1, s + "light.cloud_cover", "");
  CheckRange(light.cloud_brightness, 0, 10, s + "light.cloud_brightness", "");
  CheckRange(light.cloud_scale, 1, 1e5, s + "light.cloud_scale", " m");
  CheckRange(light.cloud_height, 10, 1e5, s + "light.cloud_height", " m");
  CheckRange(light.water_radiance, 0, 10, s + "light.water_radiance", "");
  CheckRange(light.foam_coverage, 0, 0.5, s + "light.foam_coverage", "");
  WHVS_CHECK(light.sky == "clear" || light.sky == "overcast" || light.sky == "uniform", s,
             "light.sky: expected clear, overcast or uniform, got '", light.sky, "'");
  CheckRange(light.turbidity, 0, 1, s + "light.turbidity", "");
  CheckRange(light.spray_density, 0, 0.05, s + "light.spray_density", " (fraction of the image)");
  CheckRange(sensor.target_dn, 1, 254, s + "sensor.target_dn", " DN");
  CheckRange(sensor.exposure, 1e-6, 1e6, s + "sensor.exposure", "");
  CheckRange(sensor.gamma, 0.5, 4, s + "sensor.gamma", "");
  CheckRange(sensor.vignetting, 0, 1, s + "sensor.vignetting", "");
  CheckRange(sensor.full_well, 10, 1e7, s + "sensor.full_well", " electrons");
  CheckRange(sensor.read_noise_dn, 0, 50, s + "sensor.read_noise_dn", " DN");
  CheckSensorVariations(sensor);
  const auto& g = region;
  WHVS_CHECK(g.u0 >= 0 && g.v0 >= 0 && g.u1 <= r.width && g.v1 <= r.height && g.u0 < g.u1 && g.v0 < g.v1,
             s, "region: u in [", g.u0, ", ", g.u1, "), v in [", g.v0, ", ", g.v1,
             ") must be a non-empty rectangle inside the ", r.width, "x", r.height, " image");
  CheckRange(grid.dx, 1e-3, 100, s + "grid.dx", " m");
  WHVS_CHECK(grid.x_max >= grid.x_min && grid.y_max >= grid.y_min, s,
             "grid: x_max >= x_min and y_max >= y_min expected");
  WHVS_CHECK(occlusion.pattern == "none" || occlusion.pattern == "localized" || occlusion.pattern == "distributed",
             s, "occlusion.pattern: expected none, localized or distributed, got '", occlusion.pattern, "'");
  CheckRange(occlusion.ratio, 0, 0.9, s + "occlusion.ratio", "");
  CheckRange(occlusion.fill_dn, 0, 255, s + "occlusion.fill_dn", " DN");
  for (double z : velocity_depths) CheckRange(z, -1e4, 0, s + "velocity_depths", " m (<= 0)");
  WHVS_CHECK(objects.size() <= 10000, s, "objects: at most 10000 objects, got ", objects.size());
  for (size_t i = 0; i < objects.size(); ++i)
    CheckObject(objects[i], s + "objects[" + std::to_string(i) + "]", Eigen::Vector3d(0, 0, r.height_above_sea));
}

std::vector<std::string> ScenePresetNames() {
  return {"default", "A1", "A2", "A3", "B1", "B2", "B3", "shore", "ship", "pier"};
}

namespace {

// A post of octagonal section (two boxes, the second turned by 45 degrees) standing on the
// sea bed (z_bottom) up to z_top.
void AddPost(std::vector<SceneObject>* objects, double x, double y, double width, double z_bottom, double z_top,
             double albedo, uint64_t seed) {
  const Eigen::Vector3d c(x, y, 0.5 * (z_bottom + z_top)), size(width, width, z_top - z_bottom);
  objects->push_back(MakeBox(c, size, 0, albedo, seed));
  objects->push_back(MakeBox(c, size, 45, albedo, seed));
}

Scene ShorePreset() {
  Scene s = ScenePreset("A1");
  s.name = "shore";
  s.sea.spectrum.hs = 0.7;
  auto& r = s.rig;
  r.width = 1920;
  r.height = 1080;
  r.focal_px = 1050;
  r.principal_offset_px = 4;
  r.distortion0 = {-0.045, 0.012, 1.0e-4, -0.8e-4, 0.0};
  r.distortion1 = {-0.043, 0.011, -0.6e-4, 1.2e-4, 0.0};
  r.focal1_ratio = 1.003;
  r.baseline = 1.0;
  r.height_above_sea = 5.2;
  r.pitch_deg = 12;
  r.roll_deg = 0.3;
  r.relative_rotation_deg = {0.2, -0.8, 0.15};
  r.cam1_offset = {0.0, 0.006, -0.01};
  s.region = {16, 1904, 16, 1064};
  s.grid.dx = 0.2;
  s.grid.x_min = 6, s.grid.x_max = 60, s.grid.y_min = -45, s.grid.y_max = 45;
  // The rock band in the foreground (1-3 m above the sea at 6-15 m range).
  struct R { double x, y, z, a, b, c, yaw, rough; };
  static const R kRocks[] = {{7.6, 3.4, 0.1, 1.3, 1.1, 1.1, 20, 0.25},   {8.6, -1.2, -0.1, 1.3, 1.0, 1.2, -35, 0.3},
                             {10.8, 6.6, 0.4, 1.6, 1.3, 1.8, 60, 0.22},  {7.2, -4.6, 0.0, 1.0, 1.5, 1.0, 10, 0.3},
                             {12.6, 1.6, -0.3, 1.0, 0.8, 1.3, 75, 0.28}, {9.2, 10.2, 0.2, 1.4, 1.8, 1.6, -20, 0.25},
                             {6.4, 0.9, -0.2, 0.7, 0.6, 0.9, 5, 0.3},    {13.8, -3.8, -0.4, 1.2, 1.0, 1.5, 40, 0.25}};
  uint64_t seed = 101;
  for (const R& k : kRocks)
    s.objects.push_back(MakeRock({k.x, k.y, k.z}, {k.a, k.b, k.c}, k.yaw, k.rough, 0.22, seed++));
  // A beach on the right rising to a plateau 7 m above the sea.
  s.objects.push_back(MakeLand({25, -17}, -100, 0.12, 7, 0.25, 0.35, 201));
  return s;
}

Scene ShipPreset() {
  Scene s = ScenePreset("B1");
  s.name = "ship";
  s.rig.baseline = 2.03;
  s.rig.pitch_deg = 18;
  s.grid.dx = 0.2;
  s.grid.x_min = 16, s.grid.x_max = 100, s.grid.y_min = -36, s.grid.y_max = 40;
  // The cameras stand on a bridge wing 2.5 m outboard of the hull side, looking 12 degrees to
  // the right of the ship's heading: the hull side runs along the left of the view down into
  // the water (main deck 2.5 m below cam0, keel 6 m below the sea).
  const double heading = 12;
  const Eigen::Vector3d along(std::cos(heading * kDeg), std::sin(heading * kDeg), 0);
  const Eigen::Vector3d inboard(-along.y(), along.x(), 0);
  const double deck = s.rig.height_above_sea - 2.5, keel = -6.0, width = 16.0;
  s.objects.push_back(MakeBox(2.5 * inboard + 40 * along + 0.5 * width * inboard +
                                  Eigen::Vector3d(0, 0, 0.5 * (deck + keel)),
                              {120, width, deck - keel}, heading, 0.2, 301));
  // The bridge wing's front railing, 2.6 m ahead across the heading: posts every 1.0 m and two
  // bars, 1.2 and 1.7 m below cam0, in the lower left of the view.
  const Eigen::Vector3d across = inboard, rail0(2.6, 0.9, 0);
  const double top = s.rig.height_above_sea - 1.2, mid = s.rig.height_above_sea - 1.7;
  for (int k = 0; k < 4; ++k)
    s.objects.push_back(MakeBox(rail0 + (-0.5 + 1.0 * k) * across + Eigen::Vector3d(0, 0, top - 0.7),
                                {0.06, 0.06, 1.4}, heading, 0.6, 310 + k));
  for (double z : {top, mid})
    s.objects.push_back(MakeBox(rail0 + 1.0 * across + Eigen::Vector3d(0, 0, z), {0.05, 3.2, 0.05}, heading, 0.6, 330));
  return s;
}

Scene PierPreset() {
  Scene s = ScenePreset("A3");
  s.name = "pier";
  s.rig.height_above_sea = 9;
  s.rig.pitch_deg = 17;
  s.grid.dx = 0.2;
  s.grid.x_min = 15, s.grid.x_max = 100, s.grid.y_min = -35, s.grid.y_max = 35;
  // A deck 3 m wide, 3 m above the sea at 30 m, from the left edge of the view to 4 m right
  // of the axis, on pairs of posts every 4 m.
  s.objects.push_back(MakeBox({30, 18, 2.8}, {3.0, 44, 0.4}, 0, 0.3, 401));
  uint64_t seed = 410;
  for (double y = -3.5; y < 40; y += 4)
    for (double x : {28.8, 31.2}) AddPost(&s.objects, x, y, 0.35, -3, 2.6, 0.25, seed++);
  // Mooring piles nearer, on the right.
  AddPost(&s.objects, 17, -5.5, 0.45, -3, 2.2, 0.25, 450);
  AddPost(&s.objects, 18.5, -2.8, 0.45, -3, 2.0, 0.25, 451);
  AddPost(&s.objects, 20, -6.5, 0.45, -3, 2.4, 0.25, 452);
  // A strip of land at the horizon, 900 m away.
  s.objects.push_back(MakeLand({900, 0}, 0, 0.06, 30, 5, 0.3, 460));
  return s;
}

}  // namespace

Scene ScenePreset(const std::string& name) {
  if (name == "shore") return ShorePreset();
  if (name == "ship") return ShipPreset();
  if (name == "pier") return PierPreset();
  // Table 1 of the paper: Hs (m), fp (Hz), baseline (m).
  struct Row { const char* id; double hs, fp, baseline; };
  static const Row kRows[] = {{"A1", 0.45, 0.35, 2.03},  {"A2", 0.36, 0.38, 2.03},
                              {"A3", 0.55, 0.27, 2.03},  {"B1", 0.65, 0.19, 1.872},
                              {"B2", 0.41, 0.24, 1.872}, {"B3", 0.66, 0.23, 1.872}};
  const std::string id = (name == "default") ? "A1" : name;
  for (const auto& row : kRows) {
    if (id == row.id) {
      Scene s;
      s.name = name;
      s.sea.spectrum.hs = row.hs;
      s.sea.spectrum.tp = 1.0 / row.fp;
      s.rig.baseline = row.baseline;
      // Group B: the rig looks further out (camera pose differs between groups).
      if (id[0] == 'B') s.rig.pitch_deg = 30.0;
      return s;
    }
  }
  std::string known;
  for (const auto& n : ScenePresetNames()) known += (known.empty() ? "" : ", ") + n;
  WHVS_THROW("unknown scene preset '", name, "' (known: ", known, ")");
}

Scene SceneFromJson(const nlohmann::json& j, const Scene& base, const std::string& context) {
  Scene s = base;
  ObjectReader top(j, context);
  top.Get("name", &s.name);
  top.Get("flat_sea", &s.flat_sea);
  if (top.Has("sea")) {
    ObjectReader o(top.Sub("sea"), top.Path("sea"));
    auto& sp = s.sea.spectrum;
    o.Get("hs", &sp.hs);
    o.Get("tp", &sp.tp);
    if (o.Has("fp")) {
      double fp = 1.0 / sp.tp;
      o.Get("fp", &fp);
      WHVS_CHECK(std::isfinite(fp) && fp > 0, o.Path("fp"), ": must be > 0 Hz, got ", fp);
      sp.tp = 1.0 / fp;
    } else {
      o.Get("fp", &sp.tp);  // registers the key as known
    }
    o.Get("gamma", &sp.gamma);
    o.GetDegrees("mean_direction_deg", &sp.mean_direction);
    o.Get("spreading_s", &sp.spreading_s);
    o.Get("depth", &s.sea.depth);
    o.Get("seed", &s.sea.seed);
    o.Get("tail_start_kp", &s.sea.tail_start_kp);
    o.Get("roughness_b", &s.sea.roughness_b);
    o.Get("k_cutoff", &s.sea.k_cutoff);
    o.Get("second_order", &s.sea.second_order);
    o.Get("second_order_waves", &s.sea.second_order_waves);
  }
  if (top.Has("rig")) {
    ObjectReader o(top.Sub("rig"), top.Path("rig"));
    auto& r = s.rig;
    o.Get("width", &r.width);
    o.Get("height", &r.height);
    o.Get("focal_px", &r.focal_px);
    o.Get("cx", &r.cx);
    o.Get("cy", &r.cy);
    o.Get("principal_offset_px", &r.principal_offset_px);
    o.Get("distortion0", &r.distortion0);
    o.Get("distortion1", &r.distortion1);
    o.Get("focal1_ratio", &r.focal1_ratio);
    o.Get("baseline", &r.baseline);
    o.Get("height_above_sea", &r.height_above_sea);
    o.Get("pitch_deg", &r.pitch_deg);
    o.Get("roll_deg", &r.roll_deg);
    o.Get("relative_rotation_deg", &r.relative_rotation_deg);
    o.Get("cam1_offset", &r.cam1_offset);
  }
  if (top.Has("light")) {
    ObjectReader o(top.Sub("light"), top.Path("light"));
    auto& l = s.light;
    o.Get("sun_elevation_deg", &l.sun_elevation_deg);
    o.Get("sun_azimuth_deg", &l.sun_azimuth_deg);
    o.Get("sun_radius_deg", &l.sun_radius_deg);
    o.Get("sun_radiance", &l.sun_radiance);
    o.Get("sky_zenith", &l.sky_zenith);
    o.Get("cloud_cover", &l.cloud_cover);
    o.Get("cloud_brightness", &l.cloud_brightness);
    o.Get("cloud_scale", &l.cloud_scale);
    o.Get("cloud_height", &l.cloud_height);
    o.Get("water_radiance", &l.water_radiance);
    o.Get("foam_coverage", &l.foam_coverage);
    o.Get("seed", &l.seed);
    o.Get("sky", &l.sky);
    o.Get("turbidity", &l.turbidity);
    o.Get("spray_density", &l.spray_density);
  }
  if (top.Has("sensor")) {
    ObjectReader o(top.Sub("sensor"), top.Path("sensor"));
    auto& x = s.sensor;
    o.Get("auto_exposure", &x.auto_exposure);
    o.Get("target_dn", &x.target_dn);
    o.Get("exposure", &x.exposure);
    o.Get("gamma", &x.gamma);
    o.Get("vignetting", &x.vignetting);
    o.Get("full_well", &x.full_well);
    o.Get("read_noise_dn", &x.read_noise_dn);
    o.Get("seed", &x.seed);
    o.Get("defocus_px", &x.defocus_px);
    o.Get("motion_blur_px", &x.motion_blur_px);
    o.Get("motion_blur_deg", &x.motion_blur_deg);
    o.Get("gain1", &x.gain1);
    o.Get("gamma1", &x.gamma1);
    o.Get("bits", &x.bits);
    o.Get("jpeg_quality", &x.jpeg_quality);
    o.Get("bayer", &x.bayer);
    o.Get("white_balance", &x.white_balance);
  }
  if (top.Has("region")) {
    ObjectReader o(top.Sub("region"), top.Path("region"));
    o.Get("u0", &s.region.u0);
    o.Get("u1", &s.region.u1);
    o.Get("v0", &s.region.v0);
    o.Get("v1", &s.region.v1);
  }
  if (top.Has("grid")) {
    ObjectReader o(top.Sub("grid"), top.Path("grid"));
    o.Get("dx", &s.grid.dx);
    o.Get("x_min", &s.grid.x_min);
    o.Get("x_max", &s.grid.x_max);
    o.Get("y_min", &s.grid.y_min);
    o.Get("y_max", &s.grid.y_max);
  }
  if (top.Has("occlusion")) {
    ObjectReader o(top.Sub("occlusion"), top.Path("occlusion"));
    o.Get("pattern", &s.occlusion.pattern);
    o.Get("ratio", &s.occlusion.ratio);
    o.Get("fill_dn", &s.occlusion.fill_dn);
    o.Get("seed", &s.occlusion.seed);
  }
  top.Get("velocity_depths", &s.velocity_depths);
  if (top.Has("objects")) {
    const nlohmann::json& list = top.Sub("objects");
    const std::string path = top.Path("objects");
    WHVS_CHECK(list.is_array(), path, ": expected a list of objects");
    s.objects.clear();
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string item = path + "[" + std::to_string(i) + "]";
      WHVS_CHECK(list[i].is_object() && list[i].contains("type"), item,
                 ": expected an object with a \"type\" (box, rock or land)");
      SceneObject x;
      ObjectReader o(list[i], item);
      o.Get("type", &x.type);
      WHVS_CHECK(x.type == "box" || x.type == "rock" || x.type == "land", item, ".type: expected box, rock or land, got '",
                 x.type, "'");
      if (x.type == "box" || x.type == "rock") {
        o.Get("centre", &x.centre);
        if (x.type == "box") o.Get("size", &x.size);
        if (x.type == "rock") o.Get("radii", &x.radii);
        o.GetDegrees("yaw_deg", &x.yaw);
        if (x.type == "rock") o.Get("roughness", &x.roughness);
      } else {
        o.Get("shore_point", &x.shore_point);
        o.GetDegrees("azimuth_deg", &x.azimuth);
        o.Get("slope", &x.slope);
        o.Get("height_max", &x.height_max);
        o.Get("roughness", &x.roughness);
      }
      o.Get("albedo", &x.albedo);
      o.Get("seed", &x.seed);
      s.objects.push_back(x);
    }
  }
  try {
    s.Check();
  } catch (const Error& e) {
    WHVS_THROW(context, ": ", e.what());
  }
  return s;
}

Scene ReadScene(const std::filesystem::path& file, const Scene& base) {
  const std::string text = ReadTextFile(file);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    WHVS_THROW(file.string(), ": not valid JSON (", e.what(), ")");
  }
  return SceneFromJson(j, base, file.string());
}

nlohmann::json SceneToJson(const Scene& s) {
  nlohmann::json j;
  j["name"] = s.name;
  j["flat_sea"] = s.flat_sea;
  const auto& sp = s.sea.spectrum;
  j["sea"] = {{"hs", sp.hs},
              {"tp", sp.tp},
              {"gamma", sp.gamma},
              {"mean_direction_deg", sp.mean_direction / kDeg},
              {"spreading_s", sp.spreading_s},
              {"depth", s.sea.depth},
              {"seed", s.sea.seed},
              {"tail_start_kp", s.sea.tail_start_kp},
              {"roughness_b", s.sea.roughness_b},
              {"k_cutoff", s.sea.k_cutoff},
              {"second_order", s.sea.second_order},
              {"second_order_waves", s.sea.second_order_waves}};
  const auto& r = s.rig;
  j["rig"] = {{"width", r.width},
              {"height", r.height},
              {"focal_px", r.focal_px},
              {"cx", r.cx},
              {"cy", r.cy},
              {"principal_offset_px", r.principal_offset_px},
              {"distortion0", r.distortion0},
              {"distortion1", r.distortion1},
              {"focal1_ratio", r.focal1_ratio},
              {"baseline", r.baseline},
              {"height_above_sea", r.height_above_sea},
              {"pitch_deg", r.pitch_deg},
              {"roll_deg", r.roll_deg},
              {"relative_rotation_deg", r.relative_rotation_deg},
              {"cam1_offset", r.cam1_offset}};
  const auto& l = s.light;
  j["light"] = {{"sun_elevation_deg", l.sun_elevation_deg}, {"sun_azimuth_deg", l.sun_azimuth_deg},
                {"sun_radius_deg", l.sun_radius_deg},       {"sun_radiance", l.sun_radiance},
                {"sky_zenith", l.sky_zenith},               {"cloud_cover", l.cloud_cover},
                {"cloud_brightness", l.cloud_brightness},   {"cloud_scale", l.cloud_scale},
                {"cloud_height", l.cloud_height},           {"water_radiance", l.water_radiance},
                {"foam_coverage", l.foam_coverage},         {"seed", l.seed},
                {"sky", l.sky},                             {"turbidity", l.turbidity},
                {"spray_density", l.spray_density}};
  const auto& x = s.sensor;
  j["sensor"] = {{"auto_exposure", x.auto_exposure}, {"target_dn", x.target_dn}, {"exposure", x.exposure},
                 {"gamma", x.gamma},                 {"vignetting", x.vignetting}, {"full_well", x.full_well},
                 {"read_noise_dn", x.read_noise_dn}, {"seed", x.seed},
                 {"defocus_px", x.defocus_px},       {"motion_blur_px", x.motion_blur_px},
                 {"motion_blur_deg", x.motion_blur_deg}, {"gain1", x.gain1},
                 {"gamma1", x.gamma1},               {"bits", x.bits},
                 {"jpeg_quality", x.jpeg_quality},   {"bayer", x.bayer},
                 {"white_balance", x.white_balance}};
  j["region"] = {{"u0", s.region.u0}, {"u1", s.region.u1}, {"v0", s.region.v0}, {"v1", s.region.v1}};
  j["grid"] = {{"dx", s.grid.dx},
               {"x_min", s.grid.x_min},
               {"x_max", s.grid.x_max},
               {"y_min", s.grid.y_min},
               {"y_max", s.grid.y_max}};
  j["occlusion"] = {{"pattern", s.occlusion.pattern},
                    {"ratio", s.occlusion.ratio},
                    {"fill_dn", s.occlusion.fill_dn},
                    {"seed", s.occlusion.seed}};
  j["velocity_depths"] = s.velocity_depths;
  if (!s.objects.empty()) {  // omitted when empty: scenes without objects keep their scene.json
    nlohmann::json list = nlohmann::json::array();
    for (const SceneObject& o : s.objects) {
      nlohmann::json x;
      x["type"] = o.type;
      if (o.type == "land") {
        x["shore_point"] = o.shore_point;
        x["azimuth_deg"] = o.azimuth / kDeg;
        x["slope"] = o.slope;
        x["height_max"] = o.height_max;
        x["roughness"] = o.roughness;
      } else {
        x["centre"] = o.centre;
        if (o.type == "box") x["size"] = o.size;
        if (o.type == "rock") x["radii"] = o.radii;
        x["yaw_deg"] = o.yaw / kDeg;
        if (o.type == "rock") x["roughness"] = o.roughness;
      }
      x["albedo"] = o.albedo;
      x["seed"] = o.seed;
      list.push_back(x);
    }
    j["objects"] = list;
  }
  return j;
}

SceneGeometry BuildSceneGeometry(const Scene& scene) {
  const auto& r = scene.rig;
  SceneGeometry g;
  auto make_camera = [&](double f, const std::vector<double>& dist, double sign) {
    Camera c;
    c.width = r.width;
    c.height = r.height;
    const double cx = r.cx >= 0 ? r.cx : 0.5 * (r.width - 1) + sign * r.principal_offset_px;
    const double cy = r.cy >= 0 ? r.cy : 0.5 * (r.height - 1) - 0.7 * sign * r.principal_offset_px;
    c.K << f, 0, cx, 0, f, cy, 0, 0, 1;
    for (int i = 0; i < 5; ++i) c.dist[i] = dist[i];
    return c;
  };
  g.rig.cam0 = make_camera(r.focal_px, r.distortion0, 1.0);
  g.rig.cam1 = make_camera(r.focal_px * r.focal1_ratio, r.distortion1, -1.0);

  // cam0 axes in the sea frame (Z up, X along the projection of the optical axis):
  // z_cam (forward) = (cos p, 0, -sin p), x_cam (image right) = (0, -1, 0),
  // y_cam (image down) = z_cam x x_cam; then the roll about the optical axis.
  const double p = r.pitch_deg * kDeg;
  const Eigen::Vector3d zc(std::cos(p), 0, -std::sin(p));
  const Eigen::Vector3d xc(0, -1, 0);
  const Eigen::Vector3d yc = zc.cross(xc);
  Eigen::Matrix3d sea_from_cam0_R;
  sea_from_cam0_R.col(0) = xc;
  sea_from_cam0_R.col(1) = yc;
  sea_from_cam0_R.col(2) = zc;
  sea_from_cam0_R = sea_from_cam0_R * Eigen::AngleAxisd(r.roll_deg * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  g.cam0_centre = Eigen::Vector3d(0, 0, r.height_above_sea);
  g.cam0_from_sea = Rigid3{sea_from_cam0_R, g.cam0_centre}.Inverse();

  // cam1: displaced along cam0's x axis by the baseline (cam0 is the left camera), plus a
  // small offset, and rotated by the relative rotation expressed in cam0's axes.
  const Eigen::Vector3d offset_cam0(r.baseline + r.cam1_offset[0], r.cam1_offset[1], r.cam1_offset[2]);
  const Eigen::Vector3d c1_in_cam0 = offset_cam0.normalized() * r.baseline;  // exact baseline length
  const Eigen::Matrix3d cam0_from_cam1_R = RotationFromVectorDeg(r.relative_rotation_deg);
  // x_cam0 = cam0_from_cam1_R * x_cam1 + c1_in_cam0
  const Rigid3 cam0_from_cam1{cam0_from_cam1_R, c1_in_cam0};
  g.rig.cam1_from_cam0 = cam0_from_cam1.Inverse();
  g.cam1_from_sea = g.rig.cam1_from_cam0 * g.cam0_from_sea;
  g.cam1_centre = g.cam1_from_sea.Inverse().t;
  return g;
}

}  // namespace whvs

namespace whvs {

Scene ScaleImageResolution(const Scene& scene, double scale) {
  WHVS_CHECK(std::isfinite(scale) && scale > 0 && scale <= 4, "image scale: must be in (0, 4], got ", scale);
  Scene out = scene;
  RigOptions& r = out.rig;
  auto px = [scale](double u) { return scale * (u + 0.5) - 0.5; };  // a pixel position
  r.width = int(std::lround(scale * scene.rig.width));
  r.height = int(std::lround(scale * scene.rig.height));
  r.focal_px = scale * scene.rig.focal_px;
  r.principal_offset_px = scale * scene.rig.principal_offset_px;
  if (scene.rig.cx >= 0) r.cx = px(scene.rig.cx);
  if (scene.rig.cy >= 0) r.cy = px(scene.rig.cy);
  RegionOptions& g = out.region;
  g.u0 = int(std::lround(scale * scene.region.u0));
  g.v0 = int(std::lround(scale * scene.region.v0));
  g.u1 = std::min(r.width, int(std::lround(scale * scene.region.u1)));
  g.v1 = std::min(r.height, int(std::lround(scale * scene.region.v1)));
  for (double& d : out.sensor.defocus_px) d *= scale;
  out.sensor.motion_blur_px *= scale;
  WHVS_CHECK(r.width >= 64 && r.height >= 64 && g.u1 - g.u0 >= 64 && g.v1 - g.v0 >= 64, "image scale ", scale,
             ": the images would be ", r.width, " x ", r.height, " px and the region ", g.u1 - g.u0, " x ", g.v1 - g.v0,
             " px; at least 64 x 64 px are needed");
  out.Check();
  return out;
}

}  // namespace whvs
