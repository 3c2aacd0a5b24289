// Tests of `whvs eval` (RunEvaluate) on hand-made truth and reconstruction folders with known
// errors: exact metrics, outputs written whole, a failing evaluation leaving the run folder
// as it was, and size mismatches named with both files and both sizes.
#include "whvs/pipeline/evaluate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/core/test_support.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/io/pfm.h"

namespace whvs {
namespace {

namespace fs = std::filesystem;
using whvs::testing::TestDir;

constexpr int kW = 12, kH = 8;               // disparity images, px
constexpr size_t kNx = 6, kNy = 4, kNt = 3;  // eta grid
constexpr double kEtaBias = 0.05;            // m, reconstruction - truth
constexpr float kDisparityError = 0.5f;      // px, reconstruction - truth

float TruthEta(size_t t, size_t j, size_t i) {
  return 0.3f * std::sin(0.7f * static_cast<float>(i) + 0.4f * static_cast<float>(j) - 0.9f * static_cast<float>(t));
}

void WriteEta(const fs::path& file, size_t nx, size_t ny, size_t nt, double bias, bool with_valid) {
  NetcdfWriter w(file);
  w.AddDimension("time", 0);
  w.AddDimension("y", ny);
  w.AddDimension("x", nx);
  w.AddVariable("x", NcType::kDouble, {"x"});
  w.AddVariable("y", NcType::kDouble, {"y"});
  w.AddVariable("eta", NcType::kFloat, {"time", "y", "x"});
  if (with_valid) w.AddVariable("valid", NcType::kUByte, {"y", "x"});
  w.EndDefine();
  std::vector<double> x(nx), y(ny);
  for (size_t i = 0; i < nx; ++i) x[i] = 10.0 + 0.5 * static_cast<double>(i);
  for (size_t j = 0; j < ny; ++j) y[j] = -1.0 + 0.5 * static_cast<double>(j);
  w.Write("x", x);
  w.Write("y", y);
  std::vector<float> eta(nt * ny * nx);
  for (size_t t = 0; t < nt; ++t)
    for (size_t j = 0; j < ny; ++j)
      for (size_t i = 0; i < nx; ++i) eta[(t * ny + j) * nx + i] = TruthEta(t, j, i) + static_cast<float>(bias);
  w.Write("eta", eta);
  if (with_valid) {
    std::vector<uint8_t> valid(ny * nx, 1);
    valid[0] = 0;  // one cell outside the footprint
    w.Write("valid", valid);
  }
  w.Close();
}

cv::Mat TruthDisparity(int frame, int w = kW, int h = kH) {
  cv::Mat d(h, w, CV_32FC1);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) d.at<float>(v, u) = 20.0f + 0.25f * static_cast<float>(u) + static_cast<float>(frame);
  return d;
}

std::string Frame(int i) {
  char name[16];
  std::snprintf(name, sizeof(name), "%06d", i);
  return name;
}

// A truth folder (scene.json, gt/eta.nc, 2 frames of gt/disparity and gt/valid) and a
// reconstruction with known errors (eta + 0.05 m, disparity + 0.5 px).
struct Folders {
  fs::path truth, run;
};

Folders MakeFolders(const fs::path& dir) {
  Folders f{dir / "synth", dir / "run"};
  fs::create_directories(f.truth / "gt" / "disparity");
  fs::create_directories(f.truth / "gt" / "valid");
  fs::create_directories(f.run / "disparity");
  WriteJson(f.truth / "scene.json", {{"region", {{"u0", 2}, {"v0", 1}, {"u1", 10}, {"v1", 7}}}});
  WriteEta(f.truth / "gt" / "eta.nc", kNx, kNy, kNt, 0.0, true);
  WriteEta(f.run / "eta.nc", kNx, kNy, kNt, kEtaBias, false);
  for (int i = 0; i < 2; ++i) {
    const cv::Mat gt = TruthDisparity(i);
    WritePfm(f.truth / "gt" / "disparity" / (Frame(i) + ".pfm"), gt);
    cv::Mat valid(kH, kW, CV_8UC1, cv::Scalar(255));
    WriteImage(f.truth / "gt" / "valid" / (Frame(i) + ".png"), valid);
    WritePfm(f.run / "disparity" / (Frame(i) + ".pfm"), gt + kDisparityError);
  }
  return f;
}

// Every file below `dir` with its bytes.
std::map<std::string, std::string> Snapshot(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    std::ifstream in(e.path(), std::ios::binary);
    files[fs::relative(e.path(), dir).string()] =
        e.is_regular_file() ? std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>())
                            : "<dir>";
  }
  return files;
}

