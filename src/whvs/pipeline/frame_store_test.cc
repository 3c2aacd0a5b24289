// The resumable run's frame records, manifest comparison and the MPI frame split.
#include "whvs/pipeline/frame_store.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <random>

#include "whvs/core/error.h"

namespace whvs {
namespace {
namespace fs = std::filesystem;

fs::path TempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("whvs_frame_store_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d / "frames");
  return d;
}

FrameRecord Sample(int position, size_t cells) {
  FrameRecord r;
  r.position = position;
  r.report.index = position;
  r.report.time = position / 4.0;
  r.report.ok = true;
  r.report.plane.n = Eigen::Vector3d(0.01, -0.92, -0.39).normalized();
  r.report.plane.d = 12.345678901234567;
  r.report.points = 123456;
  r.report.off_plane_points = 78;
  r.report.valid_grid_fraction = 0.75;
  r.report.eta_std = 0.1;
  r.t_rectify = 0.1, r.t_disparity = 0.8, r.t_triangulate = 0.05, r.t_plane = 0.01, r.t_grid = 0.02;
  std::mt19937 rng(position);
  std::normal_distribution<float> g(0, 0.2f);
  for (size_t k = 0; k < cells; ++k) r.eta.push_back(k % 7 == 0 ? std::numeric_limits<float>::quiet_NaN() : g(rng));
  return r;
}

TEST(FrameStore, RecordRoundTripsBitForBit) {
  const fs::path d = TempDir("roundtrip");
  FrameRecord r = Sample(17, 1000);
  r.report.ok = false;
  r.failure = FrameFailure::kUnreadableImage;
  r.report.error = "cam1/000017.png: cannot read image (expected PNG/TIFF/JPEG)";
  r.report.left_right_checked = true;
  r.report.left_right = {5000, 4800, 0.3125, 0.875, 0.04};
  r.t_left_right = 0.7;
  WriteFrameRecord(FrameRecordPath(d, 17), r);
  EXPECT_EQ(FrameRecordPath(d, 17).filename(), "000017.rec");
  const auto back = ReadFrameRecord(FrameRecordPath(d, 17), 17, 1000);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->report.error, r.report.error);
  EXPECT_EQ(back->failure, FrameFailure::kUnreadableImage);
  EXPECT_FALSE(back->report.ok);
  EXPECT_EQ(back->report.points, 123456u);
  EXPECT_EQ(back->report.off_plane_points, 78u);
  EXPECT_EQ(back->report.plane.d, r.report.plane.d);
  EXPECT_EQ(back->report.plane.n, r.report.plane.n);
  EXPECT_EQ(back->t_disparity, 0.8);
  EXPECT_EQ(back->t_left_right, 0.7);
  EXPECT_TRUE(back->report.left_right_checked);
  EXPECT_EQ(back->report.left_right.pixels, 5000);
  EXPECT_EQ(back->report.left_right.compared, 4800);
  EXPECT_EQ(back->report.left_right.median_abs_px, 0.3125);
  EXPECT_EQ(back->report.left_right.consistent_fraction, 0.875);
  EXPECT_EQ(back->report.left_right.unmatched_fraction, 0.04);
  ASSERT_EQ(back->eta.size(), r.eta.size());
  EXPECT_EQ(std::memcmp(back->eta.data(), r.eta.data(), r.eta.size() * sizeof(float)), 0);  // NaNs included
  fs::remove_all(d);
}

TEST(FrameStore, DamagedTruncatedOrForeignRecordsAreRejected) {
  const fs::path d = TempDir("damaged");
  const fs::path p = FrameRecordPath(d, 3);
  WriteFrameRecord(p, Sample(3, 500));
  std::string why;
  EXPECT_TRUE(ReadFrameRecord(p, 3, 500, &why).has_value()) << why;
  // Another frame's position, another grid size.
  EXPECT_FALSE(ReadFrameRecord(p, 4, 500, &why).has_value());
  EXPECT_NE(why.find("expected 4"), std::string::npos) << why;
  EXPECT_FALSE(ReadFrameRecord(p, 3, 501, &why).has_value());
  EXPECT_NE(why.find("grid cells"), std::string::npos) << why;
  // One flipped byte in the eta data: the checksum catches it.
  std::string bytes;
  {
    std::ifstream in(p, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  std::string flipped = bytes;
  flipped[flipped.size() / 2] ^= 0x10;
  std::ofstream(p, std::ios::binary | std::ios::trunc) << flipped;
  EXPECT_FALSE(ReadFrameRecord(p, 3, 500, &why).has_value());
  EXPECT_NE(why.find("checksum"), std::string::npos) << why;
  // Truncated anywhere (as a write cut short would leave it, were it not renamed).
  for (size_t keep : {size_t(0), size_t(7), size_t(100), bytes.size() - 1}) {
    std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes.substr(0, keep);
    EXPECT_FALSE(ReadFrameRecord(p, 3, 500, &why).has_value()) << keep;
  }
  EXPECT_FALSE(ReadFrameRecord(d / "frames" / "missing.rec", 3, 500, &why).has_value());
  fs::remove_all(d);
}

TEST(FrameStore, ExactDoublesRoundTrip) {
  std::mt19937_64 rng(5);
  for (int k = 0; k < 1000; ++k) {
    const uint64_t bits = rng();
    double v;
    std::memcpy(&v, &bits, sizeof(v));
    if (std::isnan(v)) continue;
    const double back = FromExactDouble(nlohmann::json::parse(ExactDouble(v).dump()));
    EXPECT_EQ(std::memcmp(&back, &v, sizeof(v)), 0);
  }
  EXPECT_EQ(FromExactDouble(ExactDouble(-0.0)), 0.0);
  EXPECT_TRUE(std::signbit(FromExactDouble(ExactDouble(-0.0))));
  EXPECT_THROW(FromExactDouble(nlohmann::json(1.5)), Error);
}

TEST(FrameStore, FirstDifferenceNamesTheKey) {
  const nlohmann::json a = {{"options", {{"disparity", {{"block_size", 13}}}, {"plane_mode", "sequence"}}}};
  nlohmann::json b = a;
  EXPECT_EQ(FirstDifference(a, b), "");
  b["options"]["disparity"]["block_size"] = 11;
  EXPECT_EQ(FirstDifference(a, b), "options.disparity.block_size: 13 (earlier run) vs 11 (this run)");
  b = a;
  b["options"]["extra"] = 1;
  EXPECT_EQ(FirstDifference(a, b), "options.extra: only in this run");
}

TEST(FrameStore, SplitFramesIsContiguousCoversAllAndHasAHalo) {
  for (int n : {0, 1, 5, 12, 40000}) {
    for (int ranks : {1, 2, 3, 7, 16}) {
      int next = 0;
      for (int r = 0; r < ranks; ++r) {
        const FrameBlock b = SplitFrames(n, r, ranks, 1);
        EXPECT_EQ(b.begin, next);
        EXPECT_LE(b.size(), n / ranks + 1);
        EXPECT_GE(b.size(), n / ranks);
        if (b.size() > 0) {
          EXPECT_EQ(b.read_begin, std::max(0, b.begin - 1));
          EXPECT_EQ(b.read_end, std::min(n, b.end + 1));
        }
        next = b.end;
      }
      EXPECT_EQ(next, n);
    }
  }
  const FrameBlock b = SplitFrames(12, 1, 2, 1);
  EXPECT_EQ(b.begin, 6);
  EXPECT_EQ(b.end, 12);
  EXPECT_EQ(b.read_begin, 5);
  EXPECT_EQ(b.read_end, 12);
  EXPECT_THROW(SplitFrames(10, 2, 2, 1), Error);
}

TEST(FrameStore, FailureNamesAreTheNetcdfFlagMeanings) {
  EXPECT_EQ(FrameFailureMeanings(),
            "none unreadable_image missing_partner disparity_failed triangulation_failed plane_fit_failed "
            "no_grid_points other image_size_mismatch");
  EXPECT_STREQ(FrameFailureName(FrameFailure::kMissingPartner), "missing_partner");
}

}  // namespace
}  // namespace whvs
