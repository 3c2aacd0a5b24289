#include "whvs/pipeline/reconstruct.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "whvs/camera/wass_calibration.h"
#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/core/logging.h"
#include "whvs/core/parallel.h"
#include "whvs/core/progress.h"
#include "whvs/io/image.h"
#include "whvs/io/pfm.h"
#include "whvs/pipeline/frame_reconstructor.h"
#include "whvs/pipeline/frame_store.h"
#include "whvs/pipeline/reconstruct_assembly.h"
#include "whvs/pipeline/reconstruct_setup.h"
#include "whvs/stereo/disparity_method.h"

namespace whvs {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

std::string FrameName(int i, const char* ext) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06d.%s", i, ext);
  return buf;
}

void WritePly(const fs::path& path, const std::vector<Eigen::Vector3f>& points) {
  WriteAtomically(path, [&](const fs::path& tmp) {
    std::ofstream f(tmp, std::ios::binary);
    f << "ply\nformat binary_little_endian 1.0\ncomment whvs sea-frame points\nelement vertex " << points.size()
      << "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
    f.write(reinterpret_cast<const char*>(points.data()), std::streamsize(points.size() * sizeof(Eigen::Vector3f)));
    WHVS_CHECK(f.good(), path.string(), ": write failed");
  });
}

// The sea mask in the reference camera's raw geometry (255 sea, 0 not sea, 128 not judged), PNG.
void WriteSeaMask(const fs::path& path, const cv::Mat& rectified, const RectifiedGeometry& g) {
  cv::Mat raw;
  cv::remap(rectified, raw, g.raw_from_rect_x, g.raw_from_rect_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 128);
  WriteImage(path, raw);
}

// The frame's optional outputs (disparity PFM, rectified pair, PLY points, sea mask) in OUT.partial.
void WriteFrameOutputs(const ReconstructOptions& o, const RectifiedGeometry& g, const fs::path& partial, int i,
                       const FrameOutputs& out) {
  if (!out.gridded) return;
  if (o.write_masks && !out.sea_mask.empty())
    WriteSeaMask(partial / "masks" / ("cam" + std::to_string(g.left_camera)) / FrameName(i, "png"), out.sea_mask, g);
  if (o.write_disparity) {
    WritePfm(partial / "disparity" / FrameName(i, "pfm"), out.disparity);
    WritePfm(partial / "disparity_sigma" / FrameName(i, "pfm"), out.sigma_d);
  }
  if (o.write_rectified) {
    WriteImage(partial / "rectified" / "left" / FrameName(i, "png"), out.left);
    WriteImage(partial / "rectified" / "right" / FrameName(i, "png"), out.right);
    if (!out.judged.empty()) WriteImage(partial / "rectified" / "mask" / FrameName(i, "png"), out.judged);
  }
  if (o.write_ply) WritePly(partial / "points" / FrameName(i, "ply"), out.points);
}

void CreateOutputFolders(const ReconstructOptions& o, const RectifiedGeometry& g, const fs::path& partial) {
  if (o.write_masks) fs::create_directories(partial / "masks" / ("cam" + std::to_string(g.left_camera)));
  if (o.write_disparity) fs::create_directories(partial / "disparity"), fs::create_directories(partial / "disparity_sigma");
  if (o.write_ply) fs::create_directories(partial / "points");
  if (o.write_rectified) {
    fs::create_directories(partial / "rectified" / "left");
    fs::create_directories(partial / "rectified" / "right");
    fs::create_directories(partial / "rectified" / "mask");
  }
}

// A guided method searches rows itself (the sea-plane disparity only guides it); a dense one
// is searched about the sea plane (plane prior) or over a full range.
bool GuidedSearch(const DisparityOptions& d) {
  return FindDisparityMethod(d.method).search == DisparitySearch::kGuided;
}

}  // namespace

