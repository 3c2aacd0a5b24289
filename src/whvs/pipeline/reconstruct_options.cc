#include "whvs/pipeline/reconstruct_options.h"

#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "whvs/core/error.h"
#include "whvs/stereo/disparity_method.h"

namespace whvs {

namespace {

using Table = OptionTable<ReconstructOptions>;

OptionInfo Info(std::string key, std::string flag, std::string help, bool recorded = true, bool hidden = false) {
  OptionInfo info;
  info.key = std::move(key), info.flag = std::move(flag), info.help = std::move(help);
  info.recorded = recorded, info.hidden = hidden;
  return info;
}

// What the run is and where it goes; the frames.
void AddRunAndFrames(Table& t) {
  t.Add(Info("input", "input", "sequence folder: WASS layout (input/cam0, input/cam1, config/) or cam0/, cam1/, config/"),
        WHVS_FIELD(input))
      .Add(Info("out", "--out,-o", "output folder (must not exist)", false), WHVS_FIELD(out))
      .Add(Info("overwrite", "--overwrite",
                "replace an existing output folder (and discard an interrupted run of other options)", false),
           WHVS_FIELD(overwrite))
      .Add(Info("restart", "--restart",
                "discard an interrupted run in OUT.partial and start afresh (default: resume it when its options "
                "match)",
                false),
           WHVS_FIELD(restart))
      .Add(Info("stop_after_frames", "--stop-after-frames", "test hook: kill this process after N frames", false, true),
           WHVS_FIELD(stop_after_frames))
      .Add(Info("fps", "--fps", "frame rate when file names carry no timestamps"), WHVS_FIELD(sequence.fps))
      .Add(Info("first", "--first", "first frame"), WHVS_FIELD(sequence.first))
      .Add(Info("count", "--count", "number of frames (-1 = all)"), WHVS_FIELD(sequence.count))
      .Add(Info("step", "--step", "use every STEP-th frame"), WHVS_FIELD(sequence.step))
      .Add(Info("config_dir", "--config", "calibration folder (default INPUT/config)"), WHVS_FIELD(sequence.config_dir))
      .Add(Info("timestamp_unit", "", "the timestamps of WASS file names: auto, ms or us"),
           WHVS_FIELD(sequence.timestamp_unit))
      .Add(Info("max_skew", "", "s: the largest cam0/cam1 timestamp difference of a pair (negative: not checked)"),
           WHVS_FIELD(sequence.max_skew))
      .Add(Info("baseline", "--baseline", "baseline in metres (rescales a unit-length, self-calibrated T)"),
           WHVS_FIELD(baseline));
}

// The disparity search: the method and its options (stereo/disparity_method.h), the plane prior.
void AddDisparity(Table& t) {
  t.Include(DisparityOptionTable(), WHVS_FIELD(disparity))
      .Add(Info("plane_prior", "!--no-plane-prior", "search the full disparity range in every pixel (classical SGBM)"),
           WHVS_FIELD(plane_prior))
      .Add(Info("match_focus", "!--no-match-focus", "do not blur the sharper view to the other's focus"),
           WHVS_FIELD(match_focus));
}

// The sea plane and the grid.
void AddPlaneAndGrid(Table& t) {
  t.Add(Info("plane", "--plane",
             "sea plane: sequence (fixed platform, default), frame (moving platform: ship) or auto"),
        WHVS_FIELD(plane_mode))
      .Add(Info("plane_agreement_deg", "",
                "deg: plane auto is sequence when the per-frame normals lie within this of their mean"),
           WHVS_FIELD(plane_agreement_deg))
      .Add(Info("max_plane_tilt_deg", "",
                "deg: a frame's plane further than this from the others is left out of the mean"),
           WHVS_FIELD(max_plane_tilt_deg))
      .AddList(
          Info("fixed_plane", "",
               "nx ny nz d: the sea plane n . x + d = 0 (cam0 frame) of every frame, not fitted; overrides plane "
               "(empty = fitted)"),
          0,
          [](const ReconstructOptions& o) {
            if (!o.fixed_plane) return std::vector<double>();
            const Plane& p = *o.fixed_plane;
            return std::vector<double>{p.n.x(), p.n.y(), p.n.z(), p.d};
          },
          [](ReconstructOptions& o, const std::vector<double>& v) {
            WHVS_CHECK(v.empty() || v.size() == 4, "fixed_plane: expected nx ny nz d (4 values), got ", v.size());
            if (v.empty()) {
              o.fixed_plane.reset();
              return;
            }
            Plane p;
            p.n = Eigen::Vector3d(v[0], v[1], v[2]);
            p.d = v[3];
            o.fixed_plane = p;
          })
      .Add(Info("grid_dx", "--grid-dx", "grid spacing (m or baseline units)"), WHVS_FIELD(grid_dx))
      .Add(Info("grid_min_points", "--grid-min-points",
                "the default grid ends in range (X) where its cells get fewer points per frame than this on "
                "average (0 = no cut)"),
           WHVS_FIELD(grid_min_points))
      .AddList(Info("grid", "--grid",
                    "grid extents X_MIN X_MAX Y_MIN Y_MAX (default: around the points of up to 12 frames)"),
               4,
               [](const ReconstructOptions& o) {
                 return std::vector<double>{o.grid_x_min, o.grid_x_max, o.grid_y_min, o.grid_y_max};
               },
               [](ReconstructOptions& o, const std::vector<double>& v) {
                 if (v.size() != 4) return;  // the command line and ApplyKwargs give 4
                 o.grid_x_min = v[0], o.grid_x_max = v[1], o.grid_y_min = v[2], o.grid_y_max = v[3];
               })
      .Add(Info("grid_like", "--grid-like", "take the grid from this eta.nc (e.g. synthetic ground truth)"),
           WHVS_FIELD(grid_like))
      .Add(Info("interpolator", "--interpolator", "gridding: mean, idw or linear"), WHVS_FIELD(gridding.interpolator))
      .Add(Info("gridding_radius", "", "gridding idw: m, the points within this of a node (<= 0: 1.5 dx)"),
           WHVS_FIELD(gridding.radius))
      .Add(Info("gridding_min_points", "", "gridding: the fewest points of a cell (mean) or radius (idw)"),
           WHVS_FIELD(gridding.min_points))
      .Add(Info("gridding_max_fill", "", "gridding: holes up to this many cells wide are filled (linear: 2 when 0)"),
           WHVS_FIELD(gridding.max_fill))
      .Add(Info("gridding_idw_power", "", "gridding idw: weights 1 / distance^power"), WHVS_FIELD(gridding.idw_power));
}

// The masks of occluders and how the pipeline uses them.
void AddMasks(Table& t) {
  t.Add(Info("mask0", "--mask,--mask0", "cam0 mask image (0 = not sea: ship, railing), raw geometry"),
        WHVS_FIELD(mask))
      .Add(Info("mask1", "--mask1", "cam1 mask image (0 = not sea), raw geometry"), WHVS_FIELD(mask1))
      .Add(Info("mask_fill", "--mask-fill",
                "whvs: the network sees masked pixels as a smooth fill of their surroundings, not as they are (with "
                "--mask-cross-fill, the other view's pixel first; with --mask-paint-radius > 0, regions that wide "
                "painted --mask-paint-dn)"),
           WHVS_FIELD(mask_fill))
      .Add(Info("mask_paint_radius", "--mask-paint-radius",
                "with --mask-fill: px; masked regions holding a disk this wide are painted (0 = none)"),
           WHVS_FIELD(mask_paint_radius))
      .Add(Info("mask_drop_margin", "--mask-drop-margin",
                "px: also drop disparities within this of a masked region that holds a disk this wide (left view; "
                "right view: where the match lands); speckles keep no margin (0 = none)"),
           WHVS_FIELD(mask_drop_margin))
      .Add(Info("mask_cross_fill", "--mask-cross-fill",
                "with --mask-fill: a masked pixel whose match by the frame's sea-plane guess is visible in the other "
                "view shows that view's pixel (the rest is filled or painted)"),
           WHVS_FIELD(mask_cross_fill))
      .Add(Info("mask_paint_dn", "--mask-paint-dn",
                "with --mask-fill: the grey painted (WHVS-Net is trained with occluders of DN 160-255)"),
           WHVS_FIELD(mask_paint_dn))
      .Add(Info("auto_mask", "!--no-auto-mask",
                "no automatic sea mask (still pixels and blocks standing off the sea plane are then kept; user "
                "masks still apply)"),
           WHVS_FIELD(auto_mask))
      .Add(Info("motion_window", "", "automatic mask: px, window of the temporal correlation (0 = image width / 80)"),
           WHVS_FIELD(motion_window))
      .Add(Info("still_zncc", "",
                "automatic mask: pixels whose local correlation with the frames motion_gap before and after is at least "
                "this are still (not sea)"),
           WHVS_FIELD(still_zncc))
      .Add(Info("motion_gap", "",
                "automatic mask: s, the motion cue compares a frame with the nearest frames this far before and after "
                "(none that far: no motion cue)"),
           WHVS_FIELD(motion_gap))
      .Add(Info("off_sea_block", "", "automatic mask: px, blocks judged by their median elevation (0 = width / 128)"),
           WHVS_FIELD(off_sea.block))
      .Add(Info("off_sea_block_sigmas", "",
                "automatic mask: a block whose median |Z| exceeds this many robust sigma of the sea is not sea"),
           WHVS_FIELD(off_sea.block_sigmas))
      .Add(Info("off_sea_point_sigmas", "", "a point whose |Z| exceeds this many robust sigma of the sea is dropped"),
           WHVS_FIELD(off_sea.point_sigmas))
      .Add(Info("off_sea_min_block_points", "", "automatic mask: blocks with fewer points are judged point by point"),
           WHVS_FIELD(off_sea.min_block_points))
      .Add(Info("max_height_error", "--max-height-error",
                "pixels where one pixel of disparity is a height error above this fraction of the cameras' height "
                "(sea-plane disparity < 1 / this) give no points and bound the grid (0 = no limit)"),
           WHVS_FIELD(max_height_error));
}

// Disparities to points: the region, the filters, the outlier removal and the plane fit.
void AddPoints(Table& t) {
  t.AddList(Info("region", "--region",
                 "reconstruction region U0 V0 U1 V1 of the rectified reference image, px (default: the paper's, "
                 "scaled)"),
            4,
            [](const ReconstructOptions& o) {
              const cv::Rect& r = o.triangulation.region;
              return std::vector<double>{double(r.x), double(r.y), double(r.x + r.width), double(r.y + r.height)};
            },
            [](ReconstructOptions& o, const std::vector<double>& v) {
              if (v.size() != 4) return;  // the command line and ApplyKwargs give 4
              for (double x : v)
                WHVS_CHECK(std::isfinite(x) && x == std::floor(x) && std::fabs(x) < 1e9,
                           "--region (region): expected U0 V0 U1 V1 in whole pixels, got ", x);
              const int u0 = int(v[0]), v0 = int(v[1]), u1 = int(v[2]), v1 = int(v[3]);
              o.triangulation.region = cv::Rect(u0, v0, u1 - u0, v1 - v0);
            })
      .Add(Info("stride", "--stride", "use every STRIDE-th pixel"), WHVS_FIELD(triangulation.stride))
      .Add(Info("min_ray_angle_deg", "", "deg: points whose two rays meet at less are dropped"),
           WHVS_FIELD(triangulation.min_ray_angle_deg))
      .Add(Info("saturation_dn", "", "pixels whose left intensity is at least this are dropped (glare; >= 256: off)"),
           WHVS_FIELD(triangulation.saturation_dn))
      .Add(Info("max_range", "--max-range",
                "points farther than this from cam0 are dropped, so the grid stops there (m or baseline units; 0 = "
                "no limit)"),
           WHVS_FIELD(triangulation.max_range))
      .Add(Info("max_depth_gap", "", "outliers: neighbours whose depths differ by less than this fraction are joined"),
           WHVS_FIELD(outliers.max_depth_gap))
      .Add(Info("min_component_fraction", "",
                "outliers: components holding this fraction of the points are kept besides the largest"),
           WHVS_FIELD(outliers.min_component_fraction))
      .Add(Info("plane_fit_ransac_iterations", "", "plane fit: RANSAC iterations"),
           WHVS_FIELD(plane_fit.ransac_iterations))
      .Add(Info("plane_fit_inlier_threshold", "",
                "plane fit: inlier distance (<= 0: 3x a robust scale of a first fit's residuals)"),
           WHVS_FIELD(plane_fit.inlier_threshold))
      .Add(Info("plane_fit_max_points", "", "plane fit: random subsample of at most this many points"),
           WHVS_FIELD(plane_fit.max_points))
      .Add(Info("plane_fit_seed", "", "plane fit: the seed of RANSAC's samples"), WHVS_FIELD(plane_fit.seed))
      .Add(Info("plane_fit_refine_iterations", "", "plane fit: reweighted least-squares (Tukey) rounds after RANSAC"),
           WHVS_FIELD(plane_fit.refine_iterations))
      .Add(Info("uncertainty_scale", "--uncertainty-scale",
                "eta_std: the calibration factor of the disparity uncertainty model (0 = the method's calibrated "
                "value; docs/methods.md, Uncertainty of eta)"),
           WHVS_FIELD(uncertainty_scale))
      .Add(Info("uncertainty_window", "",
                "eta_std: px (odd), the window of the disparity error model and the errors' correlation length"),
           WHVS_FIELD(check.window))
      .Add(Info("uncertainty_map_noise_weight", "",
                "eta_std: the weight of the disparity map's own noise in its uncertainty (0: the texture test alone)"),
           WHVS_FIELD(check.map_noise_weight))
      .Add(Info("uncertainty_map_noise_lag", "", "eta_std: px, the lag of the second differences of the map's noise"),
           WHVS_FIELD(check.map_noise_lag))
      .Add(Info("texture_sigma", "", "photometric check: px, the blur removed to keep the views' fine texture"),
           WHVS_FIELD(check.texture_sigma))
      .Add(Info("zncc_window", "", "photometric check: px (odd), the window of the fine-texture ZNCC"),
           WHVS_FIELD(check.zncc_window))
      .Add(Info("left_right_every", "--left-right-every",
                "left-right check: every Nth frame's method is run once more with the right view as reference "
                "(mirrored pair) and the maps compared (summary.json \"left_right\"; 0 = off)"),
           WHVS_FIELD(left_right_every));
}

// The self-calibration of the extrinsics (geometry/self_calibration.h); its baseline is --baseline.
void AddSelfCalibration(Table& t) {
  const std::string p = "self_calibration_";
  t.Add(Info(p + "max_features", "", "self-calibration: features per image"),
        WHVS_FIELD(self_calibration.max_features))
      .Add(Info(p + "ransac_threshold_px", "", "self-calibration: px, the Sampson distance of an inlier"),
           WHVS_FIELD(self_calibration.ransac_threshold_px))
      .Add(Info(p + "min_inliers", "", "self-calibration: fewer inliers are an error"),
           WHVS_FIELD(self_calibration.min_inliers))
      .Add(Info(p + "detector", "", "self-calibration: sift or akaze"), WHVS_FIELD(self_calibration.detector))
      .Add(Info(p + "sift_contrast_threshold", "", "self-calibration: the SIFT DoG contrast threshold"),
           WHVS_FIELD(self_calibration.sift_contrast_threshold))
      .Add(Info(p + "ratio", "", "self-calibration: Lowe's ratio test"), WHVS_FIELD(self_calibration.ratio))
      .Add(Info(p + "grid", "", "self-calibration: keypoints spread over grid x grid cells"),
           WHVS_FIELD(self_calibration.grid))
      .Add(Info(p + "robust", "", "self-calibration: the essential matrix by ransac or usac"),
           WHVS_FIELD(self_calibration.robust))
      .Add(Info(p + "ransac_iterations", "", "self-calibration: at most this many RANSAC iterations"),
           WHVS_FIELD(self_calibration.ransac_iterations))
      .Add(Info(p + "min_parallax_deg", "", "self-calibration: deg, inliers whose rays meet at less are at infinity"),
           WHVS_FIELD(self_calibration.min_parallax_deg))
      .Add(Info(p + "auto_mask", "", "self-calibration: also mask dark and textureless regions"),
           WHVS_FIELD(self_calibration.auto_mask))
      .Add(Info(p + "clahe_clip", "", "self-calibration: > 0, CLAHE with this clip limit before detection"),
           WHVS_FIELD(self_calibration.clahe_clip))
      .Add(Info(p + "guided_matching", "", "self-calibration: re-match along the estimate's epipolar lines"),
           WHVS_FIELD(self_calibration.guided_matching))
      .Add(Info(p + "guided_ratio", "", "self-calibration: Lowe's ratio among the epipolar band's candidates"),
           WHVS_FIELD(self_calibration.guided_ratio))
      .Add(Info(p + "guided_passes", "", "self-calibration: guided matching and refinement rounds"),
           WHVS_FIELD(self_calibration.guided_passes))
      .Add(Info(p + "first_pass_features", "", "self-calibration: with guided matching, keypoints matched first"),
           WHVS_FIELD(self_calibration.first_pass_features))
      .Add(Info(p + "lk_window", "", "self-calibration: px, the Lucas-Kanade window of the guided matches (0 = off)"),
           WHVS_FIELD(self_calibration.lk_window))
      .Add(Info(p + "lk_max_error_px", "", "self-calibration: px, the largest Lucas-Kanade forward-backward error"),
           WHVS_FIELD(self_calibration.lk_max_error_px))
      .Add(Info(p + "lk_blur_sigma", "", "self-calibration: px, the Gaussian blur of both images for Lucas-Kanade"),
           WHVS_FIELD(self_calibration.lk_blur_sigma));
}

// What is written besides eta.nc, and how the run goes.
void AddOutputs(Table& t) {
  t.Add(Info("write_disparity", "--write-disparity", "write per-frame PFM disparities"), WHVS_FIELD(write_disparity))
      .Add(Info("write_ply", "--write-ply", "write per-frame PLY point clouds (sea frame)"), WHVS_FIELD(write_ply))
      .Add(Info("write_rectified", "--write-rectified", "write the per-frame rectified pair (PNG, left = reference)"),
           WHVS_FIELD(write_rectified))
      .Add(Info("write_masks", "--write-masks",
                "write the per-frame sea masks (masks/camK/NNNNNN.png in the reference camera's raw geometry: 255 "
                "sea, 0 not sea, 128 not judged)"),
           WHVS_FIELD(write_masks))
      .Add(Info("wass_compat", "--wass-compat",
                "eta.nc also follows WASS's gridded layout (X_grid, Y_grid, Z in mm, scale, meta group) for "
                "wassncplot/wasspost"),
           WHVS_FIELD(wass_compat))
      .Add(Info("fail_on_bad_frame", "--fail-on-bad-frame", "stop at the first bad frame (default: NaN frame)"),
           WHVS_FIELD(fail_on_bad_frame))
      .Add(Info("threads", "--threads", "worker threads (0 = all cores)", false), WHVS_FIELD(threads));
}

Table MakeReconstructOptionTable() {
  Table t;
  AddRunAndFrames(t);
  AddDisparity(t);
  AddPlaneAndGrid(t);
  AddMasks(t);
  AddPoints(t);
  AddSelfCalibration(t);
  AddOutputs(t);
  return t;
}

}  // namespace

const OptionTable<ReconstructOptions>& ReconstructOptionTable() {
  static const Table table = MakeReconstructOptionTable();
  return table;
}

nlohmann::json ReconstructSettingsJson(const ReconstructOptions& o) {
  nlohmann::json j = OptionsJson(ReconstructOptionTable(), o);
  j["disparity_identity"] = FindDisparityMethod(o.disparity.method).run_identity(o.disparity);
  return j;
}

}  // namespace whvs
