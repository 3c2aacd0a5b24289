#include "whvs/pipeline/reconstruct_setup.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "whvs/camera/wass_calibration.h"
#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/core/logging.h"
#include "whvs/core/version.h"
#include "whvs/geometry/self_calibration.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/pipeline/frame_reconstructor.h"
#include "whvs/stereo/photometric.h"
#include "whvs/stereo/plane_prior.h"
#include "whvs/pipeline/reconstruct_options.h"

namespace whvs {
namespace fs = std::filesystem;

nlohmann::json PlaneJson(const Plane& p) {
  return {ExactDouble(p.n.x()), ExactDouble(p.n.y()), ExactDouble(p.n.z()), ExactDouble(p.d)};
}
Plane PlaneFromJson(const nlohmann::json& j) {
  Plane p;
  for (int c = 0; c < 3; ++c) p.n[c] = FromExactDouble(j.at(c));
  p.d = FromExactDouble(j.at(3));
  return p;
}

nlohmann::json ReconstructManifest(const ReconstructOptions& o, const StereoSequence& seq) {
  nlohmann::json m;
  m["software"] = std::string("whvs ") + WHVS_VERSION;
  m["input"] = fs::absolute(o.input).string();
  m["options"] = ReconstructSettingsJson(o);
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
                 {"paths_sizes_times_fnv1a64", HashHex(h)}};
  nlohmann::json cfg = nlohmann::json::object();
  std::error_code ec;
  if (fs::is_directory(seq.config_dir, ec)) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(seq.config_dir))
      if (e.is_regular_file()) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) cfg[f.filename().string()] = HashHex(HashFile(f));
  }
  m["config"] = cfg;
  for (const auto& [key, path] : {std::pair<const char*, fs::path>{"mask_fnv1a64", o.mask},
                                  {"mask1_fnv1a64", o.mask1}, {"grid_like_fnv1a64", o.grid_like}})
    m[key] = path.empty() ? "" : HashHex(HashFile(path));
  return m;
}

namespace {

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

}  // namespace

// setup.json carries the checksum of its own content: a damaged or edited file is refused
// instead of resuming with values the run did not compute.
constexpr const char* kSetupChecksum = "content_fnv1a64";

void WriteSetupRecord(const fs::path& path, nlohmann::json s) {
  s.erase(kSetupChecksum);
  const std::string body = s.dump();
  s[kSetupChecksum] = HashHex(Fnv1a64(body.data(), body.size()));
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
  WHVS_CHECK(HashHex(Fnv1a64(body.data(), body.size())) == recorded, path.string(),
             ": checksum mismatch (the file was damaged or edited after the run wrote it)", how);
  return s;
}

ReconstructInputs OpenReconstructInputs(const ReconstructOptions& o) {
  ReconstructInputs in;
  in.sequence_options = o.sequence;
  if (in.sequence_options.fps <= 0 && fs::exists(o.input / "run.json")) {
    // A `whvs synth` folder records its frame rate.
    const nlohmann::json run = ReadJson(o.input / "run.json");
    if (run.contains("fps")) in.sequence_options.fps = run["fps"];
  }
  // A frame a camera dropped is a bad frame, not the end of the run (unless
  // --fail-on-bad-frame).
  in.sequence_options.keep_unpaired = !o.fail_on_bad_frame;
  in.sequence = OpenStereoSequence(o.input, in.sequence_options);
  WHVS_CHECK(!in.sequence.frames.empty(), o.input.string(), ": no frames selected");
  in.rig = ReadWassCalibration(in.sequence.config_dir, 1, 1, &in.has_extrinsics);  // the size follows
  in.image_size = SequenceImageSize(in.sequence, in.rig);
  const int W = in.image_size.width, H = in.image_size.height;
  in.rig.cam0.width = in.rig.cam1.width = W;
  in.rig.cam0.height = in.rig.cam1.height = H;
  in.reference_frame = FirstUsableFrame(in.sequence, in.image_size, o.input);
  if (const cv::Rect& r = o.triangulation.region; r.area() > 0)  // checked before any long work
    WHVS_CHECK((r & cv::Rect(0, 0, W, H)) == r && r.width >= 32 && r.height >= 32, "--region: u ", r.x, "..",
               r.br().x, ", v ", r.y, "..", r.br().y, " is not a region of at least 32 x 32 px inside the ", W, "x",
               H, " image");
  // User masks (raw geometry, 0 = not sea: ship, railing, dark lens corners), per camera.
  for (int c = 0; c < 2; ++c) {
    const fs::path& path = c == 0 ? o.mask : o.mask1;
    if (path.empty()) continue;
    cv::Mat& m = in.user_mask[c];
    m = ReadGrayImage(path);
    WHVS_CHECK(m.cols == W && m.rows == H, path.string(), ": mask of cam", c, " is ", m.cols, "x", m.rows,
               ", expected the image size ", W, "x", H);
    WHVS_CHECK(cv::countNonZero(m) > 0, path.string(), ": the mask of cam", c,
               " excludes every pixel (0 = not sea; expected sea pixels > 0)");
  }
  return in;
}