std::string ErrorOf(const EvaluateOptions& o) {
  try {
    RunEvaluate(o);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Evaluate, KnownErrorsGiveExactMetricsAndWholeOutputs) {
  const Folders f = MakeFolders(TestDir());
  EvaluateOptions o;
  o.run = f.run;
  o.truth = f.truth;
  const nlohmann::json r = RunEvaluate(o);
  const auto& d = r["disparity"];
  EXPECT_EQ(d["frames"], 2);
  EXPECT_NEAR(double(d["epe_px"]), 0.5, 1e-6);
  EXPECT_NEAR(double(d["far_epe_px"]), 0.5, 1e-6);
  EXPECT_EQ(double(d["bad1_pct"]), 0.0);
  EXPECT_EQ(double(d["coverage"]), 1.0);
  EXPECT_NEAR(double(d["sigma_t_px"]), 0.0, 1e-6);  // the same error in both frames
  EXPECT_EQ(d["per_frame"][0]["pixels"], 8 * 6);    // the 8 x 6 px region
  const auto& e = r["eta"];
  EXPECT_EQ(e["frames"], 3);
  EXPECT_NEAR(double(e["bias_m"]), kEtaBias, 1e-6);
  EXPECT_NEAR(double(e["rmse_m"]), kEtaBias, 1e-6);
  EXPECT_NEAR(double(e["mae_m"]), kEtaBias, 1e-6);
  EXPECT_NEAR(double(e["hs_error_pct"]), 0.0, 1e-3);  // a constant offset leaves Hs as it is
  EXPECT_EQ(double(e["coverage"]), 1.0);

  EXPECT_TRUE(fs::is_regular_file(f.run / "eval.json"));
  EXPECT_EQ(ReadJson(f.run / "eval.json")["eta"]["frames"], 3);
  EXPECT_TRUE(fs::is_regular_file(f.run / "eval" / "disparity_error_000000.png"));
  EXPECT_TRUE(fs::is_regular_file(f.run / "eval" / "eta_mae_map.png"));
  EXPECT_TRUE(IsWhvsOutputFolder(f.run / "eval"));
  EXPECT_FALSE(fs::exists(PartialFolderFor(f.run / "eval")));
  // A second evaluation replaces the first.
  EXPECT_NO_THROW(RunEvaluate(o));
  EXPECT_TRUE(fs::is_regular_file(f.run / "eval" / "eta_mae_map.png"));
}

TEST(Evaluate, FailureLeavesTheRunFolderAsItWas) {
  const Folders f = MakeFolders(TestDir());
  EvaluateOptions o;
  o.run = f.run;
  o.truth = f.truth;
  // Frame 1 of the reconstruction one row taller than the truth.
  const fs::path d1 = f.run / "disparity" / "000001.pfm";
  const fs::path g1 = f.truth / "gt" / "disparity" / "000001.pfm";
  WritePfm(d1, TruthDisparity(1, kW, kH + 1));
  const auto before = Snapshot(f.run);
  EXPECT_EQ(ErrorOf(o), d1.string() + ": disparity is 12x9 px but the ground truth " + g1.string() + " is 12x8 px");
  EXPECT_EQ(Snapshot(f.run), before);  // no eval/, no eval.json, no partial folder

  // After a good evaluation, a failing one leaves its outputs in place.
  WritePfm(d1, TruthDisparity(1) + kDisparityError);
  RunEvaluate(o);
  const auto evaluated = Snapshot(f.run);
  ASSERT_TRUE(evaluated.count("eval.json"));
  WriteEta(f.run / "eta.nc", kNx - 1, kNy, kNt, kEtaBias, false);
  const auto before_eta = Snapshot(f.run);
  EXPECT_EQ(ErrorOf(o), (f.run / "eta.nc").string() + ": x has 5 points but " +
                            (f.truth / "gt" / "eta.nc").string() + "'s x has 6 (reconstruct with --grid-like " +
                            (f.truth / "gt" / "eta.nc").string() + ")");
  EXPECT_EQ(Snapshot(f.run), before_eta);
  EXPECT_EQ(before_eta.at("eval.json"), evaluated.at("eval.json"));

  // An eval/ folder that `whvs eval` did not write is never replaced.
  fs::remove_all(f.run / "eval");
  fs::create_directories(f.run / "eval");
  std::ofstream(f.run / "eval" / "mine.txt") << "keep";
  WriteEta(f.run / "eta.nc", kNx, kNy, kNt, kEtaBias, false);
  const std::string message = ErrorOf(o);
  EXPECT_EQ(message.rfind((f.run / "eval").string() + ": exists and was not written by `whvs eval`", 0), 0u)
      << message;
  EXPECT_TRUE(fs::is_regular_file(f.run / "eval" / "mine.txt"));
}

TEST(Evaluate, SizeMismatchesNameBothFilesAndSizes) {
  const Folders f = MakeFolders(TestDir());
  EvaluateOptions o;
  o.run = f.run;
  o.truth = f.truth;
  const fs::path gt_eta = f.truth / "gt" / "eta.nc", run_eta = f.run / "eta.nc";
  const fs::path g0 = f.truth / "gt" / "disparity" / "000000.pfm";
  const fs::path v0 = f.truth / "gt" / "valid" / "000000.png";

  // The mask of frame 0 smaller than its ground truth.
  WriteImage(v0, cv::Mat(kH, kW - 2, CV_8UC1, cv::Scalar(255)));
  EXPECT_EQ(ErrorOf(o), v0.string() + ": mask is 10x8 px but the ground truth " + g0.string() + " is 12x8 px");
  WriteImage(v0, cv::Mat(kH, kW, CV_8UC1, cv::Scalar(255)));

  // A region outside the images.
  WriteJson(f.truth / "scene.json", {{"region", {{"u0", 2}, {"v0", 1}, {"u1", 20}, {"v1", 7}}}});
  EXPECT_EQ(ErrorOf(o), (f.truth / "scene.json").string() + ": region [2, 20) x [1, 7) does not fit the 12x8 px "
                                                            "ground truth " + g0.string());
  WriteJson(f.truth / "scene.json", {{"region", {{"u0", 2}, {"v0", 1}}}});
  EXPECT_EQ(ErrorOf(o).rfind((f.truth / "scene.json").string() + ": region: expected integers u0, v0, u1, v1", 0), 0u);
  WriteJson(f.truth / "scene.json", {{"region", {{"u0", 2}, {"v0", 1}, {"u1", 10}, {"v1", 7}}}});

  // Grids: y of another length, x shifted, eta over other dimensions, a short valid mask.
  WriteEta(run_eta, kNx, kNy + 1, kNt, kEtaBias, false);
  EXPECT_EQ(ErrorOf(o), run_eta.string() + ": y has 5 points but " + gt_eta.string() +
                            "'s y has 4 (reconstruct with --grid-like " + gt_eta.string() + ")");
  {
    NetcdfWriter w(run_eta);
    w.AddDimension("time", 0);
    w.AddDimension("y", kNy);
    w.AddDimension("x", kNx);
    w.AddVariable("x", NcType::kDouble, {"x"});
    w.AddVariable("y", NcType::kDouble, {"y"});
    w.AddVariable("eta", NcType::kFloat, {"time", "x", "y"});
    w.EndDefine();
    w.Write("x", std::vector<double>{10.0, 10.5, 11.0, 11.5, 12.0, 12.5});
    w.Write("y", std::vector<double>{-1.0, -0.5, 0.0, 0.5});
    w.Write("eta", std::vector<float>(kNt * kNx * kNy, 0.0f));
    w.Close();
  }
  EXPECT_EQ(ErrorOf(o), run_eta.string() + ": eta is (3, 6, 4), expected (time, y, x) = (nt, 4, 6) over the grid of " +
                            gt_eta.string());
  {
    NetcdfWriter w(run_eta);
    w.AddDimension("y", kNy);
    w.AddDimension("x", kNx);
    w.AddVariable("x", NcType::kDouble, {"x"});
    w.AddVariable("y", NcType::kDouble, {"y"});
    w.EndDefine();
    w.Write("x", std::vector<double>{10.0, 10.5, 11.0, 11.75, 12.0, 12.5});
    w.Write("y", std::vector<double>{-1.0, -0.5, 0.0, 0.5});
    w.Close();
  }
  EXPECT_EQ(ErrorOf(o), run_eta.string() + ": x[3] = 11.75 m but " + gt_eta.string() +
                            "'s x[3] = 11.5 m: the grids differ (reconstruct with --grid-like " + gt_eta.string() +
                            ")");
  EXPECT_FALSE(fs::exists(f.run / "eval"));
  EXPECT_FALSE(fs::exists(f.run / "eval.json"));
}

}  // namespace
}  // namespace whvs
