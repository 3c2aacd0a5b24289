#include "whvs/pipeline/velocity_options.h"

#include "whvs/core/option_table_test_support.h"

namespace whvs {
namespace {

TEST(VelocityOptionTable, EachOptionReachesTheRecordsUnderItsKey) {
  ExpectEachOptionChangesItsKeyAlone(VelocityOptionTable());
}

TEST(VelocityOptionTable, HasAnOptionForEveryField) {
  // The fields of VelocityOptions in their order; solver: PotentialSolverOptions (lambda is the
  // Python keyword lambda_), then its NetworkSolverOptions (net_*).
  ExpectKeys(VelocityOptionTable(),
             {"eta", "out", "depths", "scheme", "time_derivative", "space_derivative", "linear", "linear_taylor", "cutoff_hz", "anti_alias", "denoise",
              "current_max", "eta_std_gap",
              // solver
              "solver", "lambda_", "fit_level", "eta_iterations", "gcv_frames", "horizontal_weight", "edge_mode",
              "edge_band",
              // solver.network
              "net_epochs", "net_eta_epochs", "net_lr", "net_batch", "net_hidden", "net_layers", "net_mode_energy",
              "net_max_modes", "net_time_energy", "net_max_time_features", "net_threads", "net_seed",
              // the rest
              "truth", "metrics_margin", "vtk", "vtk_every", "figures", "frames", "overwrite"});
  ExpectHelpAndDistinctFlags(VelocityOptionTable());
}

// The anti-alias filter is on by default, recorded in the settings, and has both flags: a
// bool flag set by --anti-alias (or --anti-alias=off) and cleared by --no-anti-alias.
TEST(VelocityOptionTable, AntiAliasIsOnByDefaultWithAFlagEachWay) {
  VelocityOptions o;
  EXPECT_TRUE(o.anti_alias);
  EXPECT_EQ(OptionsJson(VelocityOptionTable(), o).at("anti_alias"), true);
  const Option<VelocityOptions>* a = VelocityOptionTable().Find("anti_alias");
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(OptionFlagName(a->info), "--anti-alias");
  EXPECT_NE(a->info.flag.find("!--no-anti-alias"), std::string::npos);
  EXPECT_TRUE(a->info.recorded);
  *std::get<bool*>(a->ref(o)) = false;
  EXPECT_FALSE(o.anti_alias);
  EXPECT_EQ(OptionsJson(VelocityOptionTable(), o).at("anti_alias"), false);
}

TEST(VelocityOptionTable, DepthsAreAList) {
  VelocityOptions o;
  EXPECT_EQ(OptionsJson(VelocityOptionTable(), o).at("depths"), (nlohmann::json{-0.5, -1.0, -2.0}));
  VelocityOptionTable().Find("depths")->set_list(o, {-3});
  EXPECT_EQ(o.depths, std::vector<double>{-3});
}

}  // namespace
}  // namespace whvs