namespace {

// Rank 0's part of PrepareRunFolder: "" for a fresh folder or a resumed one without setup,
// else the resumed setup.json (text).
std::string OpenOrResumePartial(const ReconstructOptions& o, const ReconstructInputs& in, RunFolder* run) {
  const fs::path& partial = run->partial;
  std::error_code ec;
  if (fs::exists(partial, ec)) {
    const size_t records = CountRecords(partial);
    const bool has_manifest = fs::is_regular_file(partial / "manifest.json", ec);
    WHVS_CHECK(has_manifest || IsWhvsOutputFolder(partial), partial.string(), ": exists and was not written by "
               "WHVS (no ", kOutputMarker, " marker, no manifest.json); remove it yourself or choose another --out");
    const std::string diff = ManifestDifference(partial, run->manifest);
    if (diff.empty() && !o.restart) {
      WHVS_LOG_INFO("resuming ", partial.string(), ": ", records, " of ", in.sequence.frames.size(),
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
  WriteJson(partial / "manifest.json", run->manifest);
  run->fresh = true;
  return "";
}

}  // namespace

RunFolder PrepareRunFolder(ProcessGroup& group, const ReconstructOptions& o, const ReconstructInputs& in) {
  RunFolder run;
  run.partial = PartialFolderFor(o.out);
  run.manifest = ReconstructManifest(o, in.sequence);
  const std::string prepared = OnRootThenBroadcast(group, [&] { return OpenOrResumePartial(o, in, &run); });
  if (!prepared.empty()) run.resumed_setup = nlohmann::json::parse(prepared);
  return run;
}

void KeepOrRemovePartial(const RunFolder& run, int nframes, int rank) {
  if (rank != 0) return;
  std::error_code ec;
  const size_t records = CountRecords(run.partial);
  if (records == 0 && run.fresh) {
    fs::remove_all(run.partial, ec);
  } else if (fs::exists(run.partial, ec)) {
    WHVS_LOG_WARN(run.partial.string(), " kept: ", records, " of ", nframes,
                  " frames recorded; rerun the same command to continue");
  }
}

namespace {

// Up to 6 frames spread through the record with both images readable at the image size, and
// the user masks beside each: the self-calibration's input.
SelfCalibrationResult SelfCalibrate(const ReconstructOptions& o, const ReconstructInputs& in) {
  const StereoSequence& seq = in.sequence;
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
      if (a.size() != in.image_size || b.size() != in.image_size) continue;
      c0.push_back(a), c1.push_back(b);
      m0.push_back(in.user_mask[0]), m1.push_back(in.user_mask[1]);
      break;
    }
  }
  SelfCalibrationOptions sc = o.self_calibration;
  sc.baseline = o.baseline;
  return EstimateExtrinsics(in.rig, c0, c1, m0, m1, sc);
}

Rigid3 ExtrinsicsFromRecord(const nlohmann::json& s) {
  Rigid3 x;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) x.R(r, c) = FromExactDouble(s.at("cam1_from_cam0_R").at(3 * r + c));
    x.t[r] = FromExactDouble(s.at("cam1_from_cam0_t").at(r));
  }
  return x;
}