void ReconstructOptions::Check() const {
  WHVS_CHECK(!input.empty(), "reconstruct: an input folder is required");
  WHVS_CHECK(!out.empty(), "--out: an output folder is required");
  CheckOutputFolder(out, {input, sequence.config_dir, mask, mask1, grid_like, disparity.whvs.model}, overwrite);
  WHVS_CHECK(plane_mode == "auto" || plane_mode == "frame" || plane_mode == "sequence",
             "--plane: expected auto, frame or sequence, got '", plane_mode, "'");
  WHVS_CHECK(std::isfinite(grid_dx) && grid_dx > 0, "--grid-dx: must be > 0, got ", grid_dx);
  WHVS_CHECK(std::isfinite(grid_min_points) && grid_min_points >= 0, "--grid-min-points: must be >= 0, got ",
             grid_min_points);
  WHVS_CHECK(grid_x_max >= grid_x_min && grid_y_max >= grid_y_min, "--grid: expected x_min <= x_max, y_min <= y_max");
  WHVS_CHECK(baseline >= 0 && std::isfinite(baseline), "--baseline: must be >= 0 m, got ", baseline);
  WHVS_CHECK(plane_agreement_deg > 0, "--plane-agreement: must be > 0 degrees");
  WHVS_CHECK(threads >= 0, "--threads: must be >= 0");
  WHVS_CHECK(stop_after_frames >= 0, "--stop-after-frames: must be >= 0");
  WHVS_CHECK(mask_paint_radius >= 0, "--mask-paint-radius: must be >= 0, got ", mask_paint_radius);
  WHVS_CHECK(mask_paint_dn >= 0 && mask_paint_dn <= 255, "--mask-paint-dn: must be in [0, 255], got ", mask_paint_dn);
  WHVS_CHECK(mask_drop_margin >= 0, "--mask-drop-margin: must be >= 0, got ", mask_drop_margin);
  WHVS_CHECK(!mask_cross_fill || mask_fill, "--mask-cross-fill: needs --mask-fill");
  WHVS_CHECK(std::isfinite(max_height_error) && max_height_error >= 0 && max_height_error < 1,
             "--max-height-error: expected a fraction in [0, 1), got ", max_height_error);
  WHVS_CHECK(motion_window >= 0, "motion_window: must be >= 0 px, got ", motion_window);
  WHVS_CHECK(still_zncc > -1 && still_zncc <= 1, "still_zncc: must be in (-1, 1], got ", still_zncc);
  WHVS_CHECK(std::isfinite(motion_gap) && motion_gap > 0, "motion_gap: must be > 0 s, got ", motion_gap);
  WHVS_CHECK(left_right_every >= 0, "--left-right-every: expected a frame count >= 0 (0 = off), got ", left_right_every);
  WHVS_CHECK(off_sea.block >= 0 && off_sea.block_sigmas > 0 && off_sea.point_sigmas > 0,
             "off_sea_block, off_sea_block_sigmas, off_sea_point_sigmas: must be >= 0, > 0, > 0");
  sequence.Check();
  triangulation.Check();
  gridding.Check();
  WHVS_CHECK(std::isfinite(uncertainty_scale) && uncertainty_scale >= 0,
             "--uncertainty-scale (uncertainty_scale): must be >= 0 (0 = the method's calibrated value), got ",
             uncertainty_scale);
  check.Check();
}

DisparityCheckOptions ResolvedCheckOptions(const ReconstructOptions& o) {
  DisparityCheckOptions c = o.check;
  c.scale = o.uncertainty_scale > 0 ? o.uncertainty_scale : FindDisparityMethod(o.disparity.method).uncertainty_scale;
  return c;
}

namespace {
// The summary's line of the left-right check: the medians over the frames it ran on ("" when none).
std::string LeftRightLine(const std::vector<FrameReport>& frames) {
  std::vector<double> med, share;
  for (const auto& f : frames)
    if (f.ok && f.left_right_checked && std::isfinite(f.left_right.median_abs_px))
      med.push_back(f.left_right.median_abs_px), share.push_back(f.left_right.consistent_fraction);
  if (med.empty()) return "";
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  char buf[256];
  std::snprintf(buf, sizeof(buf), "left-right check     %zu frame(s): median |d_l - d_r| %.2f px, %.1f%% within 1 px\n",
                med.size(), median(med), 100 * median(share));
  return buf;
}
}  // namespace

