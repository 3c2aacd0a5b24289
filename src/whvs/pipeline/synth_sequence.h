// `whvs synth`: renders a synthetic stereo sequence of the sea with exact ground truth.
//
// Output folder (written as <out>.partial and renamed when complete; a killed run resumes from
// the frames it finished, and an MPI launch splits the frames among its ranks: the layout of
// <out>.partial in pipeline/synth_store.h):
//   scene.json                  the scene (reproduces the run with --scene)
//   config/                     WASS calibration: intrinsics_0{0,1}.xml, distortion_0{0,1}.xml,
//                               ext_R.xml, ext_T.xml (T in metres)
//   cam0/NNNNNN.png, cam1/...   raw (distorted) 8-bit images, frame N at t = N / fps
//   rectified/cam0/, cam1/      the rectified pair (cv::remap of the raw images)
//   gt/disparity/NNNNNN.pfm     exact disparity of the rectified left image, px (NaN invalid)
//   gt/valid/NNNNNN.png         its validity mask (255 = valid: cam0's first hit is the sea, in
//                               the near field, and cam1 sees that point; renderer.h)
//   gt/sea/cam0/NNNNNN.png      exact sea masks of the raw (distorted) images, 8-bit: 255 where
//   gt/sea/cam1/NNNNNN.png      the pixel's first hit is the sea surface, 0 where it is an object
//                               (scene.objects) or the sky; written for every frame of every
//                               scene with images (all 255 when the sea fills the view)
//   gt/eta.nc                   eta(time, y, x) on the sea-frame grid, m; valid(y, x) (with
//                               objects, not where an object hides the point on Z = 0 from cam0)
//   gt/velocity.nc              exact u, v, w (time, z, y, x), m s-1, at scene.velocity_depths,
//                               u_s, v_s, w_s (time, y, x) at z = eta and the truth's eta, of the
//                               waves in truth_band (attributes: the band, the unresolved shares,
//                               the theory: linear or second order)
//   gt/spectrum.json            the input spectrum S(f), Hs, Tp, direction, realized Hm0
//   masks/cam0/, cam1/          occlusion masks (when scene.occlusion.pattern != none)
//   preview/                    frame-0 previews (PNG) for a quick look (sea_000000.png: cam0
//                               with the pixels that do not see the sea tinted red)
#pragma once

#include <filesystem>
#include <string>

#include "whvs/synth/scene.h"

namespace whvs {

struct SynthOptions {
  Scene scene;                      // what to render
  int frames = 4;                   // number of stereo pairs
  double fps = 4.0;                 // frames per second
  double t0 = 0.0;                  // time of frame 0, s
  std::filesystem::path out;        // output folder (must not exist unless overwrite)
  bool overwrite = false;           // replace an existing output folder
  bool images = true;               // render the stereo pairs; false: ground-truth surface only
                                    // (gt/eta.nc, gt/velocity.nc, gt/spectrum.json), fast, for
                                    // long records (spectra, velocities)
  bool rectified = true;            // write the rectified pair
  bool ground_truth = true;         // write disparity, eta.nc, velocity.nc, spectrum.json
  bool velocity = true;             // write velocity.nc (needs ground_truth)
  // The waves of the velocity truth (gt/velocity.nc): "resolved" = the band the output grid
  // and frame rate resolve (waves/resolved_band.h), "full" = the whole synthesized sea.
  std::string truth_band = "resolved";
  bool preview = true;              // write preview PNGs
  int threads = 0;                  // OpenMP threads; 0 = all cores (shared among the ranks of a node)
  int stop_after_frames = 0;        // test hook: SIGKILL this process after rendering N frames (0: off)
  void Check() const;
};

struct SynthSummary {
  int frames = 0;
  int frames_resumed = 0;           // frames an earlier, interrupted run had finished
  int ranks = 1;                    // processes (MPI ranks) that rendered the frames
  double seconds = 0;               // wall time of the whole run
  double seconds_per_pair = 0;      // wall time per frame rendered by this run (rendering + ground truth)
  bool images = false, ground_truth = false;  // what the run wrote
  double realized_hm0 = 0;          // 4 sqrt(variance) of the synthesized surface, m (with ground truth)
  double disparity_min = 0, disparity_max = 0;  // over valid region pixels, px (images + ground truth)
  double valid_fraction = 0;        // valid ground-truth pixels in the region
  double sea_fraction = 0;          // region pixels of cam0 whose first hit is the sea (images; mean over frames)
  int grid_nx = 0, grid_ny = 0;
  double grid_x_min = 0, grid_x_max = 0, grid_y_min = 0, grid_y_max = 0;
  std::string Format() const;       // multi-line human summary
};

SynthSummary RunSynth(const SynthOptions& options);

// The regular sea-frame grid over the footprint of the reconstruction region on Z = 0
// (or the explicit extents of scene.grid), with the mask of points that cam0 sees inside
// the region (and, with scene.objects, not behind an object: the ray from cam0 to the point
// on Z = 0 meets no object).
struct SeaGrid {
  std::vector<double> x, y;         // m
  std::vector<uint8_t> valid;       // (y, x) row-major, 1 = inside the region footprint
};
SeaGrid MakeSeaGrid(const Scene& scene, const SceneGeometry& geometry);

}  // namespace whvs
