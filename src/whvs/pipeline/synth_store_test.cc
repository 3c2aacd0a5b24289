// The records, manifest and setup of a resumable `whvs synth` run (pipeline/synth_store.h).
#include "whvs/pipeline/synth_store.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <fstream>
#include <limits>
#include <random>

#include "whvs/core/error.h"
#include "whvs/io/image.h"
#include "whvs/pipeline/frame_store.h"

namespace whvs {
namespace {
namespace fs = std::filesystem;

fs::path TempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("whvs_synth_store_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d / "frames");
  return d;
}

std::vector<float> Values(size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0, 0.3f);
  std::vector<float> v(n);
  for (size_t k = 0; k < n; ++k) v[k] = k % 11 == 0 ? std::numeric_limits<float>::quiet_NaN() : g(rng);
  return v;
}

SynthRecordShape Shape() {
  SynthRecordShape s;
  s.cells = 300, s.levels = 4, s.eta = true, s.velocity = true;
  return s;
}

SynthFrameRecord Sample(int position, const SynthRecordShape& s) {
  SynthFrameRecord r;
  r.position = position;
  r.time = position / 8.0;
  r.sea_fraction = 0.97, r.valid_fraction = 0.91, r.disparity_min = 101.25, r.disparity_max = 333.5;
  r.eta = Values(s.cells, 1);
  r.u = Values(s.levels * s.cells, 2), r.v = Values(s.levels * s.cells, 3), r.w = Values(s.levels * s.cells, 4);
  r.eta_truth = Values(s.cells, 5), r.u_s = Values(s.cells, 6), r.v_s = Values(s.cells, 7), r.w_s = Values(s.cells, 8);
  return r;
}

bool SameBits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

std::string ReadBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

TEST(SynthStore, RecordRoundTripsBitForBit) {
  const fs::path d = TempDir("roundtrip");
  const SynthRecordShape shape = Shape();
  const SynthFrameRecord r = Sample(7, shape);
  WriteSynthFrameRecord(FrameRecordPath(d, 7), r, shape);
  std::string why;
  const auto back = ReadSynthFrameRecord(FrameRecordPath(d, 7), 7, shape, &why);
  ASSERT_TRUE(back.has_value()) << why;
  EXPECT_EQ(back->position, 7);
  EXPECT_EQ(back->time, r.time);
  EXPECT_EQ(back->sea_fraction, r.sea_fraction);
  EXPECT_EQ(back->valid_fraction, r.valid_fraction);
  EXPECT_EQ(back->disparity_min, r.disparity_min);
  EXPECT_EQ(back->disparity_max, r.disparity_max);
  EXPECT_TRUE(SameBits(back->eta, r.eta));
  EXPECT_TRUE(SameBits(back->u, r.u) && SameBits(back->v, r.v) && SameBits(back->w, r.w));
  EXPECT_TRUE(SameBits(back->eta_truth, r.eta_truth) && SameBits(back->u_s, r.u_s) && SameBits(back->v_s, r.v_s) &&
              SameBits(back->w_s, r.w_s));
  // No temporary file is left beside it.
  EXPECT_EQ(std::distance(fs::directory_iterator(d / "frames"), fs::directory_iterator()), 1);
  fs::remove_all(d);
}

// --no-ground-truth keeps a small record (the frame's statistics only): resume needs it too.
TEST(SynthStore, ARecordWithoutGroundTruthHoldsTheStatisticsAlone) {
  const fs::path d = TempDir("images_only");
  SynthRecordShape shape;
  shape.cells = 300, shape.levels = 4;
  SynthFrameRecord r;
  r.position = 2, r.sea_fraction = 0.5;
  WriteSynthFrameRecord(FrameRecordPath(d, 2), r, shape);
  EXPECT_LT(fs::file_size(FrameRecordPath(d, 2)), 100u);
  const auto back = ReadSynthFrameRecord(FrameRecordPath(d, 2), 2, shape);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->sea_fraction, 0.5);
  EXPECT_TRUE(back->eta.empty() && back->u.empty() && back->u_s.empty());
  // A record whose arrays do not fit its shape is refused before anything is written.
  SynthFrameRecord wrong = Sample(3, Shape());
  wrong.u.pop_back();
  EXPECT_THROW(WriteSynthFrameRecord(FrameRecordPath(d, 3), wrong, Shape()), Error);
  EXPECT_FALSE(fs::exists(FrameRecordPath(d, 3)));
  fs::remove_all(d);
}

