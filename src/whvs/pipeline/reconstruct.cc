#include "whvs/pipeline/reconstruct.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <functional>
#include <optional>
#include <fstream>
#include <map>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "whvs/camera/rectification.h"
#include "whvs/camera/wass_calibration.h"
#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/core/logging.h"
#include "whvs/core/parallel.h"
#include "whvs/core/progress.h"
#include "whvs/core/version.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/io/pfm.h"
#include "whvs/stereo/photometric.h"
#include "whvs/stereo/plane_prior.h"
#ifdef WHVS_HAVE_MODEL
#include "whvs/stereo/whvs_estimator.h"
#endif
#include "whvs/pipeline/frame_store.h"
#include "whvs/pipeline/wass_compat.h"
#include "whvs/stereo/rectified_pair.h"

namespace whvs {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::string FrameName(int i, const char* ext) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06d.%s", i, ext);
  return buf;
}

// Everything one frame needs, computed once.
struct FrameData {
  PointCloud cloud;        // cam0 frame, after filters and outlier removal
  cv::Mat disparity;       // rectified left
  cv::Mat left, right;     // the rectified pair (kept only with write_rectified)
};

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / M_PI;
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

}  // namespace

void ReconstructOptions::Check() const {
  WHVS_CHECK(!input.empty(), "reconstruct: an input folder is required");
  WHVS_CHECK(!out.empty(), "--out: an output folder is required");
  CheckOutputFolder(out, {input, sequence.config_dir, mask, mask1, grid_like, disparity.model}, overwrite);
  WHVS_CHECK(plane_mode == "auto" || plane_mode == "frame" || plane_mode == "sequence",
             "--plane: expected auto, frame or sequence, got '", plane_mode, "'");
  WHVS_CHECK(std::isfinite(grid_dx) && grid_dx > 0, "--grid-dx: must be > 0, got ", grid_dx);
  WHVS_CHECK(grid_x_max >= grid_x_min && grid_y_max >= grid_y_min, "--grid: expected x_min <= x_max, y_min <= y_max");
  WHVS_CHECK(baseline >= 0 && std::isfinite(baseline), "--baseline: must be >= 0 m, got ", baseline);
  WHVS_CHECK(plane_agreement_deg > 0, "--plane-agreement: must be > 0 degrees");
  WHVS_CHECK(threads >= 0, "--threads: must be >= 0");
  WHVS_CHECK(stop_after_frames >= 0, "--stop-after-frames: must be >= 0");
  WHVS_CHECK(mask_paint_radius >= 0, "--mask-paint-radius: must be >= 0, got ", mask_paint_radius);
  WHVS_CHECK(mask_paint_dn >= 0 && mask_paint_dn <= 255, "--mask-paint-dn: must be in [0, 255], got ", mask_paint_dn);
  WHVS_CHECK(mask_drop_margin >= 0, "--mask-drop-margin: must be >= 0, got ", mask_drop_margin);
  WHVS_CHECK(!mask_cross_fill || mask_fill, "--mask-cross-fill: needs --mask-fill");
  sequence.Check();
  triangulation.Check();
  gridding.Check();
}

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

// Runs `fn` on rank 0 and gives its result (or its error) to every rank: all ranks return the
// same string or all throw the same whvs::Error.
std::string OnRootThenBroadcast(ProcessGroup& group, const std::function<std::string()>& fn) {
  std::string msg;
  std::exception_ptr root_error;
  if (group.rank() == 0) {
    try {
      msg = "ok\n" + fn();
    } catch (const Error& e) {
      root_error = std::current_exception();
      msg = std::string("error\n") + e.what();
    }
  }
  msg = group.Broadcast(msg);
  if (root_error) std::rethrow_exception(root_error);
  const size_t nl = msg.find('\n');
  const std::string head = msg.substr(0, nl), body = nl == std::string::npos ? "" : msg.substr(nl + 1);
  if (head != "ok") throw Error(body);
  return body;
}

nlohmann::json PlaneJson(const Plane& p) {
  return {ExactDouble(p.n.x()), ExactDouble(p.n.y()), ExactDouble(p.n.z()), ExactDouble(p.d)};
}
Plane PlaneFromJson(const nlohmann::json& j) {
  Plane p;
  for (int c = 0; c < 3; ++c) p.n[c] = FromExactDouble(j.at(c));
  p.d = FromExactDouble(j.at(3));
  return p;
}

// Every option that changes what a run writes (not threads, overwrite, quiet, stop-after).
// A field added to ReconstructOptions (or the option structs below) belongs here too.
std::string Hex(uint64_t h) {
  char s[24];
  std::snprintf(s, sizeof(s), "%016llx", static_cast<unsigned long long>(h));
  return s;
}

nlohmann::json OptionsJson(const ReconstructOptions& o, const SequenceOptions& seq) {
  const auto& d = o.disparity;
  const auto& t = o.triangulation;
  const auto& s = o.self_calibration;
  const auto& g = o.gridding;
  nlohmann::json j;
  j["sequence"] = {{"fps", seq.fps}, {"first", seq.first}, {"count", seq.count}, {"step", seq.step},
                   {"config_dir", seq.config_dir.string()}, {"timestamp_unit", seq.timestamp_unit},
                   {"max_skew", seq.max_skew}};
  j["disparity"] = {{"method", d.method}, {"min_disparity", d.min_disparity}, {"num_disparities", d.num_disparities},
                    {"block_size", d.block_size}, {"p1", d.p1}, {"p2", d.p2}, {"uniqueness_ratio", d.uniqueness_ratio},
                    {"prefilter_cap", d.prefilter_cap}, {"speckle_window", d.speckle_window},
                    {"speckle_range", d.speckle_range}, {"disp12_max_diff", d.disp12_max_diff},
                    {"full_dp", d.full_dp}, {"clahe", d.clahe}, {"clahe_clip", d.clahe_clip},
                    {"bm_prefilter", d.bm_prefilter}, {"bm_prefilter_size", d.bm_prefilter_size},
                    {"bm_texture_threshold", d.bm_texture_threshold}};
  if (d.method == "whvs") {
    // The weights by content (a model retrained at the same path must not resume the run).
#ifdef WHVS_HAVE_MODEL
    const std::string model_hash = Hex(HashFile(WhvsEstimator::ResolveModelPath(d.model)));
#else
    const std::string model_hash;
#endif
    j["disparity"]["whvs"] = {{"model_fnv1a64", model_hash}, {"device", d.device},
                              {"temporal", d.temporal}, {"strip_rows", d.strip_rows}, {"left_context", d.left_context},
                              {"key_prior", d.key_prior}, {"key_prior_radius", d.key_prior_radius},
                              {"candidate_window", d.candidate_window},
                              {"precision", WhvsEstimator::ResolvePrecision(d)},
                              {"strip_overlap", d.strip_overlap}, {"guess_margin", d.guess_margin},
                              {"key_mask_margin", d.key_mask_margin},
                              {"search_window", d.search_window}};
  }
  j["plane_prior"] = o.plane_prior;
  j["match_focus"] = o.match_focus;
  j["triangulation"] = {{"region", {t.region.x, t.region.y, t.region.width, t.region.height}},
                        {"stride", t.stride}, {"min_ray_angle_deg", t.min_ray_angle_deg},
                        {"saturation_dn", t.saturation_dn}, {"max_range", t.max_range}};
  j["outliers"] = {{"max_depth_gap", o.outliers.max_depth_gap},
                   {"min_component_fraction", o.outliers.min_component_fraction}};
  j["plane_fit"] = {{"ransac_iterations", o.plane_fit.ransac_iterations},
                    {"inlier_threshold", o.plane_fit.inlier_threshold}, {"max_points", o.plane_fit.max_points},
                    {"seed", o.plane_fit.seed}, {"refine_iterations", o.plane_fit.refine_iterations}};
  j["plane_mode"] = o.plane_mode;
  if (o.fixed_plane) j["fixed_plane"] = PlaneJson(*o.fixed_plane);
  j["plane_agreement_deg"] = o.plane_agreement_deg;
  j["max_plane_tilt_deg"] = o.max_plane_tilt_deg;
  j["self_calibration"] = {
      {"max_features", s.max_features}, {"ransac_threshold_px", s.ransac_threshold_px},
      {"min_inliers", s.min_inliers}, {"detector", s.detector}, {"sift_contrast_threshold", s.sift_contrast_threshold},
      {"ratio", s.ratio}, {"grid", s.grid}, {"robust", s.robust}, {"ransac_iterations", s.ransac_iterations},
      {"min_parallax_deg", s.min_parallax_deg}, {"auto_mask", s.auto_mask}, {"clahe_clip", s.clahe_clip},
      {"guided_matching", s.guided_matching}, {"guided_ratio", s.guided_ratio}, {"guided_passes", s.guided_passes},
      {"first_pass_features", s.first_pass_features}, {"lk_window", s.lk_window},
      {"lk_max_error_px", s.lk_max_error_px}, {"lk_blur_sigma", s.lk_blur_sigma}};
  j["baseline"] = o.baseline;
  j["grid"] = {o.grid_dx, o.grid_x_min, o.grid_x_max, o.grid_y_min, o.grid_y_max};
  j["grid_like"] = o.grid_like.empty() ? "" : fs::absolute(o.grid_like).string();
  j["gridding"] = {{"interpolator", g.interpolator}, {"radius", g.radius}, {"min_points", g.min_points},
                   {"max_fill", g.max_fill}, {"idw_power", g.idw_power}};
  j["mask"] = o.mask.empty() ? "" : fs::absolute(o.mask).string();
  j["mask1"] = o.mask1.empty() ? "" : fs::absolute(o.mask1).string();
  j["mask_fill"] = o.mask_fill;
  j["mask_paint_radius"] = o.mask_paint_radius;
  j["mask_cross_fill"] = o.mask_cross_fill;
  j["mask_drop_margin"] = o.mask_drop_margin;
  j["mask_paint_dn"] = o.mask_paint_dn;
  j["write"] = {o.write_disparity, o.write_ply, o.write_rectified, o.wass_compat};
  return j;
}