std::string ReconstructSummary::Format() const {
  std::ostringstream os;
  int ok = 0;
  double valid = 0, pts = 0;
  for (const auto& f : frames) {
    if (!f.ok) continue;
    ++ok;
    valid += f.valid_grid_fraction;
    pts += f.points;
  }
  char buf[1024];
  std::snprintf(buf, sizeof(buf),
                "method               %s, plane %s, %s extrinsics, lengths in %s (|T| = %.4f)\n"
                "frames               %d of %zu reconstructed in %.1f s\n"
                "per frame            read+rectify %.2f s, disparity %.2f s, triangulate %.2f s, "
                "plane %.2f s, grid %.2f s\n"
                "mean points/frame    %.0f, valid grid cells %.1f%%\n",
                method.c_str(), plane_mode.c_str(), self_calibrated ? "self-calibrated" : "given", length_unit.c_str(),
                baseline, ok, frames.size(), seconds, t_rectify, t_disparity, t_triangulate, t_plane, t_grid,
                ok ? pts / ok : 0.0, ok ? 100 * valid / ok : 0.0);
  os << buf;
  const SeaMaskShares m = MeanSeaMask(frames);
  if (ok > 0) {
    std::snprintf(buf, sizeof(buf),
                  "sea mask (region)    kept %.1f%%; removed: mask/outside %.1f%%, beyond range %.1f%%, still %.1f%%, "
                  "off the sea plane %.1f%%\n",
                  100 * m.kept, 100 * m.user, 100 * m.range, 100 * m.still, 100 * m.off_sea);
    os << buf;
  }
  os << LeftRightLine(frames);
  double s_min = 1e300, s_max = 0, s_sum = 0;
  for (const auto& f : frames)
    if (f.ok) s_min = std::min(s_min, f.eta_std), s_max = std::max(s_max, f.eta_std), s_sum += f.eta_std;
  if (ok > 0) {
    const double mean = s_sum / ok;
    std::snprintf(buf, sizeof(buf), "std(eta) per frame   mean %.4f %s, %.4f .. %.4f (%+.1f%% .. %+.1f%% of the mean)\n",
                  mean, length_unit.c_str(), s_min, s_max, 100 * (s_min / mean - 1), 100 * (s_max / mean - 1));
    os << buf;
  }
  auto tilt_of = [&](const FrameReport& f) {
    return std::acos(std::clamp(f.plane.n.dot(mean_plane.n), -1.0, 1.0)) * 180 / M_PI;
  };
  auto line = [&](const FrameReport& f, const char* tag) {
    if (f.ok) {
      std::snprintf(buf, sizeof(buf),
                    "  frame %4d t=%8.3f s  normal (%+.5f %+.5f %+.5f) d %.4f, %.2f deg from the mean; "
                    "points %zu (%zu off-plane dropped), valid cells %.1f%%, std(eta) %.4f%s\n",
                    f.index, f.time, f.plane.n.x(), f.plane.n.y(), f.plane.n.z(), f.plane.d, tilt_of(f), f.points,
                    f.off_plane_points, 100 * f.valid_grid_fraction, f.eta_std, tag);
    } else {
      std::snprintf(buf, sizeof(buf), "  frame %4d t=%8.3f s  FAILED: %s\n", f.index, f.time, f.error.c_str());
    }
    os << buf;
  };
  // A line per frame for short runs; for long records (hundreds of frames) the failed frames
  // (the first kMaxLines) and the extremes, the rest is in summary.json's "frames".
  constexpr size_t kPerFrameUpTo = 24, kMaxLines = 10;
  if (frames.size() <= kPerFrameUpTo) {
    for (const auto& f : frames) line(f, "");
    return os.str();
  }
  size_t failed = 0;
  for (const auto& f : frames)
    if (!f.ok && failed++ < kMaxLines) line(f, "");
  if (failed > kMaxLines) os << "  ... and " << failed - kMaxLines << " more failed frames (summary.json)\n";
  const FrameReport *fewest = nullptr, *tilted = nullptr, *rough = nullptr;
  for (const auto& f : frames) {
    if (!f.ok) continue;
    if (!fewest || f.valid_grid_fraction < fewest->valid_grid_fraction) fewest = &f;
    if (!tilted || tilt_of(f) > tilt_of(*tilted)) tilted = &f;
    if (!rough || f.eta_std > rough->eta_std) rough = &f;
  }
  if (fewest) line(*fewest, "  <- fewest valid cells");
  if (tilted) line(*tilted, "  <- plane farthest from the mean");
  if (rough) line(*rough, "  <- largest std(eta)");
  os << "  (" << frames.size() << " frames: every frame's line is in summary.json, \"frames\")\n";
  return os.str();
}

namespace {

// The driver: the setup stages (reconstruct_setup.h), this rank's frames (FrameReconstructor),
// then assembly on rank 0 (reconstruct_assembly.h). It keeps the resume and MPI bookkeeping.
class ReconstructRun {
 public:
  explicit ReconstructRun(const ReconstructOptions& options)
      : o_(options), group_(ProcessGroup::World()), rank_(group_.rank()), ranks_(group_.size()) {
    o_.out = NormalizePath(options.out);  // "OUT/" and "OUT" are one folder, OUT.partial beside it
  }
  ReconstructSummary Run();