TEST(SynthStore, DamagedTruncatedOrForeignRecordsAreRejected) {
  const fs::path d = TempDir("damaged");
  const SynthRecordShape shape = Shape();
  const fs::path p = FrameRecordPath(d, 3);
  WriteSynthFrameRecord(p, Sample(3, shape), shape);
  std::string why;
  ASSERT_TRUE(ReadSynthFrameRecord(p, 3, shape, &why).has_value()) << why;
  // Another frame, another grid, other depth levels, no velocity.
  EXPECT_FALSE(ReadSynthFrameRecord(p, 4, shape, &why).has_value());
  EXPECT_NE(why.find("expected 4"), std::string::npos) << why;
  EXPECT_NE(why.find(p.string()), std::string::npos) << why;
  for (int k = 0; k < 3; ++k) {
    SynthRecordShape other = shape;
    if (k == 0) other.cells = 301;
    if (k == 1) other.levels = 3;
    if (k == 2) other.velocity = false;
    EXPECT_FALSE(ReadSynthFrameRecord(p, 3, other, &why).has_value()) << k;
    EXPECT_NE(why.find("grid cells"), std::string::npos) << why;
  }
  // One flipped bit anywhere in the arrays: the checksum catches it.
  const std::string bytes = ReadBytes(p);
  std::string flipped = bytes;
  flipped[flipped.size() / 2] ^= 0x10;
  std::ofstream(p, std::ios::binary | std::ios::trunc) << flipped;
  EXPECT_FALSE(ReadSynthFrameRecord(p, 3, shape, &why).has_value());
  EXPECT_NE(why.find("checksum"), std::string::npos) << why;
  // Cut short anywhere (as a write cut short would leave it, were it not renamed).
  for (size_t keep : {size_t(0), size_t(7), size_t(100), bytes.size() / 2, bytes.size() - 1}) {
    std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes.substr(0, keep);
    EXPECT_FALSE(ReadSynthFrameRecord(p, 3, shape, &why).has_value()) << keep;
  }
  // A reconstruct record is not a synth record.
  FrameRecord foreign;
  foreign.position = 3;
  WriteFrameRecord(p, foreign);
  EXPECT_FALSE(ReadSynthFrameRecord(p, 3, shape, &why).has_value());
  EXPECT_NE(why.find("WHVSSYN1"), std::string::npos) << why;
  EXPECT_FALSE(ReadSynthFrameRecord(FrameRecordPath(d, 9), 9, shape, &why).has_value());
  fs::remove_all(d);
}

// The manifest holds what changes the output (options, scene, software) and nothing else.
TEST(SynthStore, ManifestNamesWhatChangesTheOutput) {
  SynthOptions o;
  o.out = "/tmp/a";
  const nlohmann::json base = SynthManifest(o);
  EXPECT_TRUE(base.contains("software"));
  SynthOptions same = o;
  same.out = "/tmp/b", same.threads = 3, same.overwrite = true, same.stop_after_frames = 2;
  EXPECT_EQ(FirstDifference(base, SynthManifest(same)), "");
  SynthOptions frames = o;
  frames.frames = 5;
  EXPECT_EQ(FirstDifference(base, SynthManifest(frames)), "options.frames: 4 (earlier run) vs 5 (this run)");
  SynthOptions band = o;
  band.truth_band = "full";
  EXPECT_NE(FirstDifference(base, SynthManifest(band)).find("options.truth_band"), std::string::npos);
  SynthOptions seed = o;
  seed.scene.sea.seed += 1;
  EXPECT_NE(FirstDifference(base, SynthManifest(seed)).find("scene.sea.seed"), std::string::npos);
  // Read back from disk (JSON numbers of every kind) it is still equal.
  const fs::path d = TempDir("manifest");
  WriteJson(d / "manifest.json", base);
  EXPECT_EQ(ManifestDifference(d, base), "");
  EXPECT_EQ(ManifestDifference(d / "none", base), "no manifest.json");
  fs::remove_all(d);
}

TEST(SynthStore, ExposureRoundTripsExactlyAndAnEditedSetupIsIgnored) {
  const fs::path d = TempDir("setup");
  EXPECT_FALSE(ReadSynthExposure(d).has_value());
  const double e = 0.1 + 1e-17 * 3;  // a value decimal text of few digits would not hold
  WriteSynthSetup(d, 1.0 / 3.0 * e);
  ASSERT_TRUE(ReadSynthExposure(d).has_value());
  EXPECT_EQ(*ReadSynthExposure(d), 1.0 / 3.0 * e);
  nlohmann::json s = ReadJson(d / "setup.json");
  s["exposure_decimal"] = 0.5;
  WriteJson(d / "setup.json", s);
  EXPECT_FALSE(ReadSynthExposure(d).has_value());
  std::ofstream(d / "setup.json") << "{ not json";
  EXPECT_FALSE(ReadSynthExposure(d).has_value());
  fs::remove_all(d);
}

TEST(SynthStore, TemporaryFilesOfAKilledRunAreRecognized) {
  const fs::path d = TempDir("temporary");
  fs::create_directories(d / "cam0");
  for (const char* f : {"cam0/000001.tmp1234.png", "frames/000002.rec.tmp.99", "cam0/000003.png", "gt/x.tmp.nc"}) {
    fs::create_directories((d / f).parent_path());
    std::ofstream(d / f) << "x";
  }
  EXPECT_TRUE(IsTemporaryImagePath(d / "cam0/000001.tmp1234.png"));
  EXPECT_FALSE(IsTemporaryImagePath(d / "cam0/000003.png"));
  EXPECT_FALSE(IsTemporaryImagePath(d / "cam0/000003.tmp.png"));
  RemoveTemporaryFiles(d);
  EXPECT_FALSE(fs::exists(d / "cam0/000001.tmp1234.png"));
  EXPECT_FALSE(fs::exists(d / "frames/000002.rec.tmp.99"));
  EXPECT_TRUE(fs::exists(d / "cam0/000003.png"));
  EXPECT_TRUE(fs::exists(d / "gt/x.tmp.nc"));  // not a temporary name of WHVS's writers
  fs::remove_all(d);
}

}  // namespace
}  // namespace whvs
