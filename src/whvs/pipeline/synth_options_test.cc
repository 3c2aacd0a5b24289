#include "whvs/pipeline/synth_options.h"

#include "whvs/core/option_table_test_support.h"

namespace whvs {
namespace {

TEST(SynthOptionTable, EachOptionReachesTheRecordsUnderItsKey) {
  ExpectEachOptionChangesItsKeyAlone(SynthOptionTable());
}

TEST(SynthOptionTable, HasAnOptionForEveryField) {
  // The fields of SynthOptions in their order but the scene (recorded whole in scene.json).
  ExpectKeys(SynthOptionTable(), {"frames", "fps", "t0", "out", "overwrite", "images", "rectified", "ground_truth",
                                  "velocity", "truth_band", "preview", "threads", "stop_after_frames"});
  ExpectHelpAndDistinctFlags(SynthOptionTable());
}

TEST(SynthOptionTable, RecordsWhatChangesTheOutput) {
  const nlohmann::json j = OptionsJson(SynthOptionTable(), SynthOptions());
  EXPECT_EQ(j.at("frames"), 4);
  EXPECT_EQ(j.at("images"), true);
  for (const char* k : {"out", "overwrite", "threads", "stop_after_frames"}) EXPECT_FALSE(j.contains(k)) << k;
}

}  // namespace
}  // namespace whvs
