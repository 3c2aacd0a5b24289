#include "whvs/pipeline/reconstruct.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include <opencv2/imgproc.hpp>
#include <nlohmann/json.hpp>
#include "whvs/pipeline/synth_sequence.h"
#include "whvs/synth/test_scenes.h"

namespace whvs {
namespace {
namespace fs = std::filesystem;

fs::path TempRoot() {
  static const fs::path d = fs::temp_directory_path() / ("whvs_reconstruct_test_" + std::to_string(::getpid()));
  return d;
}

// A synthetic sequence at the paper's resolution (3 frames at 4 Hz), made once: at lower
// resolutions the stereo noise (dZ = Z^2 dd / (f B): 0.18 m per px of disparity error at
// 30 m with f = 2460 px, twice that at half resolution) swamps a 0.45 m sea.
const fs::path& SynthRun() {
  static const fs::path out = [] {
    SynthOptions o;
    o.scene = testing::ScaledScene("A1", 1.0);
    o.scene.sea.seed = 101;  // held out: not a seed any other test uses
    o.scene.grid.dx = 0.2;
    o.frames = 3;
    o.fps = 4;
    o.velocity = false;
    o.preview = false;
    o.out = TempRoot() / "synth";
    fs::remove_all(o.out);
    fs::create_directories(TempRoot());
    RunSynth(o);
    return o.out;
  }();
  return out;
}

struct EtaComparison {
  double rmse = 0, std_gt = 0, coverage = 0;
};

EtaComparison Compare(const fs::path& pred, const fs::path& gt) {
  NetcdfReader a(pred), b(gt);
  const auto e = a.ReadFloat("eta"), g = b.ReadFloat("eta");
  const auto valid = b.ReadDouble("valid");
  EXPECT_EQ(e.size(), g.size());
  const size_t cells = valid.size();
  double se = 0, sg = 0, mg = 0;
  long n = 0, in_footprint = 0;
  for (size_t k = 0; k < e.size() && k < g.size(); ++k) {
    if (valid[k % cells] < 0.5) continue;
    ++in_footprint;
    if (!std::isfinite(e[k])) continue;
    se += (e[k] - g[k]) * (e[k] - g[k]);
    sg += g[k] * g[k];
    mg += g[k];
    ++n;
  }
  EtaComparison c;
  c.rmse = std::sqrt(se / std::max(1L, n));
  c.std_gt = std::sqrt(std::max(0.0, sg / std::max(1L, n) - std::pow(mg / std::max(1L, n), 2)));
  c.coverage = double(n) / std::max(1L, in_footprint);
  return c;
}

// The printed summary: a line per frame for short runs; for a long record the failed frames
// and the extremes only (each named), not hundreds of lines.
TEST(Reconstruct, SummaryListsFramesOnlyForShortRuns) {
  auto summary = [](int n) {
    ReconstructSummary s;
    s.method = "sgbm", s.plane_mode = "sequence", s.length_unit = "m", s.baseline = 2;
    s.mean_plane.n = {0, 0, 1};
    for (int i = 0; i < n; ++i) {
      FrameReport f;
      f.index = i, f.time = 0.25 * i, f.ok = i != 7 && i != 9;
      f.error = "no sea points";
      f.plane.n = {0, 0, 1}, f.points = 1000, f.valid_grid_fraction = i == 30 ? 0.1 : 0.5;
      f.eta_std = i == 40 ? 0.3 : 0.1;
      s.frames.push_back(f);
    }
    return s.Format();
  };
  auto lines = [](const std::string& t, const std::string& what) {
    size_t n = 0;
    for (size_t p = t.find(what); p != std::string::npos; p = t.find(what, p + 1)) ++n;
    return n;
  };
  const std::string short_run = summary(12);
  EXPECT_EQ(lines(short_run, "  frame "), 12u);
  EXPECT_EQ(lines(short_run, "FAILED"), 2u);
  const std::string long_run = summary(400);
  EXPECT_EQ(lines(long_run, "FAILED"), 2u);
  EXPECT_EQ(lines(long_run, "  frame "), 5u);  // 2 failed + 3 extremes
  EXPECT_NE(long_run.find("frame   30 t=   7.500 s"), std::string::npos);
  EXPECT_NE(long_run.find("fewest valid cells"), std::string::npos);
  EXPECT_NE(long_run.find("frame   40"), std::string::npos);
  EXPECT_NE(long_run.find("largest std(eta)"), std::string::npos);
  EXPECT_NE(long_run.find("398 of 400 reconstructed"), std::string::npos);
}

TEST(Reconstruct, SgbmRecoversTheSyntheticSea) {
  ReconstructOptions o;
  o.input = SynthRun();
  o.out = TempRoot() / "sgbm";
  o.overwrite = true;
  o.grid_like = SynthRun() / "gt" / "eta.nc";
  o.write_disparity = true;
  o.left_right_every = 2;
  const ReconstructSummary s = RunReconstruct(o);
  ASSERT_EQ(s.frames.size(), 3u);
  for (const auto& f : s.frames) EXPECT_TRUE(f.ok) << f.error;
  EXPECT_EQ(s.length_unit, "m");
  EXPECT_FALSE(s.self_calibrated);
  EXPECT_EQ(s.plane_mode, "sequence");  // the default: a fixed rig
  const EtaComparison c = Compare(o.out / "eta.nc", SynthRun() / "gt" / "eta.nc");
  std::printf("[ info ] sgbm: eta rmse %.4f m (gt std %.4f m), coverage %.3f\n", c.rmse, c.std_gt, c.coverage);
  // SGBM's ~0.7 px disparity errors give 0.03-0.13 m per point over 10-33 m, averaged over
  // the points of each 0.2 m cell (tens in the near field, a few in the far field).
  // Measured with the plane prior: rmse 0.045 m = 0.44 of the GT std (0.60 with the full
  // range search before it).
  EXPECT_LT(c.rmse, 0.52 * c.std_gt);
  EXPECT_GT(c.coverage, 0.8);
  EXPECT_TRUE(fs::exists(o.out / "disparity" / "000002.pfm"));
  EXPECT_TRUE(fs::exists(o.out / "summary.json"));
  EXPECT_TRUE(fs::exists(o.out / "planes.txt"));
  // The left-right check on frames 0 and 2 (every 2nd): SGBM run on the mirrored pair finds the
  // same matches to within a pixel on most of the region.
  std::ifstream in(o.out / "summary.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_TRUE(j["frames"][1]["left_right"].is_null());
  for (int k : {0, 2}) {
    const nlohmann::json& lr = j["frames"][k]["left_right"];
    ASSERT_TRUE(lr.is_object()) << k;
    std::printf("[ info ] frame %d left-right: median %.3f px, within 1 px %.3f, unmatched %.3f\n", k,
                lr["median_abs_px"].get<double>(), lr["consistent_fraction"].get<double>(),
                lr["unmatched_fraction"].get<double>());
    // Measured 0.96 of the compared within 1 px, median 0.07 px (SGBM's 1/16 px steps), 0.6% unmatched.
    EXPECT_GT(lr["consistent_fraction"].get<double>(), 0.85);
    EXPECT_LT(lr["median_abs_px"].get<double>(), 0.25);
    EXPECT_LT(lr["unmatched_fraction"].get<double>(), 0.1);
  }
  EXPECT_GT(j["seconds_per_frame"]["left_right"].get<double>(), 0);
}

TEST(Reconstruct, SelfCalibratesWithoutExtrinsics) {
  const fs::path in = TempRoot() / "noext";
  fs::remove_all(in);
  fs::create_directories(in);
  for (const char* d : {"cam0", "cam1", "config"}) fs::copy(SynthRun() / d, in / d, fs::copy_options::recursive);
  fs::remove(in / "config" / "ext_R.xml");
  fs::remove(in / "config" / "ext_T.xml");
  ReconstructOptions o;
  o.input = in;
  o.out = TempRoot() / "noext_out";
  o.overwrite = true;
  o.baseline = 2.03;
  o.grid_like = SynthRun() / "gt" / "eta.nc";
  const ReconstructSummary s = RunReconstruct(o);
  EXPECT_TRUE(s.self_calibrated);
  EXPECT_NEAR(s.baseline, 2.03, 1e-9);
  const EtaComparison c = Compare(o.out / "eta.nc", SynthRun() / "gt" / "eta.nc");
  std::printf("[ info ] self-calibrated: eta rmse %.4f m (gt std %.4f m), coverage %.3f\n", c.rmse, c.std_gt,
              c.coverage);
  EXPECT_LT(c.rmse, 0.65 * c.std_gt);
  EXPECT_TRUE(fs::exists(o.out / "config" / "ext_R.xml"));
}

TEST(Reconstruct, BadInputIsReported) {
  // A missing partner frame (a camera dropped it): with fail_on_bad_frame an error naming the
  // folder, nothing written; by default a NaN frame with failure "missing_partner".
  const fs::path in = TempRoot() / "missing";
  fs::remove_all(in);
  fs::create_directories(in);
  for (const char* d : {"cam0", "cam1", "config"}) fs::copy(SynthRun() / d, in / d, fs::copy_options::recursive);
  fs::remove(in / "cam1" / "000001.png");
  ReconstructOptions o;
  o.input = in;
  o.out = TempRoot() / "missing_out";
  fs::remove_all(o.out);
  o.fail_on_bad_frame = true;
  EXPECT_THROW(RunReconstruct(o), Error);
  EXPECT_FALSE(fs::exists(o.out));
  EXPECT_FALSE(fs::exists(o.out.string() + ".partial"));
  o.fail_on_bad_frame = false;
  o.grid_like = SynthRun() / "gt" / "eta.nc";
  {
    const ReconstructSummary s = RunReconstruct(o);
    ASSERT_EQ(s.frames.size(), 3u);
    EXPECT_TRUE(s.frames[0].ok);
    EXPECT_FALSE(s.frames[1].ok);
    EXPECT_NE(s.frames[1].error.find("missing partner"), std::string::npos) << s.frames[1].error;
    EXPECT_TRUE(s.frames[2].ok);
    NetcdfReader nc(o.out / "eta.nc");
    const auto failure = nc.ReadDouble("failure");
    ASSERT_EQ(failure.size(), 3u);
    EXPECT_EQ(failure[0], 0);
    EXPECT_EQ(failure[1], 2);  // missing_partner
    EXPECT_EQ(failure[2], 0);
  }
  // A corrupt image in the middle becomes a NaN frame with its reason; the run goes on.
  fs::copy_file(SynthRun() / "cam1" / "000001.png", in / "cam1" / "000001.png");
  { std::ofstream(in / "cam0" / "000001.png", std::ios::trunc) << "not an image"; }
  o.overwrite = true;
  o.grid_like = SynthRun() / "gt" / "eta.nc";
  const ReconstructSummary s = RunReconstruct(o);
  ASSERT_EQ(s.frames.size(), 3u);
  EXPECT_TRUE(s.frames[0].ok);
  EXPECT_FALSE(s.frames[1].ok);
  EXPECT_NE(s.frames[1].error.find("000001.png"), std::string::npos);
  EXPECT_TRUE(s.frames[2].ok);
  NetcdfReader nc(o.out / "eta.nc");
  const auto status = nc.ReadDouble("status");
  EXPECT_EQ(status[1], 0);
  // ...and is fatal with fail_on_bad_frame.
  o.fail_on_bad_frame = true;
  o.out = TempRoot() / "missing_out2";
  EXPECT_THROW(RunReconstruct(o), Error);
  EXPECT_FALSE(fs::exists(o.out));
}

// A folder with the synthetic run's images and calibration, to be spoiled by a test.
fs::path CopyOfRun(const std::string& name) {
  const fs::path in = TempRoot() / name;
  fs::remove_all(in);
  fs::create_directories(in);
  for (const char* d : {"cam0", "cam1", "config"}) fs::copy(SynthRun() / d, in / d, fs::copy_options::recursive);
  fs::copy_file(SynthRun() / "run.json", in / "run.json");
  return in;
}

// Runs and expects a whvs::Error whose message holds every fragment, and no output.
void ExpectFailure(const ReconstructOptions& o, const std::vector<std::string>& fragments) {
  try {
    RunReconstruct(o);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    for (const auto& f : fragments) EXPECT_NE(std::string(e.what()).find(f), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(o.out));
  EXPECT_FALSE(fs::exists(fs::path(o.out.string() + ".partial")));
}

TEST(Reconstruct, EachBadInputGetsAClearError) {
  ReconstructOptions o;
  o.grid_like = SynthRun() / "gt" / "eta.nc";
  // Images of different sizes: a frame whose cam1 image is smaller than the calibration's size
  // is a NaN frame (image_size_mismatch) naming both files and the sizes (fatal with
  // fail_on_bad_frame).
  {
    const fs::path in = CopyOfRun("sizes");
    const cv::Mat img = ReadGrayImage(in / "cam1" / "000002.png");
    cv::Mat half;
    cv::resize(img, half, cv::Size(), 0.5, 0.5);
    WriteImage(in / "cam1" / "000002.png", half);
    o.input = in;
    o.out = TempRoot() / "sizes_out";
    o.fail_on_bad_frame = true;
    ExpectFailure(o, {"000002.png", "1228x1029", "expected the calibration's 2456x2058"});
    o.fail_on_bad_frame = false;
    const ReconstructSummary s = RunReconstruct(o);
    EXPECT_TRUE(s.frames[0].ok && s.frames[1].ok);
    EXPECT_FALSE(s.frames[2].ok);
    EXPECT_NE(s.frames[2].error.find("expected the calibration's 2456x2058"), std::string::npos) << s.frames[2].error;
    fs::remove_all(o.out);
  }
  // Malformed calibration: a non-finite intrinsic value, or a missing file.
  {
    const fs::path in = CopyOfRun("calib");
    std::string text = ReadTextFile(in / "config" / "intrinsics_00.xml");
    const size_t data = text.find("<data>");
    ASSERT_NE(data, std::string::npos);
    const size_t first = text.find_first_of("0123456789-", data + 6);
    text.replace(first, text.find_first_of(" \n", first) - first, ".Nan");
    { std::ofstream(in / "config" / "intrinsics_00.xml", std::ios::trunc) << text; }
    o.input = in;
    o.out = TempRoot() / "calib_out";
    ExpectFailure(o, {"intrinsics_00.xml", "non-finite"});
    fs::copy_file(SynthRun() / "config" / "intrinsics_00.xml", in / "config" / "intrinsics_00.xml",
                  fs::copy_options::overwrite_existing);
    fs::remove(in / "config" / "distortion_01.xml");
    ExpectFailure(o, {"distortion_01.xml"});
  }
  // A region outside the image, caught before any work.
  {
    o.input = SynthRun();
    o.out = TempRoot() / "region_out";
    o.triangulation.region = cv::Rect(2000, 1500, 600, 400);
    ExpectFailure(o, {"--region", "2456x2058"});
    o.triangulation.region = cv::Rect();
  }
  // A plane fit that fails: a mask that leaves 8 x 8 px of sea gives too few points in every
  // frame, so no frame has a sea plane.
  {
    cv::Mat mask(2058, 2456, CV_8UC1, cv::Scalar(0));
    mask(cv::Rect(1200, 1000, 8, 8)).setTo(255);
    const fs::path m = TempRoot() / "tiny_mask.png";
    WriteImage(m, mask);
    o.input = SynthRun();
    o.out = TempRoot() / "plane_out";
    o.mask = m;
    ExpectFailure(o, {"no frame gave a sea plane", "plane fit", "at least 100"});
    o.mask.clear();
    // ...and a mask of the wrong size is refused by name.
    cv::Mat small(100, 100, CV_8UC1, cv::Scalar(255));
    WriteImage(m, small);
    o.mask1 = m;
    ExpectFailure(o, {"tiny_mask.png", "100x100", "2456x2058"});
  }
}

}  // namespace
}  // namespace whvs
