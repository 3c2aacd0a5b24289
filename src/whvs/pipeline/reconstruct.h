// `whvs reconstruct`: stereo images -> eta(X, Y, t) NetCDF (the classical pipeline and the
// frame around every disparity estimator).
//
// Per frame: read the pair -> undistort + rectify -> disparity (DisparityEstimator) ->
// triangulate (ray-angle, saturation and mask filters) -> outlier removal (largest
// depth-connected components) -> mean sea plane (RANSAC + IRLS) -> sea frame -> grid.
// The sea plane: "sequence" (default; fixed platforms, piers: the paper's reference plane
// Z = 0) uses the average of the per-frame planes of a calibration pass over up to 12
// frames spread through the record; "frame" fits one per frame (moving platforms: ships,
// buoys); "auto" picks "sequence" when those planes agree within plane_agreement_deg, else
// "frame". A single frame's plane is tilted by the waves themselves (measured: 0.4 deg for
// A1 over a 22 m x 20 m footprint, less than two peak wavelengths), so per-frame planes
// remove part of the long waves' slope; on a fixed rig always average.
// The choice is printed and recorded in the output.
// Without ext_R.xml/ext_T.xml the extrinsics are self-calibrated from the images first and
// written to OUT/config (lengths in baseline units unless --baseline is given).
//
// Resumable, and frame-parallel under MPI (pipeline/frame_store.h has the on-disk layout):
// the run works in OUT.partial; every finished frame is a checksummed record there, so a run
// killed at any moment and started again with the same options continues where it stopped
// (frames already recorded are not recomputed) and writes the same eta.nc; the setup
// (self-calibrated extrinsics, disparity search range, calibration-pass planes, mean plane,
// grid) is stored exactly and reused. A restart with other options or inputs is refused
// (--restart or --overwrite discard the interrupted run). Under mpirun each rank takes a
// contiguous block of frames (SplitFrames), rank 0 computes the setup and broadcasts it,
// and, once all ranks are done, assembles eta.nc from the records: the same file as one
// process writes. Bad frames (unreadable or missing image, failed plane, no points) are NaN
// frames with a failure code (eta.nc `failure`) and their reason (summary.json).
//
// Output folder OUT (written as OUT.partial, renamed when complete):
//   eta.nc          eta(time, y, x) in m (or baseline units), CF-1.8; per-frame plane,
//                   valid fraction and status; global attributes with method, fps, baseline,
//                   calibration, sea_from_cam0 (--wass-compat: plus WASS's gridded.nc layout,
//                   pipeline/wass_compat.h)
//   planes.txt      per-frame plane n . x + d = 0 in cam0 coordinates, and the one used
//   config/         the calibration used (self-calibrated extrinsics included)
//   disparity/      per-frame PFM disparities of the rectified left image (--write-disparity)
//   disparity_sigma/  with --write-disparity: their 1-sigma uncertainty, px (stereo/disparity_check.h)
//   points/         per-frame PLY point clouds in the sea frame (--write-ply)
//   rectified/      per-frame rectified pair, left/ and right/ (--write-rectified); left is
//                   the reference image of the disparities (cam1 when cam1 is on the left);
//                   mask/: 255 where the left pixel comes from inside the raw image and is
//                   outside the masks; the pairs `whvs train --unlabeled` learns from
//   summary.json    timings per stage, valid fractions, planes, frame errors
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "whvs/geometry/gridding.h"
#include "whvs/geometry/plane.h"
#include "whvs/geometry/point_cloud.h"
#include "whvs/geometry/sea_mask.h"
#include "whvs/geometry/self_calibration.h"
#include "whvs/io/sequence.h"
#include "whvs/pipeline/frame_store.h"
#include "whvs/stereo/disparity_check.h"
#include "whvs/stereo/disparity_estimator.h"

