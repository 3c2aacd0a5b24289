// The table of `whvs reconstruct`'s options (pipeline/reconstruct_options.h): every field of
// ReconstructOptions and of its option structs has an entry (or is one the pipeline sets
// itself), and each entry reaches its own field and only its own key in the run records.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <set>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include "whvs/pipeline/reconstruct_options.h"
#include "whvs/core/option_table_test_support.h"
#include "whvs/pipeline/frame_store.h"
#include "whvs/pipeline/reconstruct_setup.h"
#include "whvs/stereo/disparity_method.h"

namespace whvs {
namespace {

// The number of fields of an aggregate: the most initializers T{...} takes, each converting
// to any type. A field added to one of the structs changes its count, and the test below
// fails until the field's entry is in the table and in the lists here.
struct AnyField {
  template <class T>
  operator T() const;
};
template <class T, size_t... I>
constexpr auto TakesInitializers(std::index_sequence<I...>, int) -> decltype(T{(void(I), AnyField{})...}, true) {
  return true;
}
template <class T, size_t... I>
constexpr bool TakesInitializers(std::index_sequence<I...>, long) {
  return false;
}
template <class T, size_t N = 0>
constexpr size_t FieldCount() {
  static_assert(std::is_aggregate_v<T>, "FieldCount counts the fields of an aggregate");
  if constexpr (N > 100)
    return N;
  else if constexpr (TakesInitializers<T>(std::make_index_sequence<N + 1>{}, 0))
    return FieldCount<T, N + 1>();
  else
    return N;
}

// Each field of a struct, in declaration order, and its key in the table: kNested = an option
// struct (listed on its own), kPipeline = set by the pipeline, not an option.
constexpr const char* kNested = "(nested)";
constexpr const char* kPipeline = "(pipeline)";
struct Field {
  const char* name;
  const char* key;
};
using Fields = std::vector<Field>;

const Fields kReconstruct = {
    {"input", "input"},
    {"out", "out"},
    {"overwrite", "overwrite"},
    {"restart", "restart"},
    {"stop_after_frames", "stop_after_frames"},
    {"sequence", kNested},
    {"disparity", kNested},
    {"plane_prior", "plane_prior"},
    {"match_focus", "match_focus"},
    {"triangulation", kNested},
    {"outliers", kNested},
    {"plane_fit", kNested},
    {"plane_mode", "plane"},
    {"plane_agreement_deg", "plane_agreement_deg"},
    {"max_plane_tilt_deg", "max_plane_tilt_deg"},
    {"fixed_plane", "fixed_plane"},
    {"self_calibration", kNested},
    {"baseline", "baseline"},
    {"grid_dx", "grid_dx"},
    {"grid_min_points", "grid_min_points"},
    {"grid_x_min", "grid"},
    {"grid_x_max", "grid"},
    {"grid_y_min", "grid"},
    {"grid_y_max", "grid"},
    {"grid_like", "grid_like"},
    {"gridding", kNested},
    {"check", kNested},
    {"uncertainty_scale", "uncertainty_scale"},
    {"left_right_every", "left_right_every"},
    {"mask", "mask0"},
    {"mask1", "mask1"},
    {"mask_fill", "mask_fill"},
    {"mask_paint_radius", "mask_paint_radius"},
    {"mask_paint_dn", "mask_paint_dn"},
    {"mask_drop_margin", "mask_drop_margin"},
    {"mask_cross_fill", "mask_cross_fill"},
    {"auto_mask", "auto_mask"},
    {"motion_window", "motion_window"},
    {"still_zncc", "still_zncc"},
    {"motion_gap", "motion_gap"},
    {"off_sea", kNested},
    {"max_height_error", "max_height_error"},
    {"write_masks", "write_masks"},
    {"write_disparity", "write_disparity"},
    {"write_ply", "write_ply"},
    {"write_rectified", "write_rectified"},
    {"wass_compat", "wass_compat"},
    {"fail_on_bad_frame", "fail_on_bad_frame"},
    {"threads", "threads"},
};
const Fields kSequence = {
    {"fps", "fps"},       {"first", "first"},
    {"count", "count"},   {"step", "step"},
    {"config_dir", "config_dir"}, {"timestamp_unit", "timestamp_unit"},
    {"max_skew", "max_skew"},     {"keep_unpaired", kPipeline},  // from fail_on_bad_frame
};
const Fields kDisparity = {
    {"method", "method"},
    {"min_disparity", "min_disparity"},
    {"num_disparities", "num_disparities"},
    {"clahe", "clahe"},
    {"clahe_clip", "clahe_clip"},
    {"threads", kPipeline},  // from ReconstructOptions.threads
    {"roi", kPipeline},      // the region
    {"extrinsics", kPipeline},
    {"block", kNested},
    {"sgbm", kNested},
    {"bm", kNested},
    {"whvs", kNested},
};
const Fields kBlock = {
    {"block_size", "block_size"},       {"uniqueness_ratio", "uniqueness_ratio"},
    {"prefilter_cap", "prefilter_cap"}, {"speckle_window", "speckle_window"},
    {"speckle_range", "speckle_range"}, {"disp12_max_diff", "disp12_max_diff"},
};
const Fields kSgbm = {{"p1", "p1"}, {"p2", "p2"}, {"full_dp", "full_dp"}};
const Fields kBm = {
    {"prefilter", "bm_prefilter"}, {"prefilter_size", "bm_prefilter_size"}, {"texture_threshold", "bm_texture_threshold"}};
const Fields kWhvs = {  // in a build with WHVS-Net only
    {"model", "model"},
    {"device", "device"},
    {"precision", "precision"},
    {"temporal", "temporal"},
    {"strip_rows", "strip_rows"},
    {"parallel", "parallel"},
    {"strip_overlap", "strip_overlap"},
    {"left_context", "left_context"},
    {"key_mask_margin", "key_mask_margin"},
    {"key_prior", "key_prior"},
    {"key_prior_radius", "key_prior_radius"},
};
const Fields kTriangulation = {
    {"region", "region"},
    {"stride", "stride"},
    {"min_ray_angle_deg", "min_ray_angle_deg"},
    {"saturation_dn", "saturation_dn"},
    {"max_range", "max_range"},
};
const Fields kOutliers = {{"max_depth_gap", "max_depth_gap"}, {"min_component_fraction", "min_component_fraction"}};
const Fields kPlaneFit = {
    {"ransac_iterations", "plane_fit_ransac_iterations"},
    {"inlier_threshold", "plane_fit_inlier_threshold"},
    {"max_points", "plane_fit_max_points"},
    {"seed", "plane_fit_seed"},
    {"refine_iterations", "plane_fit_refine_iterations"},
};
const Fields kSelfCalibration = {
    {"max_features", "self_calibration_max_features"},
    {"ransac_threshold_px", "self_calibration_ransac_threshold_px"},
    {"baseline", kPipeline},  // from ReconstructOptions.baseline
    {"min_inliers", "self_calibration_min_inliers"},
    {"detector", "self_calibration_detector"},
    {"sift_contrast_threshold", "self_calibration_sift_contrast_threshold"},
    {"ratio", "self_calibration_ratio"},
    {"grid", "self_calibration_grid"},
    {"robust", "self_calibration_robust"},
    {"ransac_iterations", "self_calibration_ransac_iterations"},
    {"min_parallax_deg", "self_calibration_min_parallax_deg"},
    {"auto_mask", "self_calibration_auto_mask"},
    {"clahe_clip", "self_calibration_clahe_clip"},
    {"guided_matching", "self_calibration_guided_matching"},
    {"guided_ratio", "self_calibration_guided_ratio"},
    {"guided_passes", "self_calibration_guided_passes"},
    {"first_pass_features", "self_calibration_first_pass_features"},
    {"lk_window", "self_calibration_lk_window"},
    {"lk_max_error_px", "self_calibration_lk_max_error_px"},
    {"lk_blur_sigma", "self_calibration_lk_blur_sigma"},
};
const Fields kGridding = {
    {"interpolator", "interpolator"},
    {"radius", "gridding_radius"},
    {"min_points", "gridding_min_points"},
    {"max_fill", "gridding_max_fill"},
    {"idw_power", "gridding_idw_power"},
};

const Fields kCheck = {
    {"window", "uncertainty_window"},
    {"texture_sigma", "texture_sigma"},
    {"zncc_window", "zncc_window"},
    {"scale", kPipeline},
    {"map_noise_weight", "uncertainty_map_noise_weight"},
    {"map_noise_lag", "uncertainty_map_noise_lag"},
};

const Fields kOffSea = {
    {"block", "off_sea_block"},
    {"block_sigmas", "off_sea_block_sigmas"},
    {"point_sigmas", "off_sea_point_sigmas"},
    {"min_block_points", "off_sea_min_block_points"},
};

bool HasWhvsNet() {
  const std::vector<std::string> m = DisparityMethodNames();
  return std::find(m.begin(), m.end(), "whvs") != m.end();
}

std::set<std::string> TableKeys() {
  std::set<std::string> keys;
  for (const auto& o : ReconstructOptionTable().options()) keys.insert(o.info.key);
  return keys;
}

// Sets the option to a value other than the default: a bool flipped, a number + 1, a string
// or path with "x" appended, a list's values + 1 (an empty list: the plane z = 0).
void Change(const Option<ReconstructOptions>& o, ReconstructOptions& r) {
  if (o.is_list()) {
    std::vector<double> v = o.get_list(r);
    if (v.empty()) v = {0, 0, 1, 0};
    else
      for (double& x : v) x += 1;
    o.set_list(r, v);
    return;
  }
  std::visit(
      [](auto* p) {
        using V = std::decay_t<decltype(*p)>;
        if constexpr (std::is_same_v<V, bool>)
          *p = !*p;
        else if constexpr (std::is_arithmetic_v<V>)
          *p += 1;
        else
          *p += "x";
      },
      o.ref(r));
}

TEST(ReconstructOptionTable, EveryFieldHasAnEntry) {
  // A count that differs: a field was added to (or removed from) that struct; give it an entry
  // in ReconstructOptionTable (pipeline/reconstruct_options.cc) and list it here.
  EXPECT_EQ(FieldCount<ReconstructOptions>(), kReconstruct.size());
  EXPECT_EQ(FieldCount<SequenceOptions>(), kSequence.size());
  EXPECT_EQ(FieldCount<DisparityOptions>(), kDisparity.size());
  EXPECT_EQ(FieldCount<BlockMatchingOptions>(), kBlock.size());
  EXPECT_EQ(FieldCount<SgbmOptions>(), kSgbm.size());
  EXPECT_EQ(FieldCount<BmOptions>(), kBm.size());
  EXPECT_EQ(FieldCount<WhvsNetOptions>(), kWhvs.size());
  EXPECT_EQ(FieldCount<TriangulationOptions>(), kTriangulation.size());
  EXPECT_EQ(FieldCount<OutlierOptions>(), kOutliers.size());
  EXPECT_EQ(FieldCount<PlaneFitOptions>(), kPlaneFit.size());
  EXPECT_EQ(FieldCount<SelfCalibrationOptions>(), kSelfCalibration.size());
  EXPECT_EQ(FieldCount<GriddingOptions>(), kGridding.size());
  EXPECT_EQ(FieldCount<OffSeaOptions>(), kOffSea.size());
  EXPECT_EQ(FieldCount<DisparityCheckOptions>(), kCheck.size());

  std::set<std::string> expected;
  std::vector<const Fields*> lists = {&kReconstruct, &kSequence, &kDisparity, &kBlock,    &kSgbm,
                                      &kBm,          &kTriangulation, &kOutliers, &kPlaneFit, &kSelfCalibration,
                                      &kGridding,    &kOffSea,       &kCheck};
  if (HasWhvsNet()) lists.push_back(&kWhvs);
  for (const Fields* list : lists)
    for (const Field& f : *list)
      if (std::string(f.key) != kNested && std::string(f.key) != kPipeline) expected.insert(f.key);
  EXPECT_EQ(TableKeys(), expected);
}

TEST(ReconstructOptionTable, EachOptionReachesOnlyItsKey) {
  const OptionTable<ReconstructOptions>& table = ReconstructOptionTable();
  const ReconstructOptions defaults;
  const nlohmann::json all = OptionsJson(table, defaults, true), recorded = OptionsJson(table, defaults);
  for (const auto& o : table.options()) {
    ReconstructOptions changed;
    Change(o, changed);
    const nlohmann::json j = OptionsJson(table, changed, true);
    std::vector<std::string> differ;
    for (const auto& [key, value] : all.items())
      if (j.at(key) != value) differ.push_back(key);
    EXPECT_EQ(differ, std::vector<std::string>{o.info.key}) << o.info.key << ": " << j.at(o.info.key).dump();
    EXPECT_EQ(OptionsJson(table, changed) != recorded, o.info.recorded) << o.info.key;
  }
}

TEST(ReconstructOptionTable, RecordsFlagsAndLists) {
  const OptionTable<ReconstructOptions>& table = ReconstructOptionTable();
  std::set<std::string> unrecorded, hidden, flags;
  for (const auto& o : table.options()) {
    if (!o.info.recorded) unrecorded.insert(o.info.key);
    if (o.info.hidden) hidden.insert(o.info.key);
    if (!o.info.flag.empty()) EXPECT_TRUE(flags.insert(OptionFlagName(o.info)).second) << o.info.flag;
  }
  EXPECT_EQ(unrecorded, (std::set<std::string>{"out", "overwrite", "restart", "stop_after_frames", "threads"}));
  EXPECT_EQ(hidden, std::set<std::string>{"stop_after_frames"});
  EXPECT_EQ(table.Find("grid")->list_size, 4);
  EXPECT_EQ(table.Find("region")->list_size, 4);
  EXPECT_EQ(table.Find("mask0")->info.flag, "--mask,--mask0");
  EXPECT_EQ(table.Find("disp12_max_diff")->info.flag, "--lr-check");
  EXPECT_EQ(table.Find("plane_prior")->info.flag, "!--no-plane-prior");

  // The lists as the command line and Python give them.
  ReconstructOptions o;
  table.Find("region")->set_list(o, {10, 20, 110, 70});
  EXPECT_EQ(o.triangulation.region, cv::Rect(10, 20, 100, 50));
  table.Find("grid")->set_list(o, {-5, 5, 0, 8});
  EXPECT_EQ(std::vector<double>({o.grid_x_min, o.grid_x_max, o.grid_y_min, o.grid_y_max}),
            (std::vector<double>{-5, 5, 0, 8}));
  table.Find("fixed_plane")->set_list(o, {0, 0.1, 1, -3});
  ASSERT_TRUE(o.fixed_plane.has_value());
  EXPECT_EQ(o.fixed_plane->d, -3);
  EXPECT_THROW(table.Find("fixed_plane")->set_list(o, {1, 2}), Error);
  table.Find("fixed_plane")->set_list(o, {});
  EXPECT_FALSE(o.fixed_plane.has_value());
}

TEST(ReconstructOptionTable, SettingsAddTheMethodsIdentity) {
  ReconstructOptions o;
  const nlohmann::json s = ReconstructSettingsJson(o);
  EXPECT_EQ(s.at("disparity_identity"), nlohmann::json::object());
  nlohmann::json without = s;
  without.erase("disparity_identity");
  EXPECT_EQ(without, OptionsJson(ReconstructOptionTable(), o));
  EXPECT_EQ(s.at("method"), "sgbm");
  EXPECT_EQ(s.at("grid"), (nlohmann::json{0.0, 0.0, 0.0, 0.0}));
  EXPECT_FALSE(s.contains("threads"));
}

// A resume compares manifests: every recorded option, changed, makes the manifest differ, and
// the first difference (what the refusal names) is that option (or, for a file, its content
// hash); the options that are not recorded leave it equal.
TEST(ReconstructManifest, NamesEveryChangedOption) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "whvs_manifest_test";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  StereoSequence seq;  // one frame; its files need not exist (size 0), no calibration folder
  seq.root = dir;
  seq.config_dir = dir / "config";
  StereoFrame frame;
  frame.cam0 = dir / "cam0.png", frame.cam1 = dir / "cam1.png";
  seq.frames = {frame};
  ReconstructOptions base;
  base.input = dir;
  base.out = dir / "out";
  const nlohmann::json before = ReconstructManifest(base, seq);
  for (const Option<ReconstructOptions>& o : ReconstructOptionTable().options()) {
    ReconstructOptions changed = base;
    if (o.info.key == "method") {
      changed.disparity.method = "bm";  // a method this build has
    } else if (o.info.key == "fixed_plane") {
      o.set_list(changed, {0, 0, 1, -2});  // a plane instead of none
    } else {
      ChangeOption(o, changed);
    }
    for (std::filesystem::path* p : {&changed.mask, &changed.mask1, &changed.grid_like}) {
      if (p->empty() || p->is_absolute()) continue;
      *p = dir / *p;  // a file the manifest can hash
      std::ofstream(*p) << "x";
    }
    const std::string diff = FirstDifference(before, ReconstructManifest(changed, seq));
    if (!o.info.recorded) {
      EXPECT_EQ(diff, "") << o.info.key;
      continue;
    }
    const std::string hash_key = o.info.key + "_fnv1a64";
    const bool named = diff.rfind("options." + o.info.key + ":", 0) == 0 || diff.rfind(o.info.key + ":", 0) == 0 ||
                       diff.rfind(hash_key + ":", 0) == 0 || (o.info.key == "mask0" && diff.rfind("mask_fnv1a64:", 0) == 0);
    EXPECT_TRUE(named) << o.info.key << ": " << diff;
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace whvs
