// `whvs study occlusion` (paper Fig. 5) on a tiny sequence, and the property it rests on:
// SV, told the masks, takes no point from a masked pixel.
#include "whvs/pipeline/occlusion_study.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <opencv2/imgproc.hpp>

#include "whvs/camera/rectification.h"
#include "whvs/camera/wass_calibration.h"
#include "whvs/core/test_support.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/io/pfm.h"
#include "whvs/pipeline/reconstruct.h"
#include "whvs/pipeline/synth_sequence.h"
#include "whvs/synth/occlusion.h"
#include "whvs/synth/test_scenes.h"
#ifdef WHVS_HAVE_MODEL
#include "whvs/model/whvs_net.h"
#endif

namespace whvs {
namespace {
namespace fs = std::filesystem;

// Quarter resolution (614 x 514 px): seconds per run.
Scene TinyScene() {
  Scene s = testing::ScaledScene("A1", 0.25);
  s.sea.seed = 9001;
  return s;
}

TEST(OcclusionStudy, MaskedPixelsGiveNoSvPoints) {
  const fs::path dir = testing::TestDir();
  SynthOptions so;
  so.scene = TinyScene();
  so.frames = 2;
  so.fps = 2;
  so.velocity = false;
  so.preview = false;
  so.rectified = false;
  so.out = dir / "seq";
  RunSynth(so);
  const cv::Rect region(so.scene.region.u0, so.scene.region.v0, so.scene.region.u1 - so.scene.region.u0,
                        so.scene.region.v1 - so.scene.region.v0);
  // Different masks in the two views, painted in as the study does.
  const cv::Size size(so.scene.rig.width, so.scene.rig.height);
  const cv::Mat occ0 = MakeOcclusionMask(size, region, "localized", 0.2, 11);
  const cv::Mat occ1 = MakeOcclusionMask(size, region, "distributed", 0.2, 12);
  for (int i = 0; i < so.frames; ++i)
    for (int c = 0; c < 2; ++c) {
      const fs::path p = so.out / (c ? "cam1" : "cam0") / (i ? "000001.png" : "000000.png");
      cv::Mat img = ReadGrayImage(p);
      ApplyOcclusion(&img, c ? occ1 : occ0, 235);
      WriteImage(p, img);
    }
  WriteImage(dir / "sea0.png", 255 - occ0);
  WriteImage(dir / "sea1.png", 255 - occ1);
  ReconstructOptions ro;
  ro.input = so.out;
  ro.out = dir / "sv";
  ro.grid_like = so.out / "gt" / "eta.nc";
  ro.mask = dir / "sea0.png";
  ro.mask1 = dir / "sea1.png";
  ro.write_disparity = true;
  // The search range by hand (the true disparities are ~28-92 px here): with 20% of both
  // views painted, too few sparse matches remain to estimate it.
  ro.disparity.min_disparity = 16;
  ro.disparity.num_disparities = 96;
  RunReconstruct(ro);

  // The masks in rectified geometry (nearest neighbour, as the pipeline maps them).
  const StereoRig rig = ReadWassCalibration(so.out / "config", size.width, size.height);
  const Rectification rect = ComputeRectification(rig, 0.0);
  ASSERT_TRUE(rect.cam0_is_left);
  cv::Mat m0, m1;
  cv::remap(occ0, m0, rect.map0x, rect.map0y, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  cv::remap(occ1, m1, rect.map1x, rect.map1y, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  long finite = 0, bad_left = 0, bad_right = 0, masked_left = 0;
  for (int i = 0; i < so.frames; ++i) {
    const cv::Mat d = ReadPfm(ro.out / "disparity" / (i ? "000001.pfm" : "000000.pfm"));
    ASSERT_EQ(d.size(), size);
    for (int v = 0; v < d.rows; ++v)
      for (int u = 0; u < d.cols; ++u) {
        masked_left += m0.at<uint8_t>(v, u) != 0;
        const float x = d.at<float>(v, u);
        if (!std::isfinite(x)) continue;
        ++finite;
        bad_left += m0.at<uint8_t>(v, u) != 0;
        const long ur = std::lround(u - x);
        bad_right += ur >= 0 && ur < d.cols && m1.at<uint8_t>(v, int(ur)) != 0;
      }
  }
  // Not vacuous: the masks cover ~20% of the region and SV still measures most of the rest.
  EXPECT_GT(masked_left, 0.15 * region.area() * so.frames);
  EXPECT_GT(finite, 0.4 * region.area() * so.frames);
  // Every value (hence every triangulated point: only finite disparities are triangulated)
  // comes from an unmasked left pixel whose match is an unmasked right pixel.
  EXPECT_EQ(bad_left, 0);
  EXPECT_EQ(bad_right, 0);
}

#ifdef WHVS_HAVE_MODEL
std::string TinyModel(const fs::path& dir) {
  torch::manual_seed(5);
  model::WhvsNet net(model::WhvsNetOptions().num_scales(2).reference_channels({16, 24}).decoder_hidden(16)
                         .attention_key_dim(8));
  const auto path = (dir / "tiny.pt").string();
  model::SaveWhvsNet(net, path);
  return path;
}
#endif

TEST(OcclusionStudy, RunsEndToEndOnATinySequence) {
  const fs::path dir = testing::TestDir();
  const Scene scene = TinyScene();
  fs::create_directories(dir);
  {
    std::ofstream os(dir / "scene.json");
    os << SceneToJson(scene).dump();
  }
  OcclusionStudyOptions o;
  o.out = dir / "study";
  o.scene_file = dir / "scene.json";  // the quarter-resolution rig (scale stays 1)
  o.frames = 2;
  o.fps = 2;
  o.ratios = {0.1};
  o.quiet = true;
#ifdef WHVS_HAVE_MODEL
  o.model = TinyModel(dir);  // untrained: this checks the NN path's plumbing, not its accuracy
#else
  o.nn = false;
#endif
  const nlohmann::json r = RunOcclusionStudy(o);
  for (const char* f : {"study.json", "table.csv", "fig5c_error_vs_ratio.png", "fig5d_error_maps.png",
                        "error_maps.nc", "masks/localized_10.0_cam0.png", "masks/distributed_10.0_cam1.png",
                        "runs/clean.SV/eta.nc"})
    EXPECT_TRUE(fs::exists(o.out / f)) << f;
  EXPECT_FALSE(fs::exists(o.out / "work"));
  EXPECT_FALSE(fs::exists(dir / "study.partial"));
  EXPECT_FALSE(ReadGrayImage(o.out / "fig5c_error_vs_ratio.png").empty());

  const int methods = o.nn ? 2 : 1;
  ASSERT_EQ(r["rows"].size(), size_t(2 * 2 * methods));  // 2 patterns x (0, 10%) x methods
  for (const auto& row : r["rows"]) {
    const std::string method = row["method"], pattern = row["pattern"];
    const double ratio = row["ratio"];
    SCOPED_TRACE(method + " " + pattern + " " + std::to_string(ratio));
    EXPECT_NEAR(double(row["mask_ratio_cam0"]), ratio, 0.005);
    EXPECT_NEAR(double(row["mask_ratio_cam1"]), ratio, 0.005);
    if (method == "SV" && ratio == 0) {
      // The reference itself: no difference, and full coverage of what it measured.
      EXPECT_EQ(double(row["vs_sv0"]["all"]["mean_abs_m"]), 0.0);
      EXPECT_TRUE(row["vs_sv0"]["occluded"]["mean_abs_m"].is_null());  // no occluded area
    }
    if (method == "SV" && ratio > 0) {
      // Told the masks, SV has (almost) no data in the occluded area but keeps the rest. The
      // occluded area covers both views' masks (~2 x 10% of the nodes, less their overlap).
      const double occ = row["occluded_node_fraction"];
      EXPECT_GT(occ, 0.12);
      EXPECT_LT(occ, 0.25);
      EXPECT_LT(double(row["coverage"]["occluded"]), 0.5 * double(row["coverage"]["visible"]));
      // After hole filling every footprint node has a value.
      EXPECT_EQ(double(row["vs_truth"]["all"]["coverage"]), 1.0);
      EXPECT_GT(double(row["vs_sv0"]["occluded"]["mean_abs_m"]), 0.0);
    }
  }
  // Non-overlap: SV (told the crop) has nothing in the band that cam1's crop does not see,
  // while it keeps the centre; the band is the left edge: about the disparity (~30-90 px at
  // this resolution) over the 408 px wide region.
  const auto& n = r["non_overlap"];
  ASSERT_TRUE(n.is_object());
  EXPECT_GT(double(n["band_node_fraction"]), 0.04);
  EXPECT_LT(double(n["band_node_fraction"]), 0.25);
  EXPECT_LT(double(n["SV"]["coverage"]["occluded"]), 0.1);
  EXPECT_GT(double(n["SV"]["coverage"]["visible"]), 0.5);
  if (o.nn) {
    EXPECT_TRUE(n.contains("NN"));
    EXPECT_TRUE(r["goals"]["nn_below_sv_vs_truth"].contains("localized"));
  }
  // table.csv: a header and one line per row, plus the non-overlap rows.
  std::ifstream csv(o.out / "table.csv");
  int lines = 0;
  for (std::string line; std::getline(csv, line);) ++lines;
  EXPECT_EQ(lines, 1 + 2 * 2 * methods + methods);

  // Bad input: a clear error, nothing written.
  OcclusionStudyOptions again = o;
  testing::ExpectError([&] { RunOcclusionStudy(again); }, {"study", "exists", "--overwrite"});
  OcclusionStudyOptions bad = o;
  bad.out = dir / "bad";
  bad.ratios = {0.1, 15};
  testing::ExpectError([&] { RunOcclusionStudy(bad); }, {"--ratios", "[0, 0.9]", "15"});
  bad.ratios = {0.1};
  bad.patterns = {"fog"};
  testing::ExpectError([&] { RunOcclusionStudy(bad); }, {"--patterns", "fog"});
  bad.patterns = {"localized"};
  bad.plane = "tilted";
  testing::ExpectError([&] { RunOcclusionStudy(bad); }, {"--plane", "tilted"});
  bad.plane = "fit";
  bad.nn_mask = "maybe";
  testing::ExpectError([&] { RunOcclusionStudy(bad); }, {"--nn-mask", "maybe"});
  EXPECT_FALSE(fs::exists(bad.out));

#ifdef WHVS_HAVE_MODEL
  // NN told the masks (nn_mask = known): like SV it has (almost) no data of its own where
  // the occluders are, and keeps the rest; told nothing, it has data there. (The shipped
  // model: the tiny untrained one gives no valid points at all.)
  OcclusionStudyOptions known = o;
  known.out = dir / "study-known";
  known.model.clear();
  known.nn_mask = "known";
  known.patterns = {"localized"};
  known.non_overlap = false;
  const nlohmann::json k = RunOcclusionStudy(known);
  EXPECT_EQ(k["options"]["nn_mask"], "known");
  int checked = 0;
  for (const auto& row : k["rows"]) {
    if (row["method"] != "NN" || double(row["ratio"]) == 0) continue;
    std::printf("NN, mask known: coverage occluded %.2f visible %.2f\n", double(row["coverage"]["occluded"]),
                double(row["coverage"]["visible"]));
    EXPECT_GT(double(row["coverage"]["visible"]), 0.5);
    EXPECT_LT(double(row["coverage"]["occluded"]), 0.5 * double(row["coverage"]["visible"]));
    ++checked;
  }
  EXPECT_EQ(checked, 1);
  known.out = dir / "study-unknown";
  known.nn_mask = "unknown";
  const nlohmann::json u = RunOcclusionStudy(known);
  for (const auto& row : u["rows"])
    if (row["method"] == "NN" && double(row["ratio"]) > 0) {
      std::printf("NN, mask unknown: coverage occluded %.2f visible %.2f\n", double(row["coverage"]["occluded"]),
                  double(row["coverage"]["visible"]));
      EXPECT_GT(double(row["coverage"]["occluded"]), 0.5 * double(row["coverage"]["visible"]));
    }
#endif
}

}  // namespace
}  // namespace whvs
