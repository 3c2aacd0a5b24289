#include "whvs/pipeline/spectrum_options.h"

#include "whvs/core/option_table_test_support.h"

namespace whvs {
namespace {

TEST(SpectrumOptionTable, EachOptionReachesTheRecordsUnderItsKey) {
  ExpectEachOptionChangesItsKeyAlone(SpectrumOptionTable());
}

TEST(SpectrumOptionTable, HasAnOptionForEveryField) {
  // The fields of SpectrumOptions in their order (has_point, point_x, point_y are "point"; tail
  // is TailOptions; keep_kf_max_values, a size_t, is not an option).
  ExpectKeys(SpectrumOptionTable(),
             {"eta", "out", "reference", "point", "neighbourhood", "segment", "confidence", "spectrum_3d", "depth",
              "peak_band_lo", "peak_band_hi", "tail_equilibrium_lo", "tail_equilibrium_hi", "tail_saturation_lo",
              "tail_saturation_hi", "tail_max_fraction_nyquist", "tail_min_bins", "tail_min_band_ratio", "theta_bins",
              "x_bearing_deg", "figures", "overwrite"});
  ExpectHelpAndDistinctFlags(SpectrumOptionTable());
}

TEST(SpectrumOptionTable, PointSetsTheAnalysisPoint) {
  SpectrumOptions o;
  EXPECT_EQ(OptionsJson(SpectrumOptionTable(), o).at("point"), nlohmann::json::array());
  SpectrumOptionTable().Find("point")->set_list(o, {3, -4});
  EXPECT_TRUE(o.has_point);
  EXPECT_EQ(o.point_x, 3);
  EXPECT_EQ(o.point_y, -4);
  EXPECT_FALSE(OptionsJson(SpectrumOptionTable(), o).contains("out"));
}

}  // namespace
}  // namespace whvs
