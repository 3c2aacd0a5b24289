#include "whvs/pipeline/occlusion_study_options.h"

#include "whvs/core/option_table_test_support.h"

namespace whvs {
namespace {

TEST(OcclusionStudyOptionTable, EachOptionReachesTheRecordsUnderItsKey) {
  ExpectEachOptionChangesItsKeyAlone(OcclusionStudyOptionTable());
}

TEST(OcclusionStudyOptionTable, HasAnOptionForEveryField) {
  // The fields of OcclusionStudyOptions in their order but patterns (a list of names, declared
  // by the command).
  ExpectKeys(OcclusionStudyOptionTable(),
             {"out", "overwrite", "preset", "scene_file", "sea_seed", "scale", "region_fraction", "frames", "fps",
              "ratios", "nn_ratios", "non_overlap", "plane", "nn", "model", "nn_temporal", "nn_mask",
              "nn_mask_paint_radius", "nn_mask_cross_fill", "nn_mask_drop_margin", "nn_mask_key_prior", "mask_seed",
              "fill_dn", "map_ratio", "centre_fraction", "goal_max_ratio", "keep_work", "threads", "quiet"});
  ExpectHelpAndDistinctFlags(OcclusionStudyOptionTable());
}

}  // namespace
}  // namespace whvs