// What the run is: software, options, inputs (frame files and sizes, calibration, masks).
nlohmann::json Manifest(const ReconstructOptions& o, const SequenceOptions& seq_options, const StereoSequence& seq) {
  nlohmann::json m;
  m["software"] = std::string("whvs ") + WHVS_VERSION;
  m["input"] = fs::absolute(o.input).string();
  m["options"] = OptionsJson(o, seq_options);
  uint64_t h = Fnv1a64(nullptr, 0);
  for (const auto& fr : seq.frames) {
    for (const fs::path* p : {&fr.cam0, &fr.cam1}) {
      const std::string s = p->string();
      std::error_code ec;
      const uint64_t size = p->empty() ? 0 : uint64_t(fs::file_size(*p, ec));
      h = Fnv1a64(s.data(), s.size() + 1, h);
      h = Fnv1a64(&size, sizeof(size), h);
    }
    h = Fnv1a64(&fr.time, sizeof(fr.time), h);
  }
  m["frames"] = {{"count", seq.frames.size()},
                 {"first", seq.frames.front().cam0.filename().string()},
                 {"last", seq.frames.back().cam0.filename().string()},
                 {"paths_sizes_times_fnv1a64", Hex(h)}};
  nlohmann::json cfg = nlohmann::json::object();
  std::error_code ec;
  if (fs::is_directory(seq.config_dir, ec)) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(seq.config_dir))
      if (e.is_regular_file()) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) cfg[f.filename().string()] = Hex(HashFile(f));
  }
  m["config"] = cfg;
  for (const auto& [key, path] : {std::pair<const char*, fs::path>{"mask_fnv1a64", o.mask},
                                  {"mask1_fnv1a64", o.mask1}, {"grid_like_fnv1a64", o.grid_like}})
    m[key] = path.empty() ? "" : Hex(HashFile(path));
  return m;
}

// setup.json carries the checksum of its own content: a damaged or edited file is refused
// instead of resuming with values the run did not compute.
constexpr const char* kSetupChecksum = "content_fnv1a64";

void WriteSetupRecord(const fs::path& path, nlohmann::json s) {
  s.erase(kSetupChecksum);
  const std::string body = s.dump();
  s[kSetupChecksum] = Hex(Fnv1a64(body.data(), body.size()));
  WriteJson(path, s);
}

nlohmann::json ReadSetupRecord(const fs::path& path) {
  const std::string how = "; the interrupted run cannot be continued: pass --restart to discard it";
  nlohmann::json s;
  try {
    s = nlohmann::json::parse(ReadTextFile(path));
  } catch (const nlohmann::json::exception& e) {
    WHVS_THROW(path.string(), ": damaged (not JSON: ", e.what(), ")", how);
  }
  WHVS_CHECK(s.is_object() && s.contains(kSetupChecksum) && s[kSetupChecksum].is_string(), path.string(),
             ": damaged (no ", kSetupChecksum, " checksum)", how);
  const std::string recorded = s[kSetupChecksum].get<std::string>();
  s.erase(kSetupChecksum);
  const std::string body = s.dump();
  WHVS_CHECK(Hex(Fnv1a64(body.data(), body.size())) == recorded, path.string(),
             ": checksum mismatch (the file was damaged or edited after the run wrote it)", how);
  return s;
}

// The image size of a sequence. WASS calibrations do not store it, so it is the size that most
// of up to 9 frames spread through the record have (both cameras; unreadable images skipped),
// among the sizes whose middle half holds both cameras' principal points (cx, cy of the
// intrinsics): a resized, damaged or foreign first frame does not decide it.
cv::Size SequenceImageSize(const StereoSequence& seq, const StereoRig& rig) {
  std::map<std::pair<int, int>, int> votes;
  auto vote = [&](size_t i) {
    for (const fs::path* p : {&seq.frames[i].cam0, &seq.frames[i].cam1}) {
      if (p->empty()) continue;
      try {
        const cv::Mat m = ReadGrayImage(*p);
        ++votes[{m.cols, m.rows}];
      } catch (const Error&) {
      }
    }
  };
  const size_t n = seq.frames.size(), samples = std::min<size_t>(9, n);
  for (size_t k = 0; k < samples; ++k) vote(k * n / samples);
  for (size_t i = 0; i < n && votes.empty(); ++i) vote(i);  // every sample unreadable: look further
  WHVS_CHECK(!votes.empty(), seq.root.string(), ": no readable image in the sequence");
  auto centred = [&](int w, int h) {
    for (const Camera* c : {&rig.cam0, &rig.cam1}) {
      const double cx = c->K(0, 2), cy = c->K(1, 2);
      if (cx < 0.25 * w || cx > 0.75 * w || cy < 0.25 * h || cy > 0.75 * h) return false;
    }
    return true;
  };
  std::pair<int, int> best{0, 0};
  int best_votes = 0;
  std::ostringstream seen;
  for (const auto& [size, count] : votes) {
    seen << (seen.tellp() > 0 ? ", " : "") << size.first << "x" << size.second << " (" << count << " images)";
    if (centred(size.first, size.second) && count > best_votes) best = size, best_votes = count;
  }
  WHVS_CHECK(best_votes > 0, seq.config_dir.string(), ": the calibration does not fit the images: the principal "
             "points (", rig.cam0.K(0, 2), ", ", rig.cam0.K(1, 2), ") and (", rig.cam1.K(0, 2), ", ", rig.cam1.K(1, 2),
             ") px of intrinsics_00.xml / intrinsics_01.xml lie outside the middle half of every image size found: ",
             seen.str());
  if (votes.size() > 1)
    WHVS_LOG_WARN(seq.root.string(), ": images of several sizes (", seen.str(), "); the calibration's is ", best.first,
                  "x", best.second, ", frames of another size are written as NaN (failure image_size_mismatch)");
  return {best.first, best.second};
}

// The position of the first frame whose two images are readable and of `size`.
size_t FirstUsableFrame(const StereoSequence& seq, cv::Size size, const fs::path& input) {
  for (size_t i = 0; i < seq.frames.size(); ++i) {
    const StereoFrame& f = seq.frames[i];
    if (f.cam0.empty() || f.cam1.empty()) continue;
    try {
      if (ReadGrayImage(f.cam0).size() == size && ReadGrayImage(f.cam1).size() == size) return i;
    } catch (const Error&) {
    }
  }
  WHVS_THROW(input.string(), ": no frame has readable images of both cameras at ", size.width, "x", size.height);
}

// A run in which every frame failed is an error (its reasons, the first few, in the message);
// its partial folder goes, since continuing it would give the same.
void ThrowIfNoFrameReconstructed(const std::vector<FrameReport>& frames, const std::vector<FrameFailure>& failures,
                                 const fs::path& partial) {
  for (const auto& f : frames)
    if (f.ok) return;
  std::string reasons;
  for (size_t k = 0; k < frames.size() && k < 3; ++k)
    reasons += "; frame " + std::to_string(frames[k].index) + " (" + FrameFailureName(failures[k]) + "): " +
               frames[k].error;
  std::error_code ec;
  fs::remove_all(partial, ec);
  WHVS_THROW("reconstruct: no frame was reconstructed (", frames.size(), " of ", frames.size(), " failed", reasons,
             frames.size() > 3 ? "; ... see the warnings above" : "", ")");
}

// Removes the temporary files ("NAME.tmp.PID") a killed run left anywhere under `folder`.
void RemoveTemporaryFiles(const fs::path& folder) {
  std::error_code ec;
  std::vector<fs::path> stale;
  for (auto it = fs::recursive_directory_iterator(folder, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec))
    if (IsTemporaryPath(it->path())) stale.push_back(it->path());
  for (const auto& p : stale) fs::remove_all(p, ec);
}

// The manifest of an interrupted run and how it differs from `manifest` ("" = the same).
std::string PartialDifference(const fs::path& partial, const nlohmann::json& manifest) {
  std::error_code ec;
  if (!fs::is_regular_file(partial / "manifest.json", ec)) return "no manifest.json";
  try {
    return FirstDifference(ReadJson(partial / "manifest.json"), manifest);
  } catch (const std::exception&) {
    return "a damaged manifest.json";
  }
}

size_t CountRecords(const fs::path& partial) {
  std::error_code ec;
  size_t n = 0;
  if (fs::is_directory(partial / "frames", ec))
    for (const auto& e : fs::directory_iterator(partial / "frames", ec))
      if (e.path().extension() == ".rec") ++n;
  return n;
}

}  // namespace