namespace whvs {

struct ReconstructOptions {
  std::filesystem::path input;          // sequence folder (WASS or plain layout)
  std::filesystem::path out;            // output folder (must not exist unless overwrite)
  bool overwrite = false;               // replace an existing OUT; also discards an OUT.partial of other options
  bool restart = false;                 // discard an interrupted run in OUT.partial instead of resuming it
  int stop_after_frames = 0;            // test hook: SIGKILL this process after computing N frames (0: off)
  SequenceOptions sequence;             // frame selection, fps, config override
  DisparityOptions disparity;           // method and its settings (range: auto when unset)
  bool plane_prior = true;              // search disparities about the sea plane's (stereo/plane_prior.h);
                                        // off, or an explicit disparity range: full search
  bool match_focus = true;              // blur the sharper view to the focus of the other (MatchFocus)
  TriangulationOptions triangulation;   // region (empty: paper region scaled to the image), filters
  OutlierOptions outliers;
  PlaneFitOptions plane_fit;
  std::string plane_mode = "sequence";  // sequence | frame | auto
  double plane_agreement_deg = 0.75;    // auto: max angle of per-frame normals from their mean
  double max_plane_tilt_deg = 5.0;      // a frame's plane further than this from the others is
                                        // not trusted (left out of the mean; mean used instead)
  std::optional<Plane> fixed_plane;     // the sea plane (cam0 frame) of every frame, not fitted (a fixed
                                        // rig's plane calibrated once, e.g. on a clean record); overrides plane_mode
  SelfCalibrationOptions self_calibration;
  double baseline = 0;                  // m; rescales a unit-length (self-calibrated) T
  // Grid: spacing and extents in the sea frame; extents all zero = around the points of
  // the calibration-pass frames (each in its own sea frame). grid_like: take x, y (and spacing) from an existing eta.nc (e.g. ground truth).
  double grid_dx = 0.1;
  double grid_min_points = 1.0;         // the grid ends where its cells get fewer points per frame (0: no cut)
  double grid_x_min = 0, grid_x_max = 0, grid_y_min = 0, grid_y_max = 0;
  std::filesystem::path grid_like;
  GriddingOptions gridding;
  // The photometric check of each disparity map and its uncertainty (stereo/disparity_check.h):
  // eta.nc's eta_std, summary.json's "photometric".
  DisparityCheckOptions check;         // check.scale: set from uncertainty_scale
  double uncertainty_scale = 0;         // the calibration of eta_std; 0 = the method's (disparity_method.h)
  // The left-right check (stereo/left_right_check.h) on the frames at positions 0, N, 2N, ...:
  // the method once more on the mirrored pair, summary.json's "left_right"; 0 = off. It costs one
  // more disparity map per frame checked.
  int left_right_every = 10;
  std::filesystem::path mask;           // optional cam0 mask image (0 = not sea), raw geometry
  std::filesystem::path mask1;          // optional cam1 mask image, raw geometry: a left pixel whose
                                        // match lands there is dropped (and no features there)
  bool mask_fill = false;               // whvs: the network sees masked pixels prepared, not as they
                                        // are (stereo/photometric.h PrepareMaskedPixels): a smooth
                                        // fill, and with mask_paint_radius > 0 the regions holding a
                                        // disk of that radius painted mask_paint_dn (as trained)
  int mask_paint_radius = 0;            // px; 0 = the smooth fill everywhere
  int mask_paint_dn = 235;
  int mask_drop_margin = 0;             // px: disparities within this of a masked region at least
                                        // 2 x this wide (left view; right view: the match) are dropped
                                        // too (stereo/photometric.h GrowLargeMaskedRegions)
  bool mask_cross_fill = false;         // with mask_fill: masked pixels whose sea-plane match the other
                                        // view keeps take that view's pixel first
                                        // (stereo/plane_prior.h CrossFillMaskedPixels)
  // The automatic sea mask (geometry/sea_mask.h): still pixels (the sea moves) and blocks that
  // stand off the sea plane are not sea; user masks are honoured as well.
  bool auto_mask = true;
  int motion_window = 0;                // px, window of the temporal correlation (0: image width / 80, odd)
  double still_zncc = 0.8;              // pixels that correlate at least this with both neighbours are still
  double motion_gap = 0.5;              // s: the neighbours are the nearest frames at least this far in time
                                        // (near the record's ends: the farthest, if at least half as far)
  OffSeaOptions off_sea;                // block 0: image width / 128
  // The range the stereo resolves: pixels whose sea-plane disparity d_p < 1 / max_height_error
  // (one pixel of disparity = a height error of more than this fraction of the cameras'
  // height above the sea) give no points, so the grid stops there. 0 = no limit.
  double max_height_error = 0.03;
  bool write_masks = false;             // masks/camK/NNNNNN.png: the sea mask, reference camera's raw geometry
  bool write_disparity = false;
  bool write_ply = false;
  bool write_rectified = false;         // rectified/left, rectified/right PNGs (left = reference camera)
  bool wass_compat = false;             // eta.nc also holds WASS's gridded layout (X_grid, Y_grid, Z in mm,
                                        // scale, meta group; see wass_compat.h) for wassncplot/wasspost
  bool fail_on_bad_frame = false;       // default: a bad frame becomes a NaN frame + warning
  int threads = 0;
  void Check() const;
};

// The run's photometric check: check with the scale of uncertainty_scale or, when 0, the method's.
DisparityCheckOptions ResolvedCheckOptions(const ReconstructOptions& options);

struct ReconstructSummary {
  std::string method, plane_mode;
  bool self_calibrated = false;
  double baseline = 0;                  // |T| used
  std::string length_unit;              // "m" or "baseline"
  Plane mean_plane;                     // mean of the trusted calibration-pass planes (cam0 frame)
  std::vector<FrameReport> frames;
  // Mean seconds per frame of each stage (t_rectify includes reading the images).
  double t_rectify = 0, t_disparity = 0, t_triangulate = 0, t_plane = 0, t_grid = 0;
  double t_left_right = 0;              // the left-right check, per frame of the record
  double seconds = 0;
  std::string Format() const;
};

// Under MPI (core/parallel.h) every rank calls it with the same options; rank 0 returns the
// summary of the whole record, the other ranks one without frames.
ReconstructSummary RunReconstruct(const ReconstructOptions& options);

}  // namespace whvs
