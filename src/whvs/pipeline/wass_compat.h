// `whvs reconstruct --wass-compat`: add WASS's own gridded layout to our CF eta.nc, so that
// the WASS post-processing tools (wassncplot, wasspost) read the file unchanged.
//
// The file keeps every CF variable and attribute exactly as RunReconstruct wrote them
// (eta(time, y, x) in m, x, y, time, plane, valid_fraction, status, global attributes) and
// gains the variables that WASS's gridder `wassgridsurface` writes to its gridded.nc:
//
//   dimensions  X = ny, Y = nx (sic: WASS's "X" dimension runs along the grid rows, i.e.
//               along y, because its grids come from numpy meshgrid, shape (Ny, Nx)),
//               count (unlimited; one per time step, the same length as our `time`)
//   scale       f8 scalar, units "meter": the stereo baseline in metres (WASS multiplies its
//               unit-baseline point clouds by it; wassncplot reads it as the baseline)
//   count       u4 (count), 0..n-1, units "steps"
//   workdir     u8 (count), the WASS frame number of each step (frame index without one)
//   time        NOT added: our CF `time(time)` (double, seconds since the first frame) is
//               the variable WASS's readers find under that name (they read time[0],
//               time[1] and time.shape[0]; WASS's own is f4 over `count`, also in seconds)
//   X_grid      f8 (X, Y) millimetre: X_grid[i, j] = 1000 x[j]
//   Y_grid      f8 (X, Y) millimetre: Y_grid[i, j] = 1000 y[i]
//   Kx, Ky      f8 (X, Y) wavenumbers of the grid's FFT, as wassgridsurface computes them:
//               kx[j] = (j - nx/2) / nx * 2 pi / dx (rad per metre), Kx[i, j] = kx[j],
//               Ky[i, j] = ky[i]
//   Z           f4 (count, X, Y) millimetre: Z[t, i, j] = 1000 eta[t, i, j] (same cell
//               order as eta(time, y, x)); NaN where eta is NaN (no value), as WASS writes
//   maskZ       f4 (X, Y): 1 where any time step has a value, else 0
//   cam0images  vlen u8 (count): cam0's image of each step, undistorted (same K, lens
//               distortion removed), JPEG-encoded; wassncplot draws the grid over it.
//               Only when the images are given (WassLayoutMeta::cam0_images).
//   group meta: dimensions V3 = 3, V4 = 4, DistV = 5;
//               intr0, intr1 f8 (V3, V3) camera matrices; dist0, dist1 f8 (DistV)
//               OpenCV k1 k2 p1 p2 k3;
//               P0plane, P1plane f8 (V4, V4): grid point (X, Y, Z, 1) in metres (as stored
//               / 1000) -> homogeneous normalized image coordinates of the undistorted
//               image, P = toNorm * [K 0; 0 1] * cam_from_grid with toNorm =
//               [2/W 0 -1 0; 0 2/H -1 0; 0 0 1 0; 0 0 0 1] (WASS's definition);
//               Cam0toGrid, Cam1toGrid f8 (V4, V4): grid_from_cam (4x4 rigid, camera
//               coordinates in the file's length unit); the last column is the camera
//               centre in grid coordinates, which is what wasspost uses;
//               attributes info, generator ("WHVS"), baseline, fps, timestring,
//               stereo_image_index (0), image_width, image_height (int64), zmin, zmax,
//               zmean (metres, over all steps: min of minima, max of maxima, mean of the
//               per-step means, as wassgridsurface computes them), plus length_unit and
//               grid_frame (ours).
//
// The grid frame is our sea frame (Z up, right-handed; WASS's own grid frame is
// left-handed, Z flipped); readers only need P0plane/P1plane/CamNtoGrid to agree with
// X_grid/Y_grid/Z, which they do by construction. The plane is the mean plane of the record
// (sea_from_cam0_of_mean_plane); with --plane frame every step has its own sea frame and
// the WASS layout, which has one fixed P0plane, is only approximately right for each step.
// With length_unit "baseline" (self-calibrated extrinsics without --baseline) lengths are
// in baseline units: Z and X_grid/Y_grid hold 1000 x baseline units (not mm), scale is 1,
// and the attribute `length_unit` of Z and of meta says so.
//
// Sources (public; read, not copied): wassgridsurface's netcdfoutput.py (NetCDFOutput:
// dimension, variable, type and attribute names, Z(count, X, Y), the vlen type "vlenu8",
// meta dimensions V3/V4/DistV and variables intr0/intr1/dist0/dist1/P0plane) and
// wassgridsurface.py (setup(): meshgrid, Kx/Ky, toNorm and P0plane = toNorm P0cam RTplane
// diag(1/b, 1/b, -1/b, 1); grid(): Z = 1000 Zi, NaN outside the mask, time = idx / fps,
// meta attributes info/generator/baseline/fps/timestring/image_width/image_height/zmin/
// zmax/zmean) in github.com/fbergama/wass (gridding/wassgridsurface, versions 0.6-0.7,
// P1plane and stereo_image_index from 0.7); wassncplot2.py in github.com/fbergama/wassncplot
// (reads scale[0], X_grid, Y_grid, Z, meta/P0plane, meta.image_width/height, zmin, zmax,
// zmean, cam0images); wasspost (reads X_grid, Y_grid, time, Z, meta/P{0,1}plane,
// meta/Cam{0,1}toGrid, meta/intr{0,1}, meta.fps).
// Not confirmed from source: the exact definition of Cam0toGrid/Cam1toGrid (written by a
// later wassgridsurface than the one read; only their last column's meaning is confirmed by
// wasspost's use), and what maskZ holds (created but not filled by the versions read).
// cam0masks (WASS: the user's PNG mask per step) is not written.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "whvs/camera/camera.h"
#include "whvs/io/sequence.h"

namespace whvs {

struct WassLayoutMeta {
  StereoRig rig;                                    // calibration used (cam0, cam1, cam1_from_cam0)
  double fps = 0;                                   // frame rate; 0: from the time steps (WASS: 0 = unknown)
  std::vector<std::filesystem::path> cam0_images;   // raw cam0 image per time step (empty: no cam0images)
  std::vector<long long> frame_numbers;             // WASS frame number per time step (empty: 0..n-1)
  std::string timestring;                           // WASS's free-text sequence date/name ("" if none)
  int jpeg_quality = 90;                            // cam0images JPEG quality, 1..100
  void Check() const;
};

// The meta of a reconstructed sequence: every frame of `seq` is one time step (its cam0 image,
// its WASS frame number, else its position among the frames on disk), timestring = the
// sequence folder's name.
WassLayoutMeta WassLayoutMetaFor(const StereoRig& rig, const StereoSequence& seq, double fps);

// Rewrites `eta_nc` (a finished CF eta.nc of RunReconstruct) with the WASS layout added, as
// a new temporary file renamed over it (the original stays intact on any error). Throws
// whvs::Error naming the file and field when eta_nc lacks what is needed (eta(time, y, x),
// x, y, time, the attributes baseline, length_unit, sea_from_cam0_of_mean_plane), already
// has a WASS layout, has non-square or fewer than 2x2 cells, or when meta does not match it
// (image count, frame numbers).
void AddWassLayout(const std::filesystem::path& eta_nc, const WassLayoutMeta& meta);

}  // namespace whvs