// Rank 0's part of ResolveExtrinsics: the record (exact) as text.
std::string ExtrinsicsRecord(const ReconstructOptions& o, const ReconstructInputs& in,
                             const nlohmann::json& resumed_setup) {
  Rigid3 x = in.rig.cam1_from_cam0;
  bool self_calibrated = false;
  if (!resumed_setup.is_null()) {
    self_calibrated = resumed_setup.at("self_calibrated").get<bool>();
    x = ExtrinsicsFromRecord(resumed_setup);
    if (!in.has_extrinsics) WHVS_LOG_INFO("extrinsics: the self-calibration of the earlier run (setup.json)");
  } else if (!in.has_extrinsics) {
    WHVS_LOG_INFO("no ext_R.xml/ext_T.xml in ", in.sequence.config_dir.string(), ": self-calibrating the extrinsics");
    const SelfCalibrationResult r = SelfCalibrate(o, in);
    x = r.cam1_from_cam0;
    self_calibrated = true;
    WHVS_LOG_INFO("self-calibration: ", r.inliers, " inliers of ", r.matches, " matches over ", r.frames_used,
                  " frames, rms epipolar error ", r.rms_epipolar_px, " px");
  } else if (o.baseline > 0) {
    const double b = in.rig.Baseline();
    WHVS_CHECK(std::fabs(b - 1.0) < 1e-3, "--baseline: the given ext_T.xml has length ", b,
               " (metres already); --baseline only rescales a unit-length T");
    x.t *= o.baseline;
  }
  nlohmann::json e;
  e["self_calibrated"] = self_calibrated;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) e["cam1_from_cam0_R"].push_back(ExactDouble(x.R(r, c)));
  }
  for (int r = 0; r < 3; ++r) e["cam1_from_cam0_t"].push_back(ExactDouble(x.t[r]));
  return e.dump();
}

}  // namespace

Extrinsics ResolveExtrinsics(ProcessGroup& group, const ReconstructOptions& o, const ReconstructInputs& in,
                             const nlohmann::json& resumed_setup) {
  Extrinsics e;
  e.record = nlohmann::json::parse(OnRootThenBroadcast(group, [&] { return ExtrinsicsRecord(o, in, resumed_setup); }));
  e.self_calibrated = e.record.at("self_calibrated").get<bool>();
  e.cam1_from_cam0 = ExtrinsicsFromRecord(e.record);
  return e;
}

namespace {

// For each raw (distorted) pixel of `cam`, where it lies in the rectified image (rotation
// rect_from_cam, intrinsics Kr): the maps that take a rectified image back to raw geometry.
void RawFromRectifiedMaps(const Camera& cam, const Eigen::Matrix3d& rect_from_cam, const Eigen::Matrix3d& Kr,
                          cv::Mat* mapx, cv::Mat* mapy) {
  mapx->create(cam.height, cam.width, CV_32FC1);
  mapy->create(cam.height, cam.width, CV_32FC1);
  const Eigen::Matrix3d M = Kr * rect_from_cam;
#pragma omp parallel for schedule(static)
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      const Eigen::Vector3d p = M * cam.PixelToRay(Eigen::Vector2d(x, y));
      const bool ok = p.z() > 1e-9;
      mapx->at<float>(y, x) = ok ? float(p.x() / p.z()) : -1.f;
      mapy->at<float>(y, x) = ok ? float(p.y() / p.z()) : -1.f;
    }
}

}  // namespace