ReconstructSummary RunReconstruct(const ReconstructOptions& options) {
  options.Check();
  ReconstructOptions o = options;
  o.out = NormalizePath(options.out);  // "OUT/" and "OUT" are one folder, OUT.partial beside it
  ProcessGroup& group = ProcessGroup::World();
  const int rank = group.rank(), ranks = group.size();
  // Threads per rank: --threads, else the node's cores shared among its ranks (0 = all).
  const int threads = o.threads > 0            ? o.threads
                      : group.local_size() > 1 ? std::max(1, omp_get_num_procs() / group.local_size())
                                               : 0;
  if (threads > 0) omp_set_num_threads(threads);
  const auto t_start = Clock::now();
  ReconstructSummary summary;

  // ---- sequence and calibration (every rank: cheap, deterministic) -----------------------
  SequenceOptions seq_options = o.sequence;
  if (seq_options.fps <= 0 && fs::exists(o.input / "run.json")) {
    // A `whvs synth` folder records its frame rate.
    const nlohmann::json run = ReadJson(o.input / "run.json");
    if (run.contains("fps")) seq_options.fps = run["fps"];
  }
  // A frame a camera dropped is a bad frame, not the end of the run (unless
  // --fail-on-bad-frame).
  seq_options.keep_unpaired = !o.fail_on_bad_frame;
  const StereoSequence seq = OpenStereoSequence(o.input, seq_options);
  WHVS_CHECK(!seq.frames.empty(), o.input.string(), ": no frames selected");
  bool has_ext = false;
  StereoRig rig = ReadWassCalibration(seq.config_dir, 1, 1, &has_ext);  // the size follows
  const cv::Size image_size = SequenceImageSize(seq, rig);
  const int W = image_size.width, H = image_size.height;
  rig.cam0.width = rig.cam1.width = W;
  rig.cam0.height = rig.cam1.height = H;
  // The first frame with both images readable at that size: the disparity search.
  const StereoFrame& ref_frame = seq.frames[FirstUsableFrame(seq, image_size, o.input)];
  if (const cv::Rect& r = o.triangulation.region; r.area() > 0)  // checked before any long work
    WHVS_CHECK((r & cv::Rect(0, 0, W, H)) == r && r.width >= 32 && r.height >= 32, "--region: u ", r.x, "..",
               r.br().x, ", v ", r.y, "..", r.br().y, " is not a region of at least 32 x 32 px inside the ", W, "x",
               H, " image");
  // User masks (raw geometry, 0 = not sea: ship, railing, dark lens corners), per camera.
  cv::Mat user_mask[2];
  for (int c = 0; c < 2; ++c) {
    const fs::path& path = c == 0 ? o.mask : o.mask1;
    if (path.empty()) continue;
    user_mask[c] = ReadGrayImage(path);
    WHVS_CHECK(user_mask[c].cols == W && user_mask[c].rows == H, path.string(), ": mask of cam", c, " is ",
               user_mask[c].cols, "x", user_mask[c].rows, ", expected the image size ", W, "x", H);
    WHVS_CHECK(cv::countNonZero(user_mask[c]) > 0, path.string(), ": the mask of cam", c,
               " excludes every pixel (0 = not sea; expected sea pixels > 0)");
  }

  // ---- the partial folder: fresh, or resumed (rank 0 decides) ----------------------------
  const fs::path partial = PartialFolderFor(o.out);
  const nlohmann::json manifest = Manifest(o, seq_options, seq);
  nlohmann::json setup;  // setup.json of an earlier run (empty: compute)
  bool fresh_partial = false;
  const std::string prepared = OnRootThenBroadcast(group, [&]() -> std::string {
    std::error_code ec;
    if (fs::exists(partial, ec)) {
      const size_t records = CountRecords(partial);
      const bool has_manifest = fs::is_regular_file(partial / "manifest.json", ec);
      WHVS_CHECK(has_manifest || IsWhvsOutputFolder(partial), partial.string(), ": exists and was not written by "
                 "WHVS (no ", kOutputMarker, " marker, no manifest.json); remove it yourself or choose another --out");
      const std::string diff = PartialDifference(partial, manifest);
      if (diff.empty() && !o.restart) {
        WHVS_LOG_INFO("resuming ", partial.string(), ": ", records, " of ", seq.frames.size(),
                      " frames recorded by an earlier run");
        RemoveTemporaryFiles(partial);
        if (!IsWhvsOutputFolder(partial)) WriteOutputMarker(partial, "reconstruct");
        if (fs::is_regular_file(partial / "setup.json", ec)) return ReadSetupRecord(partial / "setup.json").dump();
        return "";
      }
      if (!has_manifest && records == 0) {
        WHVS_LOG_INFO(partial.string(), ": removing a stale partial folder (no manifest, no frames)");
      } else if (o.restart || o.overwrite) {
        WHVS_LOG_WARN(partial.string(), ": discarding an interrupted run (", records, " frames; ",
                      o.restart ? "--restart" : "--overwrite", diff.empty() ? "" : "; it differs in " + diff, ")");
      } else {
        WHVS_THROW(partial.string(), ": holds an interrupted run (", records, " frames) of other options or inputs (",
                   diff, "); rerun with the same options to continue it, or pass --restart (or --overwrite) to "
                   "discard it and start afresh");
      }
      fs::remove_all(partial);
    }
    fs::create_directories(partial / "frames");
    fs::create_directories(partial / "progress");
    fs::create_directories(partial / "pass");
    WriteOutputMarker(partial, "reconstruct");
    WriteJson(partial / "manifest.json", manifest);
    fresh_partial = true;
    return "";
  });
  if (!prepared.empty()) setup = nlohmann::json::parse(prepared);
  const bool resumed_setup = !setup.is_null();

  // An error on rank 0 from here on: the partial folder goes when no frame was recorded in it
  // (nothing to lose), else it stays for a restart.
  auto keep_or_remove_partial = [&] {
    if (rank != 0) return;
    std::error_code ec;
    const size_t records = CountRecords(partial);
    if (records == 0 && fresh_partial) {
      fs::remove_all(partial, ec);
    } else if (fs::exists(partial, ec)) {
      WHVS_LOG_WARN(partial.string(), " kept: ", records, " of ", seq.frames.size(),
                    " frames recorded; rerun the same command to continue");
    }
  };
  try {
  // ---- extrinsics: given, rescaled, or self-calibrated once (rank 0) ----------------------
  const std::string extr = OnRootThenBroadcast(group, [&]() -> std::string {
    nlohmann::json e;
    Rigid3 x = rig.cam1_from_cam0;
    bool self_calibrated = false;
    if (resumed_setup) {
      self_calibrated = setup.at("self_calibrated").get<bool>();
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) x.R(r, c) = FromExactDouble(setup.at("cam1_from_cam0_R").at(3 * r + c));
        x.t[r] = FromExactDouble(setup.at("cam1_from_cam0_t").at(r));
      }
      if (!has_ext) WHVS_LOG_INFO("extrinsics: the self-calibration of the earlier run (setup.json)");
    } else if (!has_ext) {
      WHVS_LOG_INFO("no ext_R.xml/ext_T.xml in ", seq.config_dir.string(), ": self-calibrating the extrinsics");
      std::vector<cv::Mat> c0, c1, m0, m1;
      const int n = std::min<int>(6, int(seq.frames.size()));
      for (int k = 0; k < n; ++k) {
        // The frame at k/n of the record, or the next one with both images readable at the size.
        for (size_t pick = size_t(k) * seq.frames.size() / n; pick < seq.frames.size(); ++pick) {
          const auto& fr = seq.frames[pick];
          if (fr.cam0.empty() || fr.cam1.empty()) continue;
          cv::Mat a, b;
          try {
            a = ReadGrayImage(fr.cam0), b = ReadGrayImage(fr.cam1);
          } catch (const Error& e) {
            WHVS_LOG_WARN("self-calibration: frame ", fr.index, " not used (", e.what(), ")");
            continue;
          }
          if (a.size() != image_size || b.size() != image_size) continue;
          c0.push_back(a), c1.push_back(b);
          m0.push_back(user_mask[0]), m1.push_back(user_mask[1]);
          break;
        }
      }
      SelfCalibrationOptions sc = o.self_calibration;
      sc.baseline = o.baseline;
      const SelfCalibrationResult r = EstimateExtrinsics(rig, c0, c1, m0, m1, sc);
      x = r.cam1_from_cam0;
      self_calibrated = true;
      WHVS_LOG_INFO("self-calibration: ", r.inliers, " inliers of ", r.matches, " matches over ", r.frames_used,
                    " frames, rms epipolar error ", r.rms_epipolar_px, " px");
    } else if (o.baseline > 0) {
      const double b = rig.Baseline();
      WHVS_CHECK(std::fabs(b - 1.0) < 1e-3, "--baseline: the given ext_T.xml has length ", b,
                 " (metres already); --baseline only rescales a unit-length T");
      x.t *= o.baseline;
    }
    e["self_calibrated"] = self_calibrated;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) e["cam1_from_cam0_R"].push_back(ExactDouble(x.R(r, c)));
    }
    for (int r = 0; r < 3; ++r) e["cam1_from_cam0_t"].push_back(ExactDouble(x.t[r]));
    return e.dump();
  });
  const nlohmann::json extr_json = nlohmann::json::parse(extr);
  summary.self_calibrated = extr_json.at("self_calibrated").get<bool>();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) rig.cam1_from_cam0.R(r, c) = FromExactDouble(extr_json.at("cam1_from_cam0_R").at(3 * r + c));
    rig.cam1_from_cam0.t[r] = FromExactDouble(extr_json.at("cam1_from_cam0_t").at(r));
  }
  summary.baseline = rig.Baseline();
  summary.length_unit = std::fabs(rig.Baseline() - 1.0) < 1e-6 && o.baseline <= 0 ? "baseline" : "m";
  if (summary.length_unit == "baseline" && rank == 0)
    WHVS_LOG_WARN("lengths are in baseline units (|T| = 1): pass --baseline METRES for metres");
  if (rank == 0) WriteWassCalibration(rig, partial / "config");

  const Rectification rect = ComputeRectification(rig, 0.0);
  const bool swap = !rect.cam0_is_left;  // the left (reference) camera is cam1
  // The masks in rectified geometry, as left (reference) and right views.
  cv::Mat mask_rect[2];
  for (int c = 0; c < 2; ++c)
    if (!user_mask[c].empty())
      cv::remap(user_mask[c], mask_rect[c], c == 0 ? rect.map0x : rect.map1x, c == 0 ? rect.map0y : rect.map1y,
                cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  const cv::Mat mask_left = mask_rect[swap ? 1 : 0], mask_right = mask_rect[swap ? 0 : 1];
  // The masks that decide which disparities are dropped: with --mask-drop-margin, wide
  // masked regions grown by the margin (stereo/photometric.h GrowLargeMaskedRegions).
  const cv::Mat drop_left = GrowLargeMaskedRegions(mask_left, o.mask_drop_margin);
  const cv::Mat drop_right = GrowLargeMaskedRegions(mask_right, o.mask_drop_margin);
  // Pixels of the rectified left image that come from inside the raw image.
  cv::Mat inside;
  {
    cv::Mat ones(H, W, CV_8UC1, cv::Scalar(255));
    cv::remap(ones, inside, swap ? rect.map1x : rect.map0x, swap ? rect.map1y : rect.map0y, cv::INTER_NEAREST,
              cv::BORDER_CONSTANT, 0);
    cv::erode(inside, inside, cv::Mat(), cv::Point(-1, -1), 2);
    if (!mask_left.empty()) inside &= mask_left;
  }
  TriangulationOptions tri = o.triangulation;
  if (tri.region.area() == 0) {
    // The paper's reconstruction region u in [412, 2044), v in [389, 1669) of 2456 x 2058,
    // scaled to this image size.
    const double sx = W / 2456.0, sy = H / 2058.0;
    tri.region = cv::Rect(int(412 * sx), int(389 * sy), int(1632 * sx), int(1280 * sy));
  }
  tri.region &= cv::Rect(0, 0, W, H);

  // ---- disparity estimator --------------------------------------------------------------
  DisparityOptions dopt = o.disparity;
  if (dopt.threads == 0) dopt.threads = threads;  // libtorch keeps its own count (model/threads.h)
  FrameFailure stage = FrameFailure::kOther;  // where the frame being processed is
  std::mutex focus_mutex;
  std::vector<double> focus_sigmas;  // per rectified pair: > 0 right blurred, < 0 left blurred
  auto rectify = [&](const StereoFrame& fr, cv::Mat* left, cv::Mat* right) {
    WHVS_CHECK(!fr.cam0.empty() && !fr.cam1.empty(), "no ", fr.cam0.empty() ? "cam0" : "cam1",
               " image (missing partner of ", (fr.cam0.empty() ? fr.cam1 : fr.cam0).string(), ")");
    const cv::Mat a = ReadGrayImage(fr.cam0), b = ReadGrayImage(fr.cam1);
    if (a.size() != image_size || b.size() != image_size) {
      stage = FrameFailure::kImageSize;
      WHVS_THROW(fr.cam0.string(), ", ", fr.cam1.string(), ": image size ", a.cols, "x", a.rows, " / ", b.cols, "x",
                 b.rows, ", expected the calibration's ", W, "x", H);
    }
    cv::Mat a8, b8;
    if (a.depth() == CV_16U) a.convertTo(a8, CV_8U, 1.0 / 256); else a8 = a;
    if (b.depth() == CV_16U) b.convertTo(b8, CV_8U, 1.0 / 256); else b8 = b;
    RectifyPair(rect, a8, b8, left, right);  // swaps so that `left` is the left camera
    if (o.match_focus) {
      const FocusMatch fm = MatchFocus(left, right, tri.region);
      std::lock_guard<std::mutex> lock(focus_mutex);
      focus_sigmas.push_back(fm.blurred_left ? -fm.sigma : fm.sigma);
    }
  };
  // The search: around the sea plane's disparity (plane prior, see stereo/plane_prior.h)
  // unless the user gave a range, which is then searched in full in every pixel.
  const cv::Rect band(0, tri.region.y, W, tri.region.height);
  // WHVS-Net searches whole rows itself; the sea-plane disparity of each frame only sets the
  // right image's shift per strip (stereo/whvs_estimator.h).
  const bool whvs_net = dopt.method == "whvs";
  const bool plane_prior = o.plane_prior && o.disparity.num_disparities <= 0 && !whvs_net;
  if (whvs_net) {
    dopt.roi = tri.region;
    dopt.extrinsics.clear();
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) dopt.extrinsics.push_back(float(rig.cam1_from_cam0.R(a, b)));
    for (int a = 0; a < 3; ++a) dopt.extrinsics.push_back(float(rig.cam1_from_cam0.t(a)));
  }
  // Percentiles of a dense disparity (or residual) over the region.
  auto dense_percentiles = [&](const cv::Mat& d, double* lo, double* hi) {
    std::vector<float> v;
    for (int y = tri.region.y; y < tri.region.br().y; y += 2)
      for (int x = tri.region.x; x < tri.region.br().x; x += 2)
        if (std::isfinite(d.at<float>(y, x))) v.push_back(d.at<float>(y, x));
    if (v.size() <= 1000) return false;
    std::sort(v.begin(), v.end());
    *lo = v[size_t(0.002 * v.size())], *hi = v[size_t(0.998 * v.size())];
    return true;
  };
  const int nframes = int(seq.frames.size());
  std::unique_ptr<DisparityEstimator> estimator;  // from the search range (setup below)
  double t_rect = 0, t_disp = 0, t_tri = 0, t_plane = 0, t_grid = 0;
  // Raw network disparities of the frames around the current one (temporal fusion needs
  // t-1 and t+1; frames are processed in order, so each is computed once).
  std::map<int, cv::Mat> raw_cache;
  // The rectified pair of frame t+1, rectified for its network pass before frame t is done:
  // process() takes it from here instead of reading and rectifying the images again.
  std::map<int, std::pair<cv::Mat, cv::Mat>> rectified_ahead;
  auto raw_disparity = [&](int j, const cv::Mat* l, const cv::Mat* r) -> cv::Mat {
    if (auto it = raw_cache.find(j); it != raw_cache.end()) return it->second;
    cv::Mat lj, rj;
    if (!l) {
      const auto t0 = Clock::now();
      rectify(seq.frames[size_t(j)], &lj, &rj);
      rectified_ahead[j] = {lj, rj};
      t_rect += Since(t0);
      l = &lj, r = &rj;
    }
    // With --mask-fill the network sees the masked pixels as a smooth fill (with
    // --mask-paint-radius, wide masked regions painted as the training occluders), not as they
    // are; their disparities are dropped afterwards, as for SGBM (stereo/photometric.h
    // PrepareMaskedPixels). Off by default.
    // With --mask-cross-fill, masked pixels whose sea-plane match is kept in the other view
    // show that view's pixel first (plane_prior.h CrossFillMaskedPixels); the plane is the
    // guess of the smoothly filled pair.
    cv::Mat lf, rf;
    const bool fill = o.mask_fill && (!mask_left.empty() || !mask_right.empty());
    MaskFillOptions mf;
    mf.paint_radius = o.mask_paint_radius, mf.paint_dn = o.mask_paint_dn;
    if (fill) {
      lf = l->clone(), rf = r->clone();
      PrepareMaskedPair(&lf, &rf, mask_left, mask_right, mf, nullptr);
    }
    std::optional<DisparityPlane> guess;
    try {
      guess = EstimateDisparityPlane(fill ? lf : *l, fill ? rf : *r, band).plane;
      estimator->SetDisparityGuess(*guess);
    } catch (const Error& e) {
      WHVS_LOG_DEBUG("frame ", j, ": no sea-plane disparity guess (", e.what(), "); shift from the sparse range");
    }
    if (fill && o.mask_cross_fill && guess) {
      mf.cross = true;
      lf = l->clone(), rf = r->clone();
      PrepareMaskedPair(&lf, &rf, mask_left, mask_right, mf, &*guess);
    }
    if (fill) l = &lf, r = &rf;
    cv::Mat d = estimator->Compute(*l, *r);
    for (auto it = raw_cache.begin(); it != raw_cache.end();) it = it->first < j - 2 ? raw_cache.erase(it) : std::next(it);
    raw_cache[j] = d;
    return d;
  };
  auto neighbour = [&](int j) -> cv::Mat {
    if (j < 0 || j >= nframes) return {};
    try {
      return raw_disparity(j, nullptr, nullptr);
    } catch (const Error& e) {
      WHVS_LOG_WARN("frame ", j, ": not used for temporal fusion (", e.what(), ")");
      return {};
    }
  };
  auto process = [&](int i) {
    FrameData fd;
    auto t0 = Clock::now();
    cv::Mat left, right;
    const StereoFrame& fr = seq.frames[size_t(i)];
    stage = fr.cam0.empty() || fr.cam1.empty() ? FrameFailure::kMissingPartner : FrameFailure::kUnreadableImage;
    if (auto it = rectified_ahead.find(i); it != rectified_ahead.end()) {
      left = it->second.first, right = it->second.second;
      rectified_ahead.erase(it);
    } else {
      rectify(fr, &left, &right);
    }
    for (auto it = rectified_ahead.begin(); it != rectified_ahead.end();)
      it = it->first < i ? rectified_ahead.erase(it) : std::next(it);
    stage = FrameFailure::kDisparity;
    t_rect += Since(t0);
    t0 = Clock::now();
    if (o.write_rectified) {
      fd.left = left;
      fd.right = right;
    }
    if (plane_prior) {
      const DisparityPlaneFit fit = EstimateDisparityPlane(left, right, band);
      fd.disparity = AddPlaneDisparity(estimator->Compute(left, WarpRightByPlane(right, fit.plane)), fit.plane);
    } else if (whvs_net) {
      const cv::Mat cur = raw_disparity(i, &left, &right);
      fd.disparity = estimator->temporal() ? estimator->Fuse(neighbour(i - 1), cur, neighbour(i + 1)) : cur.clone();
    } else {
      fd.disparity = estimator->Compute(left, right);
    }
    if (!mask_left.empty()) {
      // A masked left pixel has no value (so the written disparity shows what can give points).
      fd.disparity.setTo(std::numeric_limits<float>::quiet_NaN(), drop_left == 0);
    }
    if (!mask_right.empty()) {
      // A left pixel whose match lands on a masked pixel of the right view is not sea.
      for (int v = 0; v < fd.disparity.rows; ++v) {
        float* d = fd.disparity.ptr<float>(v);
        const uint8_t* m = drop_right.ptr<uint8_t>(v);
        for (int u = 0; u < fd.disparity.cols; ++u) {
          if (!std::isfinite(d[u])) continue;
          const long ur = std::lround(u - d[u]);
          if (ur < 0 || ur >= fd.disparity.cols || !m[ur]) d[u] = std::numeric_limits<float>::quiet_NaN();
        }
      }
    }
    t_disp += Since(t0);
    t0 = Clock::now();
    stage = FrameFailure::kTriangulation;
    fd.cloud = TriangulateDisparity(fd.disparity, rect, left, inside, tri);
    RemoveOutliers(&fd.cloud, tri.stride, o.outliers);
    t_tri += Since(t0);
    return fd;
  };

  // ---- disparity search (rank 0), calibration pass (each rank the pass frames in its block,
  // as records in OUT.partial/pass), sea plane and grid (rank 0, from the pass records); or
  // all of it from the setup.json of an interrupted run. Every rank and every restart uses
  // exactly the same values.
  const bool cache_all = nframes <= 12;
  std::vector<FrameData> cache(cache_all ? size_t(nframes) : 0);  // each rank: its own pass frames
  Plane mean_plane;
  double spread = 0;
  std::string mode;
  GridSpec grid;
  std::vector<int> pass_frames;
  const std::string range_text = OnRootThenBroadcast(group, [&]() -> std::string {
    if (resumed_setup) {
      WHVS_LOG_INFO("disparity search, sea plane and grid: from ", (partial / "setup.json").string(),
                    " (the earlier run's)");
      return setup.dump();
    }
    if (plane_prior) {
      cv::Mat l, r;
      rectify(ref_frame, &l, &r);
      const DisparityPlaneFit fit = EstimateDisparityPlane(l, r, band);
      // The residual range: the sparse residuals widened (the waves change it between frames,
      // and the near field has few sparse matches), then checked against a dense residual.
      const double pad = std::max(8.0, 0.5 * (fit.residual_high - fit.residual_low));
      dopt.min_disparity = int(std::floor((fit.residual_low - pad) / 16)) * 16;
      dopt.num_disparities = int(std::ceil((fit.residual_high + pad) / 16)) * 16 - dopt.min_disparity;
      const cv::Mat res0 = DisparityEstimator::Create(dopt)->Compute(l, WarpRightByPlane(r, fit.plane));
      double lo = 0, hi = 0;
      if (dense_percentiles(res0, &lo, &hi)) {
        const double dpad = 0.25 * (hi - lo) + 4;
        dopt.min_disparity = std::min(dopt.min_disparity, int(std::floor((lo - dpad) / 16)) * 16);
        const int end = std::max(dopt.min_disparity + dopt.num_disparities, int(std::ceil((hi + dpad) / 16)) * 16);
        dopt.num_disparities = end - dopt.min_disparity;
      }
      WHVS_LOG_INFO("disparity: plane prior d = ", fit.plane.a, " u + ", fit.plane.b, " v + ", fit.plane.c, " (",
                    fit.inliers, " of ", fit.matches, " sparse matches, rms ", fit.residual_rms,
                    " px); residual search [", dopt.min_disparity, ", ", dopt.min_disparity + dopt.num_disparities,
                    ") px about it, per frame");
    } else if (whvs_net && dopt.num_disparities <= 0) {
      cv::Mat l, r;
      rectify(ref_frame, &l, &r);
      const DisparityRange sparse = EstimateDisparityRange(l(band), r(band), 0.6);
      dopt.min_disparity = sparse.min_disparity;
      dopt.num_disparities = sparse.num_disparities;
      WHVS_LOG_INFO("disparity: WHVS-Net on the region in ", dopt.strip_rows, "-row strips, right image shifted by "
                    "the sea-plane disparity per strip (sparse range [", dopt.min_disparity, ", ",
                    dopt.min_disparity + dopt.num_disparities, ") px where no plane fits)");
    } else if (dopt.num_disparities <= 0) {
      cv::Mat l, r;
      rectify(ref_frame, &l, &r);
      // 1. A generous range from sparse matches (they are fewer in the low-contrast near
      // field, so the percentiles underestimate the largest disparities)...
      const DisparityRange sparse = EstimateDisparityRange(l(band), r(band), 0.6);
      dopt.min_disparity = sparse.min_disparity;
      dopt.num_disparities = sparse.num_disparities;
      // 2. ...refined by the dense disparity of the first frame over the region: its 0.2 and
      // 99.8 percentiles widened by 15% of the span (waves change the range between frames).
      const cv::Mat d0 = DisparityEstimator::Create(dopt)->Compute(l, r);
      double lo = 0, hi = 0;
      if (dense_percentiles(d0, &lo, &hi)) {
        const double pad = 0.15 * (hi - lo) + 4;
        int dmin = std::max(0, int(std::floor((lo - pad) / 16)) * 16);
        int dmax = int(std::ceil((hi + pad) / 16)) * 16;
        // Where the dense result reaches the edge of the sparse range, keep that edge open.
        if (lo - dopt.min_disparity < 2) dmin = std::max(0, std::min(dmin, dopt.min_disparity - 16));
        if (dopt.min_disparity + dopt.num_disparities - hi < 2) dmax = std::max(dmax, dopt.min_disparity + dopt.num_disparities + 32);
        dopt.min_disparity = dmin;
        dopt.num_disparities = dmax - dmin;
      }
      WHVS_LOG_INFO("disparity range: sparse matches (", sparse.matches, ") [", sparse.min_disparity, ", ",
                    sparse.min_disparity + sparse.num_disparities, "), refined on frame 0: [", dopt.min_disparity, ", ",
                    dopt.min_disparity + dopt.num_disparities, ") px");
    }
    return nlohmann::json{{"min_disparity", dopt.min_disparity}, {"num_disparities", dopt.num_disparities},
                          {"focus_sigma0", ExactDouble(focus_sigmas.empty() ? 0.0 : focus_sigmas[0])}}
        .dump();
  });
  const nlohmann::json range_json = nlohmann::json::parse(range_text);
  dopt.min_disparity = range_json.at("min_disparity").get<int>();
  dopt.num_disparities = range_json.at("num_disparities").get<int>();
  estimator = DisparityEstimator::Create(dopt);
  estimator->SetMasks(mask_left, mask_right);  // WHVS-Net: no attention keys on masked pixels
  const bool setup_known = range_json.contains("mean_plane");  // resumed
  // ---- calibration pass: planes of up to 12 frames spread through the record -------------
  for (int k = 0; k < std::min(12, nframes); ++k) pass_frames.push_back(int(size_t(k) * nframes / std::min(12, nframes)));
  auto pass_path = [&](int i) { return partial / "pass" / FrameRecordPath(partial, i).filename(); };
  if (!setup_known) {
    const FrameBlock mine = SplitFrames(nframes, rank, ranks, 0);
    for (int i : pass_frames) {
      if (i < mine.begin || i >= mine.end) continue;
      if (ReadFrameRecord(pass_path(i), i, kAnyCellCount)) continue;  // an interrupted run's
      FrameRecord pr;  // report.plane: the frame's plane; eta: every 16th point (x, y, z), for the grid
      pr.position = i;
      const double r0 = t_rect, d0 = t_disp, tr0 = t_tri, p0 = t_plane;
      try {
        FrameData fd = process(i);
        const auto t0 = Clock::now();
        pr.report.plane = FitPlane(fd.cloud.points, o.plane_fit).plane;
        t_plane += Since(t0);
        pr.report.ok = true;
        for (size_t k = 0; k < fd.cloud.points.size(); k += 16)
          for (int c = 0; c < 3; ++c) pr.eta.push_back(fd.cloud.points[k][c]);
        if (!cache.empty()) cache[size_t(i)] = std::move(fd);
      } catch (const Error& e) {
        if (o.fail_on_bad_frame) throw;
        WHVS_LOG_WARN("frame ", i, ": ", e.what());
        pr.report.ok = false;
        pr.report.error = e.what();
      }
      pr.t_rectify = t_rect - r0, pr.t_disparity = t_disp - d0, pr.t_triangulate = t_tri - tr0;
      pr.t_plane = t_plane - p0;
      WriteFrameRecord(pass_path(i), pr);
    }
    group.Barrier();
  }
  const std::string setup_text = OnRootThenBroadcast(group, [&]() -> std::string {
    if (setup_known) return range_text;
    std::vector<Plane> pass_planes;
    std::vector<std::vector<Eigen::Vector3f>> pass_samples;  // every 16th point, for the grid
    std::string last_pass_error;
    double pass_t[4] = {0, 0, 0, 0};
    for (int i : pass_frames) {
      std::string why;
      const std::optional<FrameRecord> pr = ReadFrameRecord(pass_path(i), i, kAnyCellCount, &why);
      WHVS_CHECK(pr.has_value(), "calibration pass, frame ", i, ": ", why);
      pass_t[0] += pr->t_rectify, pass_t[1] += pr->t_disparity, pass_t[2] += pr->t_triangulate;
      pass_t[3] += pr->t_plane;
      if (!pr->report.ok) {
        last_pass_error = pr->report.error;
        continue;
      }
      pass_planes.push_back(pr->report.plane);
      std::vector<Eigen::Vector3f> sample(pr->eta.size() / 3);
      for (size_t k = 0; k < sample.size(); ++k) sample[k] = {pr->eta[3 * k], pr->eta[3 * k + 1], pr->eta[3 * k + 2]};
      pass_samples.push_back(std::move(sample));
    }
    std::vector<uint8_t> pass_good;
    if (o.fixed_plane) {
      // A given plane (a fixed rig's, calibrated once): no fit, every frame uses it.
      mean_plane = *o.fixed_plane;
      mode = "sequence";
      pass_good.assign(pass_planes.size(), 1);
      WHVS_LOG_INFO("sea plane: given (n = ", mean_plane.n.transpose(), ", d = ", mean_plane.d, ")");
    } else {
    WHVS_CHECK(!pass_planes.empty(), o.input.string(), ": no frame gave a sea plane (last error: ", last_pass_error,
               ")");
    // A robust mean plane: the planes within max_plane_tilt_deg of the component-wise median
    // normal (a frame whose plane fit locked onto a ship deck or a bank of mismatches is out).
    Eigen::Vector3d median_n;
    for (int c = 0; c < 3; ++c) {
      std::vector<double> v;
      for (const auto& p : pass_planes) v.push_back(p.n[c]);
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      median_n[c] = v[v.size() / 2];
    }
    std::vector<Plane> good;
    for (const auto& p : pass_planes) {
      pass_good.push_back(AngleDeg(p.n, median_n) <= o.max_plane_tilt_deg);
      if (pass_good.back()) good.push_back(p);
    }
    WHVS_CHECK(!good.empty(), o.input.string(), ": the per-frame sea planes disagree (none within ",
               o.max_plane_tilt_deg, " deg of their median)");
    mean_plane = AveragePlanes(good);
    for (const auto& p : good) spread = std::max(spread, AngleDeg(p.n, mean_plane.n));
    if (good.size() < pass_planes.size())
      WHVS_LOG_WARN(pass_planes.size() - good.size(), " of ", pass_planes.size(), " frames' planes are more than ",
                    o.max_plane_tilt_deg, " deg from the others and were left out of the mean plane");
    mode = o.plane_mode;
    if (mode == "auto") mode = spread <= o.plane_agreement_deg ? "sequence" : "frame";
    WHVS_LOG_INFO("sea plane: ", pass_planes.size(), " frames, normals within ", spread, " deg of their mean -> '",
                  mode, "' plane");
    }

    // ---- grid ------------------------------------------------------------------------------
    if (!o.grid_like.empty()) {
      NetcdfReader g(o.grid_like);
      const auto x = g.ReadDouble("x"), y = g.ReadDouble("y");
      WHVS_CHECK(x.size() >= 2 && y.size() >= 2, o.grid_like.string(), ": x and y need >= 2 points");
      grid.x0 = x.front(), grid.y0 = y.front(), grid.dx = x[1] - x[0];
      grid.nx = int(x.size()), grid.ny = int(y.size());
    } else if (o.grid_x_max > o.grid_x_min && o.grid_y_max > o.grid_y_min) {
      grid.x0 = o.grid_x_min, grid.y0 = o.grid_y_min, grid.dx = o.grid_dx;
      grid.nx = int(std::floor((o.grid_x_max - o.grid_x_min) / o.grid_dx + 1e-9)) + 1;
      grid.ny = int(std::floor((o.grid_y_max - o.grid_y_min) / o.grid_dx + 1e-9)) + 1;
    } else {
      // Around the points of all calibration-pass frames, each in its own sea frame (the
      // footprint moves with a ship's roll and pitch).
      std::vector<Eigen::Vector3f> pts;
      for (size_t f = 0; f < pass_samples.size(); ++f) {
        if (!pass_good[f]) continue;
        const Rigid3 s = SeaFromCam0(mode == "sequence" ? mean_plane : pass_planes[f]);
        for (const auto& p : pass_samples[f]) pts.push_back((s * p.cast<double>()).cast<float>());
      }
      grid = GridAround(pts, o.grid_dx);
    }

    nlohmann::json s = extr_json;
    s["min_disparity"] = dopt.min_disparity;
    s["num_disparities"] = dopt.num_disparities;
    s["focus_sigma0"] = range_json.at("focus_sigma0");
    s["pass_frames"] = pass_frames;
    for (const auto& p : pass_planes) s["pass_planes"].push_back(PlaneJson(p));
    s["pass_good"] = pass_good;
    s["mean_plane"] = PlaneJson(mean_plane);
    s["spread_deg"] = ExactDouble(spread);
    s["mode"] = mode;
    s["grid"] = {ExactDouble(grid.x0), ExactDouble(grid.y0), ExactDouble(grid.dx), grid.nx, grid.ny};
    s["pass_seconds"] = {pass_t[0], pass_t[1], pass_t[2], pass_t[3]};
    s["cache_all"] = cache_all;
    s["info"] = {{"mean_plane", {mean_plane.n.x(), mean_plane.n.y(), mean_plane.n.z(), mean_plane.d}},
                 {"disparity_range", {dopt.min_disparity, dopt.min_disparity + dopt.num_disparities}},
                 {"grid", {{"x0", grid.x0}, {"y0", grid.y0}, {"dx", grid.dx}, {"nx", grid.nx}, {"ny", grid.ny}}}};
    WriteSetupRecord(partial / "setup.json", s);
    return s.dump();
  });
  setup = nlohmann::json::parse(setup_text);
  mean_plane = PlaneFromJson(setup.at("mean_plane"));
  spread = FromExactDouble(setup.at("spread_deg"));
  mode = setup.at("mode").get<std::string>();
  {
    const auto& g = setup.at("grid");
    grid.x0 = FromExactDouble(g.at(0)), grid.y0 = FromExactDouble(g.at(1)), grid.dx = FromExactDouble(g.at(2));
    grid.nx = g.at(3).get<int>(), grid.ny = g.at(4).get<int>();
  }
  grid.Check();
  pass_frames = setup.at("pass_frames").get<std::vector<int>>();
  const std::vector<double> pass_seconds = setup.at("pass_seconds").get<std::vector<double>>();
  const double focus0 = FromExactDouble(setup.at("focus_sigma0"));
  if (rank == 0 && focus0 != 0)
    WHVS_LOG_INFO("focus: the ", focus0 > 0 ? "right" : "left", " view is sharper; blurred by sigma ",
                  std::fabs(focus0), " px to match the other (--no-match-focus to keep it)");
  summary.method = estimator->name();
  summary.plane_mode = mode;
  summary.mean_plane = mean_plane;
  // ---- frames: this rank's block; each finished frame is a record in OUT.partial/frames ---
  // (contiguous blocks; FrameBlock::read_begin/read_end are the frames with the halo a
  // temporal method would read around the block: SGBM reads only its own frame.)
  if (rank == 0) {
    if (o.write_disparity) fs::create_directories(partial / "disparity");
    if (o.write_ply) fs::create_directories(partial / "points");
    if (o.write_rectified) {
      fs::create_directories(partial / "rectified" / "left");
      fs::create_directories(partial / "rectified" / "right");
    }
  }
  group.Barrier();
  const FrameBlock block = SplitFrames(nframes, rank, ranks, /*halo=*/1);
  const size_t ncells = size_t(grid.nx) * size_t(grid.ny);
  const std::vector<float> nan_frame(ncells, std::numeric_limits<float>::quiet_NaN());
  char label[64];
  if (ranks > 1)
    std::snprintf(label, sizeof(label), "reconstruct rank %d/%d [%d, %d)", rank, ranks, block.begin, block.end);
  else
    std::snprintf(label, sizeof(label), "reconstruct");
  Progress progress(label, block.size(), "frames");
  progress.StartedAt(t_start);  // the setup computed frames too (the calibration pass)
  long computed = 0, skipped = 0;
  const fs::path progress_file = partial / "progress" / [&] {
    char name[32];
    std::snprintf(name, sizeof(name), "rank_%04d.json", rank);
    return std::string(name);
  }();
  auto write_progress = [&](bool done) {
    const double rate = progress.Rate();
    WriteJson(progress_file, {{"rank", rank}, {"ranks", ranks}, {"frames", {block.begin, block.end}},
                              {"done", progress.done()}, {"total", block.size()}, {"resumed", skipped},
                              {"computed", computed}, {"seconds", progress.ElapsedSeconds()},
                              {"frames_per_hour", 3600 * rate}, {"eta_seconds", progress.EtaSeconds()},
                              {"finished", done}});
  };
  for (int i = block.begin; i < block.end; ++i) {
    const fs::path rec_path = FrameRecordPath(partial, i);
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
    FrameRecord rec;
    rec.position = i;
    FrameReport& rep = rec.report;
    rep.index = seq.frames[size_t(i)].index;
    rep.time = seq.frames[size_t(i)].time;
    std::vector<float> eta = nan_frame;
    Plane plane = mean_plane;
    const double r0 = t_rect, d0 = t_disp, tr0 = t_tri, p0 = t_plane, g0 = t_grid;
    // The frame's optional outputs, written after the frame is done: a failure to write them
    // (a full disk) stops the run, it does not make a NaN frame.
    FrameData written;
    std::vector<Eigen::Vector3f> written_points;
    bool gridded = false;
    try {
        FrameData fd = !cache.empty() && !cache[size_t(i)].cloud.points.empty() ? std::move(cache[size_t(i)]) : process(i);
        auto t0 = Clock::now();
        stage = FrameFailure::kPlaneFit;
        if (mode == "frame") {
          const PlaneFit pf = FitPlane(fd.cloud.points, o.plane_fit);
          rep.plane_rms = pf.rms;
          rep.inlier_fraction = pf.inlier_fraction;
          if (AngleDeg(pf.plane.n, mean_plane.n) <= o.max_plane_tilt_deg) {
            plane = pf.plane;
          } else {
            WHVS_LOG_WARN("frame ", rep.index, ": its plane is ", AngleDeg(pf.plane.n, mean_plane.n),
                          " deg from the mean plane; using the mean plane");
          }
        }
        t_plane += Since(t0);
        t0 = Clock::now();
        stage = FrameFailure::kOther;
        const Rigid3 sea_from_cam0 = SeaFromCam0(plane);
        std::vector<Eigen::Vector3f> pts;
        pts.reserve(fd.cloud.points.size());
        for (const auto& p : fd.cloud.points) pts.push_back((sea_from_cam0 * p.cast<double>()).cast<float>());
        // Points far from the plane are not sea (ship structures, birds, mismatches): keep
        // |Z| < 8 robust standard deviations (MAD) of the elevations.
        std::vector<float> z(pts.size());
        for (size_t k = 0; k < pts.size(); ++k) z[k] = std::fabs(pts[k].z());
        if (!z.empty()) {
          std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
          const double limit = 8 * 1.4826 * z[z.size() / 2];
          size_t m = 0;
          for (const auto& p : pts)
            if (std::fabs(p.z()) < limit) pts[m++] = p;
          rep.off_plane_points = pts.size() - m;
          pts.resize(m);
        }
        const GriddedSurface gs = GridPoints(pts, grid, o.gridding);
        eta = gs.eta;
        t_grid += Since(t0);
        gridded = true;
        written.disparity = fd.disparity, written.left = fd.left, written.right = fd.right;
        if (o.write_ply) written_points = pts;
        long valid = 0;
        double s1 = 0, s2 = 0;
        for (float e : eta)
          if (std::isfinite(e)) ++valid, s1 += e, s2 += double(e) * e;
        rep.ok = valid > 0;
        if (!rep.ok) rep.error = "no grid cell received a point", rec.failure = FrameFailure::kNoGridPoints;
        rep.points = pts.size();
        rep.valid_grid_fraction = double(valid) / eta.size();
        rep.eta_std = valid > 1 ? std::sqrt(std::max(0.0, s2 / valid - (s1 / valid) * (s1 / valid))) : 0;
      } catch (const Error& e) {
        if (o.fail_on_bad_frame) throw;
        rep.ok = false;
        rep.error = e.what();
        rec.failure = stage;
        eta = nan_frame;
        WHVS_LOG_WARN("frame ", rep.index, ": ", e.what(), " (written as NaN)");
      }
      rep.plane = plane;
    if (gridded) {
      if (o.write_disparity) WritePfm(partial / "disparity" / FrameName(i, "pfm"), written.disparity);
      if (o.write_rectified) {
        WriteImage(partial / "rectified" / "left" / FrameName(i, "png"), written.left);
        WriteImage(partial / "rectified" / "right" / FrameName(i, "png"), written.right);
      }
      if (o.write_ply) WritePly(partial / "points" / FrameName(i, "ply"), written_points);
    }
    rec.eta = std::move(eta);
    rec.t_rectify = t_rect - r0, rec.t_disparity = t_disp - d0, rec.t_triangulate = t_tri - tr0;
    rec.t_plane = t_plane - p0, rec.t_grid = t_grid - g0;
    WriteFrameRecord(rec_path, rec);
    ++computed;
    progress.Advance();
    write_progress(false);
    if (o.stop_after_frames > 0 && computed >= o.stop_after_frames) {
      // Test hook (hidden option --stop-after-frames): die as a killed job does, now.
      std::fflush(nullptr);
      std::raise(SIGKILL);
    }
  }
  progress.Finish();
  write_progress(true);
  if (ranks > 1) WHVS_LOG_INFO("rank ", rank, ": ", computed, " frames computed, ", skipped, " resumed; waiting for the other ranks");
  group.Barrier();
  if (rank != 0) return summary;  // rank 0 assembles

  // ---- assembly (rank 0): eta.nc, planes.txt, summary.json from the records ---------------
  double sum_rect = 0, sum_disp = 0, sum_tri = 0, sum_plane = 0, sum_grid = 0;
  long resumed_frames = 0;
  std::vector<FrameFailure> failures;
  {
    // Frames found recorded by an earlier run, over all ranks (their progress files).
    for (int r = 0; r < ranks; ++r) {
      char name[32];
      std::snprintf(name, sizeof(name), "rank_%04d.json", r);
      std::error_code ec;
      if (fs::is_regular_file(partial / "progress" / name, ec))
        resumed_frames += ReadJson(partial / "progress" / name).value("resumed", 0L);
    }
    WriteWassCalibration(rig, partial / "config");
    NetcdfWriter nc(partial / "eta.nc");
    nc.AddDimension("time", 0);
    nc.AddDimension("y", size_t(grid.ny));
    nc.AddDimension("x", size_t(grid.nx));
    nc.AddDimension("plane_coefficient", 4);
    const std::string unit = summary.length_unit == "m" ? "m" : "1";
    nc.AddVariable("time", NcType::kDouble, {"time"});
    nc.SetAttribute("time", "units", "s");
    nc.SetAttribute("time", "long_name", "time since the first frame");
    nc.SetAttribute("time", "axis", "T");
    nc.AddVariable("x", NcType::kDouble, {"x"});
    nc.SetAttribute("x", "units", unit);
    nc.SetAttribute("x", "long_name", "sea-frame X (horizontal projection of cam0's optical axis)");
    nc.SetAttribute("x", "axis", "X");
    nc.AddVariable("y", NcType::kDouble, {"y"});
    nc.SetAttribute("y", "units", unit);
    nc.SetAttribute("y", "long_name", "sea-frame Y (Z x X, to the left of the view)");
    nc.SetAttribute("y", "axis", "Y");
    nc.AddVariable("eta", NcType::kFloat, {"time", "y", "x"});
    nc.SetFillValue("eta", std::numeric_limits<float>::quiet_NaN());
    nc.SetAttribute("eta", "units", unit);
    nc.SetAttribute("eta", "long_name", "sea surface elevation above the mean sea plane");
    nc.SetAttribute("eta", "standard_name", "sea_surface_height_above_mean_sea_level");
    nc.AddVariable("valid_fraction", NcType::kFloat, {"time"});
    nc.SetAttribute("valid_fraction", "long_name", "fraction of grid cells with a value");
    nc.SetAttribute("valid_fraction", "units", "1");
    nc.AddVariable("plane", NcType::kDouble, {"time", "plane_coefficient"});
    nc.SetAttribute("plane", "long_name", "sea plane nx, ny, nz, d (n . x + d = 0) in cam0 coordinates");
    nc.SetAttribute("plane", "units", "1");
    nc.SetAttribute("plane", "comment", "nx, ny, nz: unit normal (dimensionless); d: in the length unit of x and y ("
                    + summary.length_unit + ")");
    nc.AddVariable("status", NcType::kUByte, {"time"});
    nc.SetAttribute("status", "long_name", "1 = reconstructed, 0 = failed frame (NaN), see summary.json");
    nc.SetAttribute("status", "units", "1");
    nc.AddVariable("failure", NcType::kUByte, {"time"});
    nc.SetAttribute("failure", "long_name", "why a frame failed (0 = it did not); the reason text is in summary.json");
    nc.SetAttribute("failure", "flag_values", [] {
      std::vector<double> v;
      for (int k = 0; k <= int(FrameFailure::kLast); ++k) v.push_back(k);
      return v;
    }());
    nc.SetAttribute("failure", "flag_meanings", FrameFailureMeanings());
    nc.SetAttribute("failure", "units", "1");
    nc.SetAttribute("", "Conventions", "CF-1.8");
    nc.SetAttribute("", "title", "WHVS stereo reconstruction of the sea surface");
    nc.SetAttribute("", "source", std::string("whvs ") + WHVS_VERSION + " reconstruct");
    nc.SetAttribute("", "method", summary.method);
    nc.SetAttribute("", "plane_mode", mode);
    nc.SetAttribute("", "baseline", rig.Baseline());
    nc.SetAttribute("", "length_unit", summary.length_unit);
    nc.SetAttribute("", "extrinsics", summary.self_calibrated ? "self-calibrated" : "given");
    nc.SetAttribute("", "input", fs::absolute(o.input).string());
    nc.SetAttribute("", "gridding", o.gridding.interpolator);
    nc.SetAttribute("", "sea_frame", "Z up along the plane normal, Z = 0 on the mean plane, origin below cam0, "
                                     "X along cam0's view");
    nc.SetAttribute("", "disparity_search", plane_prior ? "residual about the per-frame sea-plane disparity (plane prior)"
                                                         : "full range in every pixel");
    nc.SetAttribute("", "disparity_range", std::vector<double>{double(dopt.min_disparity),
                                                               double(dopt.min_disparity + dopt.num_disparities)});
    nc.EndDefine();
    std::vector<double> xs(size_t(grid.nx)), ys(size_t(grid.ny));
    for (int i = 0; i < grid.nx; ++i) xs[size_t(i)] = grid.x(i);
    for (int j = 0; j < grid.ny; ++j) ys[size_t(j)] = grid.y(j);
    nc.Write("x", xs);
    nc.Write("y", ys);
    WHVS_LOG_INFO("assembling ", (partial / "eta.nc").string(), " from ", nframes, " frame records");
    for (int i = 0; i < nframes; ++i) {
      std::string why;
      const std::optional<FrameRecord> r = ReadFrameRecord(FrameRecordPath(partial, i), i, ncells, &why);
      WHVS_CHECK(r.has_value(), "frame ", i, ": no valid record after every rank finished (", why,
                 "); rerun the same command to compute it");
      const FrameReport& rep = r->report;
      const std::vector<double> tv{rep.time};
      nc.WriteSlab("time", {size_t(i)}, {1}, tv.data());
      nc.WriteSlab("eta", {size_t(i), 0, 0}, {1, size_t(grid.ny), size_t(grid.nx)}, r->eta.data());
      const std::vector<float> vf{float(rep.valid_grid_fraction)};
      nc.WriteSlab("valid_fraction", {size_t(i)}, {1}, vf.data());
      const std::vector<double> pc{rep.plane.n.x(), rep.plane.n.y(), rep.plane.n.z(), rep.plane.d};
      nc.WriteSlab("plane", {size_t(i), 0}, {1, 4}, pc.data());
      const std::vector<uint8_t> st{uint8_t(rep.ok ? 1 : 0)};
      nc.WriteSlab("status", {size_t(i)}, {1}, st.data());
      const std::vector<uint8_t> fl{uint8_t(rep.ok ? FrameFailure::kNone : r->failure)};
      nc.WriteSlab("failure", {size_t(i)}, {1}, fl.data());
      failures.push_back(rep.ok ? FrameFailure::kNone : r->failure);
      sum_rect += r->t_rectify, sum_disp += r->t_disparity, sum_tri += r->t_triangulate;
      sum_plane += r->t_plane, sum_grid += r->t_grid;
      summary.frames.push_back(rep);
    }
    {
      // The failed frames and their reasons, also as text in eta.nc (the first 200).
      std::string text;
      int listed = 0, failed = 0;
      for (size_t k = 0; k < summary.frames.size(); ++k) {
        if (summary.frames[k].ok) continue;
        if (++failed > 200) continue;
        ++listed;
        text += "frame " + std::to_string(summary.frames[k].index) + " (" + FrameFailureName(failures[k]) + "): " +
                summary.frames[k].error + "\n";
      }
      if (failed > listed) text += "... and " + std::to_string(failed - listed) + " more (summary.json)\n";
      if (failed > 0) nc.SetAttribute("", "failed_frames", text);
    }
    const double n = std::max(1, nframes);
    const double n_rect = n + pass_frames.size() * (setup.at("cache_all").get<bool>() ? 0 : 1);
    summary.t_rectify = (pass_seconds[0] + sum_rect) / n_rect;
    summary.t_disparity = (pass_seconds[1] + sum_disp) / n_rect;
    summary.t_triangulate = (pass_seconds[2] + sum_tri) / n_rect;
    summary.t_plane = (pass_seconds[3] + sum_plane) / n;
    summary.t_grid = sum_grid / n;
    summary.seconds = Since(t_start);
    nc.SetAttribute("", "sea_from_cam0_of_mean_plane", [&] {
      const Rigid3 s = SeaFromCam0(mean_plane);
      std::vector<double> v;
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) v.push_back(s.R(r, c));
        v.push_back(s.t(r));
      }
      return v;
    }());
    nc.Close();
    ThrowIfNoFrameReconstructed(summary.frames, failures, partial);
    if (o.wass_compat) AddWassLayout(partial / "eta.nc", WassLayoutMetaFor(rig, seq, seq_options.fps));

    // planes.txt and summary.json
    {
      std::ostringstream os;
      os << "# sea planes n . x + d = 0 in cam0 coordinates (" << summary.length_unit << "); mode " << mode << "\n";
      os << "# mean nx ny nz d: " << mean_plane.n.transpose() << " " << mean_plane.d << "\n";
      os << "# frame time nx ny nz d status\n";
      for (const auto& f : summary.frames)
        os << f.index << " " << f.time << " " << f.plane.n.x() << " " << f.plane.n.y() << " " << f.plane.n.z() << " "
           << f.plane.d << " " << (f.ok ? "ok" : "failed") << "\n";
      const std::string text = os.str();
      WriteAtomically(partial / "planes.txt", [&](const fs::path& tmp) { std::ofstream(tmp) << text; });
    }
    nlohmann::json j;
    j["software"] = std::string("whvs ") + WHVS_VERSION;
    j["method"] = summary.method;
    j["plane_mode"] = mode;
    j["plane_spread_deg"] = spread;
    j["self_calibrated"] = summary.self_calibrated;
    j["baseline"] = summary.baseline;
    j["length_unit"] = summary.length_unit;
    j["disparity_search"] = plane_prior ? "plane_prior" : "full";
    j["disparity_range"] = {dopt.min_disparity, dopt.min_disparity + dopt.num_disparities};
    j["region"] = {tri.region.x, tri.region.y, tri.region.width, tri.region.height};
    j["grid"] = {{"x0", grid.x0}, {"y0", grid.y0}, {"dx", grid.dx}, {"nx", grid.nx}, {"ny", grid.ny}};
    j["seconds_per_frame"] = {{"rectify", summary.t_rectify}, {"disparity", summary.t_disparity},
                              {"triangulate", summary.t_triangulate}, {"plane", summary.t_plane},
                              {"grid", summary.t_grid}};
    j["seconds"] = summary.seconds;
    j["ranks"] = ranks;
    j["frames_resumed"] = resumed_frames;
    j["failed_frames"] = nlohmann::json::array();
    for (size_t k = 0; k < summary.frames.size(); ++k)
      if (!summary.frames[k].ok)
        j["failed_frames"].push_back({{"index", summary.frames[k].index}, {"time", summary.frames[k].time},
                                      {"failure", FrameFailureName(failures[k])},
                                      {"error", summary.frames[k].error}});
    for (const auto& f : summary.frames) {
      nlohmann::json fj = {{"index", f.index}, {"time", f.time}, {"ok", f.ok}, {"points", f.points},
                           {"valid_grid_fraction", f.valid_grid_fraction}, {"eta_std", f.eta_std},
                           {"off_plane_points", f.off_plane_points},
                           {"plane", {f.plane.n.x(), f.plane.n.y(), f.plane.n.z(), f.plane.d}},
                           {"plane_rms", f.plane_rms}};
      if (!f.ok) fj["error"] = f.error, fj["failure"] = FrameFailureName(failures[size_t(&f - summary.frames.data())]);
      j["frames"].push_back(fj);
    }
    WriteJson(partial / "summary.json", j);
  }
  // OUT.partial -> OUT (an existing OUT only with --overwrite, checked by Check()), then the
  // run's bookkeeping goes.
  {
    std::error_code ec;
    RemoveTemporaryFiles(partial);
    ReplaceFolder(partial, o.out);
    for (const char* name : {"frames", "pass", "progress", "manifest.json", "setup.json"}) fs::remove_all(o.out / name, ec);
  }
  } catch (...) {
    keep_or_remove_partial();
    throw;
  }
  return summary;
}

}  // namespace whvs
