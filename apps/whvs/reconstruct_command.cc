#include <algorithm>
#include <cstdio>
#include <cstdlib>

#include "commands.h"
#include "whvs/core/logging.h"
#include "whvs/core/parallel.h"
#include "whvs/pipeline/reconstruct.h"

namespace whvs::cli {

void setup_reconstruct(CLI::App& app, ReconstructCommand& c) {
  auto& o = c.options;
  app.add_option("input", o.input, "sequence folder: WASS layout (input/cam0, input/cam1, config/) or cam0/, cam1/, config/")
      ->required();
  app.add_option("--out,-o", o.out, "output folder (must not exist)")->required();
  app.add_flag("--overwrite", o.overwrite, "replace an existing output folder (and discard an interrupted run of other options)");
  app.add_flag("--restart", o.restart,
               "discard an interrupted run in OUT.partial and start afresh (default: resume it when its options match)");
  app.add_option("--stop-after-frames", o.stop_after_frames, "test hook: kill this process after N frames")
      ->group("");  // hidden
  app.add_option("--method", o.disparity.method,
                 "disparity method: sgbm, bm, whvs (WHVS-Net; builds with libtorch)")->capture_default_str();
  app.add_option("--model", o.disparity.model, "whvs: weights file (default: $WHVS_MODEL or the shipped models/whvsnet.pt)");
  app.add_option("--device", o.disparity.device, "whvs: cpu or cuda")->capture_default_str();
  app.add_option("--precision", o.disparity.precision,
                 "whvs: convolutions in fp32 or bf16 (bfloat16, CPU); auto = bf16 where the CPU has AVX512-BF16")
      ->capture_default_str();
  app.add_flag("!--no-temporal", o.disparity.temporal, "whvs: no temporal fusion of t-1, t, t+1 (Eqs. 15-16)");
  app.add_option("--strip-rows", o.disparity.strip_rows, "whvs: rows per network pass")->capture_default_str();
  app.add_flag("!--no-left-context", o.disparity.left_context,
               "whvs: the network's window starts at the region's left edge, not left of it");
  app.add_option("--candidate-window", o.disparity.candidate_window,
                 "whvs: px; the correlation's candidates only within this of the sea-plane disparity (0 = the whole "
                 "search window)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_flag("!--no-mask-key-prior", o.disparity.key_prior,
               "whvs with masks: masked pixels are no attention keys, rather than keys with the sea-plane disparity "
               "as cue");
  app.add_option("--strip-overlap", o.disparity.strip_overlap,
                 "whvs: rows shared by neighbouring strips (each row is taken from the strip where it is "
                 "furthest from an edge)")
      ->capture_default_str();
  app.add_option("--fps", o.sequence.fps, "frame rate when file names carry no timestamps");
  app.add_option("--first", o.sequence.first, "first frame")->capture_default_str();
  app.add_option("--count", o.sequence.count, "number of frames (-1 = all)")->capture_default_str();
  app.add_option("--step", o.sequence.step, "use every STEP-th frame")->capture_default_str();
  app.add_option("--config", o.sequence.config_dir, "calibration folder (default INPUT/config)");
  app.add_option("--baseline", o.baseline, "baseline in metres (rescales a unit-length, self-calibrated T)");
  app.add_option("--min-disparity", o.disparity.min_disparity, "disparity search start, px (with --num-disparities)");
  app.add_option("--num-disparities", o.disparity.num_disparities,
                 "disparity search width, px (default: from sparse matches)");
  app.add_option("--block-size", o.disparity.block_size, "matching window, px")->capture_default_str();
  app.add_flag("!--no-plane-prior", o.plane_prior, "search the full disparity range in every pixel (classical SGBM)");
  app.add_flag("!--no-match-focus", o.match_focus, "do not blur the sharper view to the other's focus");
  app.add_option("--lr-check", o.disparity.disp12_max_diff,
                 "left-right consistency tolerance, px (SGBM/BM disp12MaxDiff; < 0 off)")->capture_default_str();
  app.add_option("--speckle-window", o.disparity.speckle_window, "speckle filter window, px (0 off)")
      ->capture_default_str();
  app.add_flag("--clahe", o.disparity.clahe, "contrast-limited histogram equalization before matching");
  app.add_option("--plane", o.plane_mode, "sea plane: sequence (fixed platform, default), frame (moving platform: ship) or auto")
      ->capture_default_str();
  app.add_option("--grid-dx", o.grid_dx, "grid spacing (m or baseline units)")->capture_default_str();
  app.add_option("--grid", c.grid, "grid extents X_MIN X_MAX Y_MIN Y_MAX (default: around the points of up to 12 frames)")
      ->expected(4);
  app.add_option("--grid-like", o.grid_like, "take the grid from this eta.nc (e.g. synthetic ground truth)");
  app.add_option("--interpolator", o.gridding.interpolator, "gridding: mean, idw or linear")->capture_default_str();
  app.add_option("--mask,--mask0", o.mask, "cam0 mask image (0 = not sea: ship, railing), raw geometry");
  app.add_option("--mask1", o.mask1, "cam1 mask image (0 = not sea), raw geometry");
  app.add_flag("--mask-fill", o.mask_fill,
               "whvs: the network sees masked pixels as a smooth fill of their surroundings, not as they are "
               "(with --mask-cross-fill, the other view's pixel first; with --mask-paint-radius > 0, regions that "
               "wide painted --mask-paint-dn)");
  app.add_option("--mask-paint-radius", o.mask_paint_radius,
                 "with --mask-fill: px; masked regions holding a disk this wide are painted (0 = none)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--mask-drop-margin", o.mask_drop_margin,
                 "px: also drop disparities within this of a masked region that holds a disk this wide (left "
                 "view; right view: where the match lands); speckles keep no margin (0 = none)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--mask-cross-fill", o.mask_cross_fill,
               "with --mask-fill: a masked pixel whose match by the frame's sea-plane guess is visible in the other "
               "view shows that view's pixel (the rest is filled or painted)");
  app.add_option("--mask-paint-dn", o.mask_paint_dn,
                 "with --mask-fill: the grey painted (WHVS-Net is trained with occluders of DN 160-255)")
      ->capture_default_str()
      ->check(CLI::Range(0, 255));
  app.add_option("--region", c.region,
                 "reconstruction region U0 V0 U1 V1 of the rectified reference image, px (default: the paper's, scaled)")
      ->expected(4);
  app.add_option("--stride", o.triangulation.stride, "use every STRIDE-th pixel")->capture_default_str();
  app.add_flag("--write-disparity", o.write_disparity, "write per-frame PFM disparities");
  app.add_flag("--write-ply", o.write_ply, "write per-frame PLY point clouds (sea frame)");
  app.add_flag("--write-rectified", o.write_rectified, "write the per-frame rectified pair (PNG, left = reference)");
  app.add_flag("--wass-compat", o.wass_compat,
               "eta.nc also follows WASS's gridded layout (X_grid, Y_grid, Z in mm, scale, meta group) for wassncplot/wasspost");
  app.add_flag("--fail-on-bad-frame", o.fail_on_bad_frame, "stop at the first bad frame (default: NaN frame)");
  app.add_option("--threads", o.threads, "worker threads (0 = all cores)")->capture_default_str();
  app.add_flag("--quiet,-q", c.quiet, "no progress output");
  RecordGivenOptions(app, c.given);
}

namespace {

// The command line's values, each against its range (message naming the flag), and the
// options that the other options given make do nothing: value options are refused (the run
// would not be what was asked), --no-X flags of a method that never does X are warned of.
void CheckReconstructCommand(const ReconstructCommand& c, bool warn) {
  const ReconstructOptions& o = c.options;
  const DisparityOptions& d = o.disparity;
  const GivenOptions& given = c.given;
  const std::vector<std::string> methods = DisparityEstimator::Methods();
  std::string known;
  for (const std::string& m : methods) known += (known.empty() ? "" : ", ") + m;
  WHVS_CHECK(std::find(methods.begin(), methods.end(), d.method) != methods.end(), "--method: expected one of ", known,
             " (this build), got '", d.method, "'");
  const bool whvs = d.method == "whvs";

  // Frames and geometry.
  if (given("--fps")) CheckValue("--fps", o.sequence.fps, o.sequence.fps > 0, "a finite frame rate > 0 Hz");
  WHVS_CHECK(o.sequence.first >= 0, "--first: must be a frame index >= 0, got ", o.sequence.first);
  WHVS_CHECK(o.sequence.count == -1 || o.sequence.count >= 1, "--count: must be >= 1 (or -1 = all), got ",
             o.sequence.count);
  WHVS_CHECK(o.sequence.step >= 1, "--step: must be >= 1, got ", o.sequence.step);
  if (given("--baseline")) CheckValue("--baseline", o.baseline, o.baseline > 0, "a finite length > 0 m");
  WHVS_CHECK(o.triangulation.stride >= 1, "--stride: must be >= 1 px, got ", o.triangulation.stride);
  if (!c.grid.empty()) {
    WHVS_CHECK(c.grid.size() == 4, "--grid: expected 4 values X_MIN X_MAX Y_MIN Y_MAX, got ", c.grid.size());
    for (double v : c.grid) CheckValue("--grid", v, true, "4 finite extents X_MIN X_MAX Y_MIN Y_MAX");
    WHVS_CHECK(c.grid[0] < c.grid[1] && c.grid[2] < c.grid[3], "--grid: expected X_MIN < X_MAX and Y_MIN < Y_MAX, got ",
               c.grid[0], " ", c.grid[1], " ", c.grid[2], " ", c.grid[3]);
  }
  const bool grid_like = !o.grid_like.empty();
  RefuseUnused(given, "--grid", grid_like, "--grid-like takes the grid (extents and spacing) from its file; give one of them");
  RefuseUnused(given, "--grid-dx", grid_like, "--grid-like takes the grid (extents and spacing) from its file; give one of them");
  if (!c.region.empty()) {
    const std::vector<int>& r = c.region;
    std::string got;
    for (int v : r) got += (got.empty() ? "" : " ") + std::to_string(v);
    WHVS_CHECK(r.size() == 4 && r[0] >= 0 && r[1] >= 0 && r[2] > r[0] && r[3] > r[1],
               "--region: expected U0 V0 U1 V1 (px of the rectified reference image) with 0 <= U0 < U1 and "
               "0 <= V0 < V1 (a region of non-zero width and height), got ", got);
  }
  WHVS_CHECK(o.gridding.interpolator == "mean" || o.gridding.interpolator == "idw" || o.gridding.interpolator == "linear",
             "--interpolator: expected mean, idw or linear, got '", o.gridding.interpolator, "'");

  // The disparity search.
  if (given("--num-disparities"))
    WHVS_CHECK(d.num_disparities >= 1 && d.num_disparities <= 4096,
               "--num-disparities: must be a search width in [1, 4096] px, got ", d.num_disparities);
  WHVS_CHECK(!given("--min-disparity") || given("--num-disparities"),
             "--min-disparity: needs --num-disparities (the search is [MIN, MIN + NUM) px; without "
             "--num-disparities it is chosen from the images and --min-disparity would do nothing)");
  WHVS_CHECK(std::abs(d.min_disparity) <= 100000, "--min-disparity: must be in [-100000, 100000] px, got ",
             d.min_disparity);

  // SGBM / BM options: WHVS-Net does not use them.
  const std::string not_whvs = "an SGBM/BM option; --method whvs does not use it (leave it out or use --method sgbm/bm)";
  RefuseUnused(given, "--block-size", whvs, not_whvs);
  RefuseUnused(given, "--lr-check", whvs, not_whvs);
  RefuseUnused(given, "--speckle-window", whvs, not_whvs);
  RefuseUnused(given, "--clahe", whvs, not_whvs);
  if (warn) WarnUnused(given, "--no-plane-prior", whvs, "--method whvs never searches about the sea plane");
  if (!whvs) {
    const int min_block = d.method == "bm" ? 5 : 1;
    WHVS_CHECK(d.block_size >= min_block && d.block_size <= 255 && d.block_size % 2 == 1, "--block-size: must be odd and in [",
               min_block, ", 255] px for --method ", d.method, ", got ", d.block_size);
    WHVS_CHECK(d.speckle_window >= 0, "--speckle-window: must be >= 0 px (0 = off), got ", d.speckle_window);
  }

  // WHVS-Net options: SGBM and BM do not use them.
  const std::string only_whvs = "a WHVS-Net option; --method " + d.method + " does not use it (add --method whvs)";
  for (const char* flag : {"--model", "--device", "--precision", "--strip-rows", "--strip-overlap",
                           "--candidate-window", "--mask-fill"})
    RefuseUnused(given, flag, !whvs, only_whvs);
  if (warn)
    for (const char* flag : {"--no-temporal", "--no-left-context", "--no-mask-key-prior"})
      WarnUnused(given, flag, !whvs, "--method " + d.method + " has no network");
  if (whvs) {
    WHVS_CHECK(d.device == "cpu" || d.device == "cuda", "--device: expected cpu or cuda, got '", d.device, "'");
    WHVS_CHECK(d.precision == "auto" || d.precision == "fp32" || d.precision == "bf16",
               "--precision: expected auto, fp32 or bf16, got '", d.precision, "'");
    WHVS_CHECK(d.strip_rows >= 64, "--strip-rows: must be >= 64 rows, got ", d.strip_rows);
    WHVS_CHECK(d.strip_overlap >= 0 && 2 * d.strip_overlap < d.strip_rows,
               "--strip-overlap: must be >= 0 and less than half of --strip-rows (", d.strip_rows, "), got ",
               d.strip_overlap);
  }

  // Masks.
  const bool masks = !o.mask.empty() || !o.mask1.empty();
  RefuseUnused(given, "--mask-fill", !masks, "needs a mask (--mask and/or --mask1)");
  RefuseUnused(given, "--mask-drop-margin", !masks, "needs a mask (--mask and/or --mask1)");
  RefuseUnused(given, "--mask-paint-radius", !o.mask_fill, "needs --mask-fill");
  RefuseUnused(given, "--mask-paint-dn", !o.mask_fill, "needs --mask-fill");
}

}  // namespace

int run_reconstruct(ReconstructCommand& c) {
  if (c.quiet) SetLogLevel(LogLevel::kWarning);
  ProcessGroup& group = ProcessGroup::World();
  try {
    CheckReconstructCommand(c, group.rank() == 0);
    if (c.grid.size() == 4) {
      c.options.grid_x_min = c.grid[0], c.options.grid_x_max = c.grid[1];
      c.options.grid_y_min = c.grid[2], c.options.grid_y_max = c.grid[3];
    }
    if (c.region.size() == 4)
      c.options.triangulation.region =
          cv::Rect(c.region[0], c.region[1], c.region[2] - c.region[0], c.region[3] - c.region[1]);
    const ReconstructSummary s = RunReconstruct(c.options);
    if (group.rank() == 0)
      std::printf("whvs reconstruct: %s -> %s%s\n%s", c.options.input.c_str(), c.options.out.c_str(),
                  group.size() > 1 ? (" (" + std::to_string(group.size()) + " MPI ranks)").c_str() : "",
                  s.Format().c_str());
  } catch (const std::exception& e) {
    if (group.size() > 1) {
      // The other ranks may be waiting in a collective: end them all.
      std::fprintf(stderr, "whvs: error (rank %d of %d): %s\n", group.rank(), group.size(), e.what());
      std::fflush(stderr);
      group.Abort(1);
    }
    throw;
  }
  group.Finalize();
  return 0;
}

}  // namespace whvs::cli