 private:
  void SetThreads();
  void SetExtrinsics(const Extrinsics& e);
  void SetUpFrames();
  void Calibrate();
  void ReconstructBlock();

  ReconstructOptions o_;
  ProcessGroup& group_;
  const int rank_, ranks_;
  int threads_ = 0;
  Clock::time_point t_start_ = Clock::now();
  ReconstructSummary summary_;
  ReconstructInputs in_;
  RunFolder run_;
  Extrinsics extrinsics_;
  RectifiedGeometry geometry_;
  std::unique_ptr<FrameReconstructor> frames_;
  ReconstructSetup setup_;
  std::vector<FrameData> cache_;  // each rank: its own pass frames, for records of <= 12 frames
};

ReconstructSummary ReconstructRun::Run() {
  SetThreads();
  in_ = OpenReconstructInputs(o_);  // every rank: cheap, deterministic
  run_ = PrepareRunFolder(group_, o_, in_);
  try {
    SetExtrinsics(ResolveExtrinsics(group_, o_, in_, run_.resumed_setup));
    SetUpFrames();
    Calibrate();
    ReconstructBlock();
    if (rank_ != 0) return summary_;  // rank 0 assembles
    const AssemblyInputs assembly{o_, in_, in_.rig, run_, setup_, geometry_.triangulation.region, ranks_, t_start_};
    AssembleOutputs(assembly, &summary_);
    PublishOutputs(run_.partial, o_.out);
  } catch (...) {
    KeepOrRemovePartial(run_, in_.frames(), rank_);
    throw;
  }
  return summary_;
}

// Threads per rank: --threads, else the node's cores shared among its ranks (0 = all).
void ReconstructRun::SetThreads() {
  threads_ = o_.threads > 0            ? o_.threads
             : group_.local_size() > 1 ? std::max(1, omp_get_num_procs() / group_.local_size())
                                       : 0;
  if (threads_ > 0) omp_set_num_threads(threads_);
}

void ReconstructRun::SetExtrinsics(const Extrinsics& e) {
  in_.rig.cam1_from_cam0 = e.cam1_from_cam0;
  summary_.self_calibrated = e.self_calibrated;
  summary_.baseline = in_.rig.Baseline();
  summary_.length_unit = std::fabs(in_.rig.Baseline() - 1.0) < 1e-6 && o_.baseline <= 0 ? "baseline" : "m";
  if (summary_.length_unit == "baseline" && rank_ == 0)
    WHVS_LOG_WARN("lengths are in baseline units (|T| = 1): pass --baseline METRES for metres");
  if (rank_ == 0) WriteWassCalibration(in_.rig, run_.partial / "config");
  extrinsics_ = e;
}

// The rectified geometry, the frame reconstructor, the disparity search and its estimator.
void ReconstructRun::SetUpFrames() {
  geometry_ = MakeRectifiedGeometry(o_, in_.rig, in_);
  frames_ = std::make_unique<FrameReconstructor>(o_, in_.sequence, geometry_);
  DisparityOptions d = o_.disparity;
  if (d.threads == 0) d.threads = threads_;  // libtorch keeps its own count (model/threads.h)
  // The geometry every method is given (methods that do not use it ignore it).
  d.roi = geometry_.triangulation.region;
  d.extrinsics.clear();
  const Rigid3& x = in_.rig.cam1_from_cam0;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) d.extrinsics.push_back(float(x.R(a, b)));
  for (int a = 0; a < 3; ++a) d.extrinsics.push_back(float(x.t(a)));
  const bool guided = GuidedSearch(d);
  // The search: around the sea plane's disparity (plane prior, see stereo/plane_prior.h)
  // unless the user gave a range, which is then searched in full in every pixel.
  setup_.plane_prior = o_.plane_prior && o_.disparity.num_disparities <= 0 && !guided;
  setup_.record = ChooseSearchRange(group_, in_, run_, geometry_, setup_.plane_prior, guided, *frames_, &d);
  setup_.disparity = d;
  frames_->SetEstimator(DisparityEstimator::Create(d), setup_.plane_prior, guided);
  frames_->estimator().SetMasks(geometry_.mask_left, geometry_.mask_right);  // WHVS-Net: no keys on masked pixels
  if (o_.left_right_every > 0) {
    // The right view's map where the region's matches may fall: its rows, every column.
    DisparityOptions mirrored = d;
    mirrored.roi = geometry_.band;
    frames_->SetMirrorEstimator(DisparityEstimator::Create(mirrored));
  }
}

