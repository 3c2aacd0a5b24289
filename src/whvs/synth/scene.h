// The synthetic scene: sea state, camera rig, lighting, sensor, reconstruction region,
// ground-truth grid and occlusions. Read from / written to JSON (scene.json) so that a
// rendered data set can be reproduced exactly. Unknown keys are errors (typos must not be
// silently ignored). Angles in the JSON are in degrees; inside, radians.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "whvs/camera/camera.h"
#include "whvs/synth/sea_surface.h"

namespace whvs {

// Default rig: like the WASS platform rig of the paper (2456x2058 px, baseline 2.03 m,
// 12 m above mean sea level, pitched down 35 degrees so the reconstruction region sees
// roughly 10-32 m of sea in range and +-10 m across).
struct RigOptions {
  int width = 2456;                 // image width, px
  int height = 2058;                // image height, px
  double focal_px = 2460;           // focal length, px (8.5 mm lens, 3.45 um pixels)
  double cx = -1, cy = -1;          // principal point, px; < 0 means image centre - 0.5 + offset below
  double principal_offset_px = 6;   // offset of the principal point from the centre (realism)
  // Brown distortion (k1 k2 p1 p2 k3) of cam0 and cam1.
  std::vector<double> distortion0 = {-0.085, 0.062, 2.0e-4, -1.5e-4, -0.012};
  std::vector<double> distortion1 = {-0.081, 0.058, -1.2e-4, 2.5e-4, -0.010};
  double focal1_ratio = 1.004;      // cam1 focal / cam0 focal (two real lenses differ)
  double baseline = 2.03;           // m (paper group A; 1.872 m for group B)
  double height_above_sea = 12.0;   // cam0 centre above mean sea level, m
  double pitch_deg = 35.0;          // optical axis below the horizon, degrees
  double roll_deg = 0.4;            // rotation about cam0's optical axis, degrees
  // cam1 relative rotation (rotation vector, degrees, in cam0's axes x right, y down,
  // z forward): a small convergence (toe-in, about -y) and tilt so rectification matters.
  std::vector<double> relative_rotation_deg = {0.35, -1.6, 0.25};
  // cam1 centre offset from the ideal baseline along cam0's x axis, m (y down, z fwd).
  std::vector<double> cam1_offset = {0.0, 0.012, -0.02};
};

struct LightOptions {
  double sun_elevation_deg = 38;    // above the horizon
  double sun_azimuth_deg = 125;     // from +X (the cameras' view direction), counter-clockwise
  double sun_radius_deg = 0.27;     // angular radius of the sun disk
  double sun_radiance = 400;        // sun disk radiance relative to the horizon sky (= 1)
  double sky_zenith = 0.45;         // zenith sky radiance (horizon = 1)
  double cloud_cover = 0.45;        // fraction of the sky covered by clouds, 0..1
  double cloud_brightness = 1.25;   // cloud radiance relative to the horizon sky
  double cloud_scale = 600;         // cloud feature size on the cloud layer, m
  double cloud_height = 1500;       // cloud layer height, m
  double water_radiance = 0.055;    // upwelling (transmitted) water radiance
  // Whitecaps: crests above the (1 - foam_coverage) Gaussian quantile of eta carry a foam
  // texture (about half of that area is foam); 0 disables; ~0.05-0.15 for breaking seas.
  double foam_coverage = 0.0;
  uint64_t seed = 7;                // clouds, foam texture, turbidity patches and spray drops
  // Sky model: "clear" (gradient, sun aureole, clouds, sun glint), "overcast" (CIE-overcast-like
  // L = 1 + 2 sin(elevation), horizon = 1, no clouds, no sun, no glint) or "uniform" (L = 1).
  std::string sky = "clear";
  // Turbid water, 0..1: the upwelling radiance becomes water_radiance (1 + 2 turbidity
  // (patch - 0.5)) (1 + turbidity), patch a ~10 m value noise in [0, 1] fixed to the water.
  double turbidity = 0.0;
  // Spray / rain drops on the lenses, 0..0.05: the fraction of image pixels covered by bright
  // soft disks (radius 0.7-3 px, radiance 0.3-1.5 x the horizon sky), different in each view.
  // The ground truth ignores them (like occlusions).
  double spray_density = 0.0;
};

struct SensorOptions {
  bool auto_exposure = true;        // set exposure on frame 0 so the region median is target_dn
  double target_dn = 95;            // median DN of the region with auto exposure
  double exposure = 1.0;            // linear gain when auto_exposure is false
  double gamma = 2.2;               // encoding gamma
  double vignetting = 0.35;         // 0 = none, 1 = full cos^4 fall-off
  double full_well = 12000;         // electrons at saturation (shot noise)
  double read_noise_dn = 1.2;       // read noise, DN (8-bit)
  uint64_t seed = 11;               // sensor noise
  // Optics and sensor variations (all off by default). Applied in this order: defocus and
  // motion blur (linear radiance), vignetting, exposure (x gain1 for cam1), shot noise,
  // gamma, read noise, quantization to `bits`, Bayer round trip, JPEG round trip.
  std::vector<double> defocus_px = {0, 0};  // Gaussian blur sigma of cam0 and cam1, px, [0, 20]
  double motion_blur_px = 0;        // length of a line blur (both cameras), px, [0, 100]
  double motion_blur_deg = 0;       // its direction in the image, degrees (0 = along +x)
  double gain1 = 1;                 // cam1 exposure / cam0 exposure, [0.25, 4]
  double gamma1 = 0;                // cam1's encoding gamma, [0.5, 4]; 0 = gamma
  // Image depth: 8, 10, 12 or 16 bits. Above 8 the PNGs are 16-bit, values 0..2^bits - 1
  // shifted left by 16 - bits (read_noise_dn stays in 8-bit DN of full scale).
  int bits = 8;
  int jpeg_quality = 0;             // JPEG encode/decode round trip at this quality, [30, 100]; 0 = off (8-bit only)
  // Colour-filter-array round trip: the image as luminance, an RGGB mosaic with the channel
  // gains 1 / white_balance, bilinear demosaicing, white balance, back to grey.
  bool bayer = false;
  // [r, b] white-balance gains of cam0 and cam1, each in [0.25, 4] (with bayer).
  std::vector<std::vector<double>> white_balance = {{1, 1}, {1, 1}};
};

// Reconstruction region in cam0 pixels (paper: u in [412, 2044), v in [389, 1669)).
struct RegionOptions {
  int u0 = 412, u1 = 2044, v0 = 389, v1 = 1669;
};

// The ground-truth grid in the sea frame. Extents <= 0 mean "the footprint of the
// reconstruction region on Z = 0" (bounding box, rounded out to the spacing).
struct GridOptions {
  double dx = 0.1;                  // spacing, m
  double x_min = 0, x_max = 0, y_min = 0, y_max = 0;  // m
};

struct OcclusionOptions {
  std::string pattern = "none";     // none | localized | distributed
  double ratio = 0.0;               // fraction of the reconstruction region occluded, 0..0.9
  double fill_dn = 235;             // DN of occluded pixels (spray / droplets are bright)
  uint64_t seed = 3;
};

// A solid object in or beside the sea: rocks, boxes (pier posts and decks, a ship's hull side,
// railing bars, buildings) and land beyond a shoreline. Objects are static and given in the
// sea frame (Z up, mean sea level Z = 0, X along cam0's view, origin below cam0; m). JSON
// (scene.objects[i]): "type" and the keys of that type only (the others are errors):
//   box:  centre [x, y, z], size [sx, sy, sz] (edge lengths along the box's axes before the
//         yaw), yaw_deg (rotation about Z), albedo, seed
//   rock: centre, radii [a, b, c] (semi-axes), yaw_deg, roughness (radial bumps, a fraction
//         of the radius, 0..0.5), albedo, seed
//   land: shore_point [x, y], azimuth_deg (direction in which the land rises, from +X
//         counter-clockwise), slope (rise per metre), height_max (plateau height, m),
//         roughness (amplitude of the smooth height noise, m), albedo, seed. Height
//         h(x, y) = min(slope s, height_max) + roughness (2 n(x, y) - 1), s the signed distance
//         past the shoreline along the azimuth, n a smooth noise in [0, 1] (features of
//         about 2-14 m, times roughness / 1 m above 1 m, so that the noise's slopes stay
//         below about 0.75); the land is seen where it rises above the water.
// albedo (0..1) scales a 3D value-noise texture fixed to the surface (features of a few cm
// to a few dm; seed picks it), so both cameras see the same texture.
struct SceneObject {
  std::string type = "box";                // box | rock | land
  std::vector<double> centre = {0, 0, 0};  // box, rock: m
  std::vector<double> size = {1, 1, 1};    // box: edge lengths, m
  std::vector<double> radii = {1, 1, 1};   // rock: semi-axes, m
  double yaw = 0;                          // box, rock: rotation about Z, rad (JSON yaw_deg)
  double roughness = 0;                    // rock: fraction of the radius; land: m
  std::vector<double> shore_point = {0, 0};  // land: a point of the shoreline (X, Y), m
  double azimuth = 0;                      // land: direction of the rise, rad (JSON azimuth_deg)
  double slope = 0.1;                      // land: rise per metre past the shoreline
  double height_max = 5;                   // land: plateau height above mean sea level, m
  double albedo = 0.3;                     // diffuse reflectance, 0..1
  uint64_t seed = 1;                       // texture (and the rock's and land's shape noise)
};

SceneObject MakeBox(const Eigen::Vector3d& centre, const Eigen::Vector3d& size, double yaw_deg, double albedo,
                    uint64_t seed);
SceneObject MakeRock(const Eigen::Vector3d& centre, const Eigen::Vector3d& radii, double yaw_deg, double roughness,
                     double albedo, uint64_t seed);
SceneObject MakeLand(const Eigen::Vector2d& shore_point, double azimuth_deg, double slope, double height_max,
                     double roughness, double albedo, uint64_t seed);

struct Scene {
  std::string name = "default";
  SeaOptions sea;
  bool flat_sea = false;            // a flat mirror-calm sea (for geometry tests)
  RigOptions rig;
  LightOptions light;
  SensorOptions sensor;
  RegionOptions region;
  GridOptions grid;
  OcclusionOptions occlusion;
  std::vector<double> velocity_depths = {0.0, -0.5, -1.0, -2.0};  // m, <= 0
  std::vector<SceneObject> objects;  // solid objects (none by default; scene.json omits an empty list)
  // Throws whvs::Error naming the field ("scene.sea.hs: must be > 0 m, got -1").
  void Check() const;
};

// The six test conditions of the paper's Table 1 (A1-A3: B = 2.03 m, B1-B3: B = 1.872 m)
// and "default" (= A1), and three scenes with the horizon and solid objects in view:
//   shore: two synchronized action cameras on a shore (1920x1080, wide lens f = 1050 px,
//          B = 1.0 m, 5.2 m above mean sea level, pitched down 12 degrees): a band of rocks
//          in the foreground, a beach rising to a plateau on the right, A1's spectrum with
//          Hs = 0.7 m; the region is the whole image but a 16 px margin.
//   ship:  the default rig on a ship's bridge wing 12 m above the sea, pitched down 18
//          degrees: the hull side along the left of the view going down into the water, the
//          wing's railing close by in the lower left; B1's spectrum.
//   pier:  the default rig 9 m above the sea pitched down 17 degrees: a pier deck on posts
//          crossing the left half of the view at 30 m, mooring piles nearer, a land strip
//          at the horizon 900 m away; A3's spectrum.
// Their sea-frame grids are explicit (the horizon is in their regions). Throws for an
// unknown name, listing the known ones.
Scene ScenePreset(const std::string& name);
std::vector<std::string> ScenePresetNames();

// JSON: every field optional (defaults above); unknown keys are errors. `context` names the
// source (a file) in error messages. The result is checked.
Scene SceneFromJson(const nlohmann::json& j, const Scene& base = Scene(),
                    const std::string& context = "scene");
Scene ReadScene(const std::filesystem::path& file, const Scene& base = Scene());
nlohmann::json SceneToJson(const Scene& scene);

// The same scene seen at `scale` times the image resolution (0 < scale <= 4): image size,
// focal length, principal point (pixel-centre convention, u' = scale (u + 0.5) - 0.5), the
// reconstruction region and the blurs given in pixels scaled, so that every pixel of the
// scaled images sees what a scale x scale block of the original's sees (same field of view,
// lens distortion, sea and light). Spray drops keep their size in pixels. Throws when a
// scaled image or region would be smaller than 64 x 64 px.
Scene ScaleImageResolution(const Scene& scene, double scale);

// The rig and its pose in the sea frame (Z up, origin below cam0, X along cam0's view).
struct SceneGeometry {
  StereoRig rig;
  Rigid3 cam0_from_sea;
  Rigid3 cam1_from_sea;
  Eigen::Vector3d cam0_centre;  // in the sea frame
  Eigen::Vector3d cam1_centre;
};
SceneGeometry BuildSceneGeometry(const Scene& scene);

}  // namespace whvs