RectifiedGeometry MakeRectifiedGeometry(const ReconstructOptions& o, const StereoRig& rig,
                                        const ReconstructInputs& in) {
  RectifiedGeometry g;
  const int W = in.image_size.width, H = in.image_size.height;
  g.image_size = in.image_size;
  g.rect = ComputeRectification(rig, 0.0);
  g.swap = !g.rect.cam0_is_left;
  // The masks in rectified geometry, as left (reference) and right views.
  cv::Mat mask_rect[2];
  for (int c = 0; c < 2; ++c)
    if (!in.user_mask[c].empty())
      cv::remap(in.user_mask[c], mask_rect[c], c == 0 ? g.rect.map0x : g.rect.map1x,
                c == 0 ? g.rect.map0y : g.rect.map1y, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  g.mask_left = mask_rect[g.swap ? 1 : 0], g.mask_right = mask_rect[g.swap ? 0 : 1];
  // The masks that decide which disparities are dropped: with --mask-drop-margin, wide
  // masked regions grown by the margin (stereo/photometric.h GrowLargeMaskedRegions).
  g.drop_left = GrowLargeMaskedRegions(g.mask_left, o.mask_drop_margin);
  g.drop_right = GrowLargeMaskedRegions(g.mask_right, o.mask_drop_margin);
  // Pixels of the rectified left image that come from inside the raw image.
  cv::Mat ones(H, W, CV_8UC1, cv::Scalar(255));
  cv::remap(ones, g.inside, g.swap ? g.rect.map1x : g.rect.map0x, g.swap ? g.rect.map1y : g.rect.map0y,
            cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  cv::erode(g.inside, g.inside, cv::Mat(), cv::Point(-1, -1), 2);
  g.in_view = g.inside.clone();
  if (!g.mask_left.empty()) g.inside &= g.mask_left;
  g.triangulation = o.triangulation;
  cv::Rect& region = g.triangulation.region;
  if (region.area() == 0) {
    // The paper's reconstruction region u in [412, 2044), v in [389, 1669) of 2456 x 2058,
    // scaled to this image size.
    const double sx = W / 2456.0, sy = H / 2058.0;
    region = cv::Rect(int(412 * sx), int(389 * sy), int(1632 * sx), int(1280 * sy));
  }
  region &= cv::Rect(0, 0, W, H);
  g.band = cv::Rect(0, region.y, W, region.height);
  g.left_camera = g.swap ? 1 : 0;
  if (o.write_masks) RawFromRectifiedMaps(g.swap ? rig.cam1 : rig.cam0, g.swap ? g.rect.rect1_from_cam1 : g.rect.rect0_from_cam0,
                                          g.rect.Kr, &g.raw_from_rect_x, &g.raw_from_rect_y);
  return g;
}

std::vector<int> CalibrationPassFrames(int nframes) {
  std::vector<int> frames;
  for (int k = 0; k < std::min(12, nframes); ++k) frames.push_back(int(size_t(k) * nframes / std::min(12, nframes)));
  return frames;
}

ReconstructSetup SetupFromRecord(const nlohmann::json& record, const DisparityOptions& disparity, bool plane_prior) {
  ReconstructSetup s;
  s.record = record;
  s.disparity = disparity;
  s.disparity.min_disparity = record.at("min_disparity").get<int>();
  s.disparity.num_disparities = record.at("num_disparities").get<int>();
  s.plane_prior = plane_prior;
  s.mean_plane = PlaneFromJson(record.at("mean_plane"));
  s.spread_deg = FromExactDouble(record.at("spread_deg"));
  s.mode = record.at("mode").get<std::string>();
  const auto& g = record.at("grid");
  s.grid.x0 = FromExactDouble(g.at(0)), s.grid.y0 = FromExactDouble(g.at(1)), s.grid.dx = FromExactDouble(g.at(2));
  s.grid.nx = g.at(3).get<int>(), s.grid.ny = g.at(4).get<int>();
  s.grid.Check();
  s.pass_frames = record.at("pass_frames").get<std::vector<int>>();
  s.pass_seconds = record.at("pass_seconds").get<std::vector<double>>();
  s.focus_sigma0 = FromExactDouble(record.at("focus_sigma0"));
  s.cache_all = record.at("cache_all").get<bool>();
  return s;
}

}  // namespace whvs