// The calibration pass (each rank the pass frames in its block) and, from its records, the sea
// plane and grid (rank 0); or all of it from the setup.json of an interrupted run.
void ReconstructRun::Calibrate() {
  const int nframes = in_.frames();
  const bool cache_all = nframes <= 12;
  cache_.resize(cache_all ? size_t(nframes) : 0);
  const nlohmann::json range = setup_.record;
  const bool setup_known = range.contains("mean_plane");  // resumed
  const std::vector<int> pass_frames = CalibrationPassFrames(nframes);
  if (!setup_known) {
    RunCalibrationPass(o_, run_, pass_frames, rank_, ranks_, nframes, *frames_, &cache_);
    group_.Barrier();
  }
  const std::string text = OnRootThenBroadcast(group_, [&]() -> std::string {
    if (setup_known) return range.dump();
    return ChooseSeaPlaneAndGrid(o_, run_, range, extrinsics_, pass_frames, setup_.disparity, cache_all).dump();
  });
  setup_ = SetupFromRecord(nlohmann::json::parse(text), setup_.disparity, setup_.plane_prior);
  if (rank_ == 0 && setup_.focus_sigma0 != 0)
    WHVS_LOG_INFO("focus: the ", setup_.focus_sigma0 > 0 ? "right" : "left", " view is sharper; blurred by sigma ",
                  std::fabs(setup_.focus_sigma0), " px to match the other (--no-match-focus to keep it)");
  summary_.method = frames_->estimator().name();
  summary_.plane_mode = setup_.mode;
  summary_.mean_plane = setup_.mean_plane;
}

// This rank's block of frames (contiguous; FrameBlock::read_begin/read_end are the frames with
// the halo a temporal method reads around it): each finished frame is a record in
// OUT.partial/frames; frames an earlier run recorded are skipped.
void ReconstructRun::ReconstructBlock() {
  if (rank_ == 0) CreateOutputFolders(o_, geometry_, run_.partial);
  group_.Barrier();
  const int nframes = in_.frames();
  const FrameBlock block = SplitFrames(nframes, rank_, ranks_, /*halo=*/1);
  const size_t ncells = size_t(setup_.grid.nx) * size_t(setup_.grid.ny);
  char label[64];
  if (ranks_ > 1)
    std::snprintf(label, sizeof(label), "reconstruct rank %d/%d [%d, %d)", rank_, ranks_, block.begin, block.end);
  else
    std::snprintf(label, sizeof(label), "reconstruct");
  Progress progress(label, block.size(), "frames");
  progress.StartedAt(t_start_);  // the setup computed frames too (the calibration pass)
  const ProgressFile progress_file(run_.partial, rank_, ranks_, block, progress);
  long computed = 0, skipped = 0;
  for (int i = block.begin; i < block.end; ++i) {
    const fs::path rec_path = FrameRecordPath(run_.partial, i);
    std::error_code ec;
    if (fs::exists(rec_path, ec)) {
      std::string why;
      if (ReadFrameRecord(rec_path, i, ncells, &why)) {
        progress.Skip(1);
        ++skipped;
        continue;
      }
      WHVS_LOG_WARN("frame ", i, ": ", why, "; computing it again");
    }
    FrameData* kept = !cache_.empty() && !cache_[size_t(i)].cloud.points.empty() ? &cache_[size_t(i)] : nullptr;
    FrameOutputs outputs;
    const FrameRecord rec = frames_->Reconstruct(i, kept, setup_, &outputs);
    WriteFrameOutputs(o_, geometry_, run_.partial, i, outputs);
    WriteFrameRecord(rec_path, rec);
    ++computed;
    progress.Advance();
    progress_file.Write(computed, skipped, false);
    StopAfterFramesHook(o_.stop_after_frames, computed);
  }
  progress.Finish();
  progress_file.Write(computed, skipped, true);
  if (ranks_ > 1)
    WHVS_LOG_INFO("rank ", rank_, ": ", computed, " frames computed, ", skipped, " resumed; waiting for the other ranks");
  group_.Barrier();
}

}  // namespace

ReconstructSummary RunReconstruct(const ReconstructOptions& options) {
  options.Check();
  return ReconstructRun(options).Run();
}

}  // namespace whvs
