#include "whvs/io/sequence.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <string>
#include <system_error>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "whvs/core/error.h"
#include "whvs/core/test_support.h"

namespace whvs {
namespace {

namespace fs = std::filesystem;

using whvs::testing::TestDir;
using whvs::testing::TestRoot;

// Writes a tiny 4x3 gray image (the format follows the extension).
void WriteTiny(const fs::path& path) {
  fs::create_directories(path.parent_path());
  cv::Mat img(3, 4, CV_8UC1, cv::Scalar(77));
  ASSERT_TRUE(cv::imwrite(path.string(), img)) << path;
}

void WriteAll(const fs::path& dir, const std::vector<std::string>& names) {
  for (const std::string& n : names) WriteTiny(dir / n);
}

using whvs::testing::ExpectError;

std::string Num(int i, int width = 6) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%0*d", width, i);
  return buf;
}

std::string WassName(int frame, long long stamp, int stamp_width, int cam,
                     const std::string& ext = ".png") {
  char buf[96];
  std::snprintf(buf, sizeof buf, "%06d_%0*lld_%02d%s", frame, stamp_width, stamp, cam,
                ext.c_str());
  return buf;
}

TEST(NaturalLess, NumericAware) {
  EXPECT_TRUE(NaturalLess("img2", "img10"));
  EXPECT_FALSE(NaturalLess("img10", "img2"));
  EXPECT_TRUE(NaturalLess("000009.png", "000010.png"));
  EXPECT_TRUE(NaturalLess("frame_9_b", "frame_10_a"));
  EXPECT_TRUE(NaturalLess("a", "b"));
  EXPECT_TRUE(NaturalLess("IMG1", "img2"));    // case-insensitive
  EXPECT_TRUE(NaturalLess("img", "img1"));     // prefix first
  EXPECT_TRUE(NaturalLess("img1", "img01"));   // equal values: fewer zeros first
  EXPECT_FALSE(NaturalLess("img01", "img1"));
  EXPECT_FALSE(NaturalLess("same", "same"));
  // 16-digit runs do not overflow.
  EXPECT_TRUE(NaturalLess("x_1400251234567890", "x_1400251234567891"));
  EXPECT_TRUE(NaturalLess("x_999999999999999999999", "x_1000000000000000000000"));
}

TEST(Sequence, PlainPairsByNameInNaturalOrderWithFps) {
  const fs::path root = TestDir();
  std::vector<std::string> names;
  for (int i = 1; i <= 12; ++i) names.push_back(Num(i) + ".png");
  WriteAll(root / "cam0", names);
  WriteAll(root / "cam1", names);
  SequenceOptions opt;
  opt.fps = 4;
  const StereoSequence seq = OpenStereoSequence(root, opt);
  EXPECT_EQ(seq.layout, "plain");
  EXPECT_EQ(seq.root, root);
  EXPECT_EQ(seq.config_dir, root / "config");
  EXPECT_EQ(seq.timestamp_unit, "");
  ASSERT_EQ(seq.frames.size(), 12u);
  for (int i = 0; i < 12; ++i) {
    const StereoFrame& f = seq.frames[i];
    EXPECT_EQ(f.index, i);
    EXPECT_EQ(f.source_index, i);
    EXPECT_EQ(f.cam0.filename().string(), Num(i + 1) + ".png");
    EXPECT_EQ(f.cam1, root / "cam1" / (Num(i + 1) + ".png"));
    EXPECT_DOUBLE_EQ(f.time, i / 4.0);
    EXPECT_FALSE(f.has_timestamp);
    EXPECT_EQ(f.frame_number, -1);
  }
  // 000010 comes right after 000009.
  EXPECT_EQ(seq.frames[8].cam0.filename().string(), "000009.png");
  EXPECT_EQ(seq.frames[9].cam0.filename().string(), "000010.png");
}

TEST(Sequence, PlainPairsByPositionWhenNamesDiffer) {
  const fs::path root = TestDir();
  WriteAll(root / "cam0", {"img10.png", "img2.png", "img1.png"});
  WriteAll(root / "cam1", {"right_10.png", "right_1.png", "right_2.png"});
  SequenceOptions opt;
  opt.fps = 2;
  const StereoSequence seq = OpenStereoSequence(root, opt);
  ASSERT_EQ(seq.frames.size(), 3u);
  EXPECT_EQ(seq.frames[0].cam0.filename(), "img1.png");
  EXPECT_EQ(seq.frames[1].cam0.filename(), "img2.png");
  EXPECT_EQ(seq.frames[2].cam0.filename(), "img10.png");
  EXPECT_EQ(seq.frames[0].cam1.filename(), "right_1.png");
  EXPECT_EQ(seq.frames[1].cam1.filename(), "right_2.png");
  EXPECT_EQ(seq.frames[2].cam1.filename(), "right_10.png");
  EXPECT_DOUBLE_EQ(seq.frames[2].time, 1.0);
}

TEST(Sequence, PlainAcceptsAnyCaseAndIgnoresOtherFiles) {
  const fs::path root = TestDir();
  WriteAll(root / "cam0", {"a1.PNG", "a2.PNG"});
  WriteAll(root / "cam1", {"a1.Tif", "a2.Tif"});  // another format in cam1: warned, allowed
  std::ofstream(root / "cam0" / "notes.txt") << "not an image";
  std::ofstream(root / "cam0" / "._a1.PNG") << "macOS resource fork";
  fs::create_directories(root / "cam0" / "sub.png");  // a folder, not an image
  const StereoSequence seq = OpenStereoSequence(root, SequenceOptions{});  // fps 0: 1 Hz
  ASSERT_EQ(seq.frames.size(), 2u);
  EXPECT_EQ(seq.frames[1].cam0.filename(), "a2.PNG");
  EXPECT_EQ(seq.frames[1].cam1.filename(), "a2.Tif");
  EXPECT_DOUBLE_EQ(seq.frames[1].time, 1.0);
}

TEST(Sequence, SelectionFirstStepCount) {
  const fs::path root = TestDir();
  std::vector<std::string> names;
  for (int i = 0; i < 10; ++i) names.push_back(Num(i) + ".jpg");
  WriteAll(root / "cam0", names);
  WriteAll(root / "cam1", names);
  SequenceOptions opt;
  opt.fps = 10;
  opt.first = 3;
  opt.step = 2;
  opt.count = 3;
  const StereoSequence seq = OpenStereoSequence(root, opt);
  ASSERT_EQ(seq.frames.size(), 3u);
  const int src[] = {3, 5, 7};
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(seq.frames[i].index, i);
    EXPECT_EQ(seq.frames[i].source_index, src[i]);
    EXPECT_EQ(seq.frames[i].cam0.filename().string(), Num(src[i]) + ".jpg");
    EXPECT_NEAR(seq.frames[i].time, 0.2 * i, 1e-12);
  }
  opt.count = -1;
  EXPECT_EQ(OpenStereoSequence(root, opt).frames.size(), 4u);  // 3, 5, 7, 9
  opt.first = 10;
  ExpectError([&] { OpenStereoSequence(root, opt); }, {root.string(), "first frame 10"});
}

TEST(Sequence, WassEpochMillisecondsPairsByFrameNumber) {
  const fs::path root = TestDir();
  const long long t0 = 1400251234567LL;  // 13-digit epoch milliseconds
  for (int i = 0; i < 12; ++i) {
    const long long t = t0 + 250LL * i;  // 4 Hz
    WriteTiny(root / "input" / "cam0" / WassName(i, t, 13, 1, ".tif"));
    WriteTiny(root / "input" / "cam1" / WassName(i, t + (i % 3) - 1, 13, 2, ".tif"));
  }
  fs::create_directories(root / "config");
  const StereoSequence seq = OpenStereoSequence(root, SequenceOptions{});
  EXPECT_EQ(seq.layout, "wass");
  EXPECT_EQ(seq.timestamp_unit, "ms");
  EXPECT_EQ(seq.config_dir, root / "config");
  EXPECT_NEAR(seq.max_camera_skew, 0.001, 1e-12);
  ASSERT_EQ(seq.frames.size(), 12u);
  for (int i = 0; i < 12; ++i) {
    EXPECT_TRUE(seq.frames[i].has_timestamp);
    EXPECT_EQ(seq.frames[i].frame_number, i);
    EXPECT_NEAR(seq.frames[i].time, 0.25 * i, 1e-9);
    EXPECT_EQ(seq.frames[i].cam0.parent_path(), root / "input" / "cam0");
  }
  EXPECT_EQ(seq.frames[9].cam0.filename().string(), WassName(9, t0 + 2250, 13, 1, ".tif"));
  EXPECT_EQ(seq.frames[10].cam0.filename().string(), WassName(10, t0 + 2500, 13, 1, ".tif"));
  EXPECT_EQ(seq.frames[10].cam1.filename().string(), WassName(10, t0 + 2500, 13, 2, ".tif"));

  // Selection: times relative to the first selected frame.
  SequenceOptions opt;
  opt.first = 4;
  opt.step = 3;
  const StereoSequence sel = OpenStereoSequence(root, opt);
  ASSERT_EQ(sel.frames.size(), 3u);  // 4, 7, 10
  EXPECT_EQ(sel.frames[2].frame_number, 10);
  EXPECT_NEAR(sel.frames[2].time, 1.5, 1e-9);
}

TEST(Sequence, WassEpochMicroseconds) {
  const fs::path root = TestDir();
  const long long t0 = 1400251234567890LL;  // 16 digits
  for (int i = 0; i < 5; ++i) {
    WriteTiny(root / "input" / "cam0" / WassName(i, t0 + 83333LL * i, 16, 1));
    WriteTiny(root / "input" / "cam1" / WassName(i, t0 + 83333LL * i + 40, 16, 2));
  }
  const StereoSequence seq = OpenStereoSequence(root, SequenceOptions{});
  EXPECT_EQ(seq.timestamp_unit, "us");
  EXPECT_NEAR(seq.max_camera_skew, 40e-6, 1e-12);
  ASSERT_EQ(seq.frames.size(), 5u);
  EXPECT_NEAR(seq.frames[4].time, 4 * 0.083333, 1e-9);
}

TEST(Sequence, WassZeroPaddedCountersFromTheWassDocs) {
  // WASS "Getting started" (W07): 000001_0000000083342_01.tif ... -> microseconds, 12 Hz.
  {
    const fs::path root = TestDir() / "w07";
    const long long c0[] = {0, 83342, 166652, 249994, 333336, 416678};
    const long long c1[] = {0, 83341, 166650, 249991, 333333, 416674};
    for (int i = 0; i < 6; ++i) {
      WriteTiny(root / "input" / "cam0" / WassName(i, c0[i], 13, 1, ".tif"));
      WriteTiny(root / "input" / "cam1" / WassName(i, c1[i], 13, 2, ".tif"));
    }
    const StereoSequence seq = OpenStereoSequence(root, SequenceOptions{});
    EXPECT_EQ(seq.timestamp_unit, "us");
    EXPECT_NEAR(seq.frames[5].time, 0.416678, 1e-12);
    EXPECT_NEAR(seq.max_camera_skew, 4e-6, 1e-12);
    // An explicit unit wins; then the same skew is 4 ms, inside the 5 ms default.
    SequenceOptions ms;
    ms.timestamp_unit = "ms";
    EXPECT_NEAR(OpenStereoSequence(root, ms).frames[5].time, 416.678, 1e-9);
  }
  // WASS/WASSfast tutorial: 000001_0000000000199_01.tif ... -> milliseconds, 5 Hz.
  {
    const fs::path root = TestDir() / "wassfast";
    const long long c[] = {0, 199, 399, 599};
    for (int i = 0; i < 4; ++i) {
      WriteTiny(root / "input" / "cam0" / WassName(i, c[i], 13, 1, ".tif"));
      WriteTiny(root / "input" / "cam1" / WassName(i, c[i], 13, 2, ".tif"));
    }
    const StereoSequence seq = OpenStereoSequence(root, SequenceOptions{});
    EXPECT_EQ(seq.timestamp_unit, "ms");
    EXPECT_NEAR(seq.frames[3].time, 0.599, 1e-12);
    EXPECT_EQ(seq.max_camera_skew, 0.0);
    // With fps the unit closest to 1/fps is chosen.
    SequenceOptions opt;
    opt.fps = 5000;
    EXPECT_EQ(OpenStereoSequence(root, opt).timestamp_unit, "us");
  }
}

TEST(Sequence, WassFolderWithoutTimestampNames) {
  // WASS's video-sync helpers write input/cam0/000000.tif: paired by name, timed by fps.
  const fs::path root = TestDir();
  WriteAll(root / "input" / "cam0", {"000000.tif", "000001.tif", "000002.tif"});
  WriteAll(root / "input" / "cam1", {"000000.tif", "000001.tif", "000002.tif"});
  SequenceOptions opt;
  opt.fps = 12;
  const StereoSequence seq = OpenStereoSequence(root, opt);
  EXPECT_EQ(seq.layout, "wass");
  ASSERT_EQ(seq.frames.size(), 3u);
  EXPECT_FALSE(seq.frames[2].has_timestamp);
  EXPECT_NEAR(seq.frames[2].time, 2.0 / 12, 1e-12);
}

TEST(Sequence, WassSkewBeyondToleranceIsAnError) {
  const fs::path root = TestDir();
  for (int i = 0; i < 4; ++i) {
    const long long t = 1400251234567LL + 100LL * i;
    WriteTiny(root / "input" / "cam0" / WassName(i, t, 13, 1));
    WriteTiny(root / "input" / "cam1" / WassName(i, t + (i == 2 ? 7 : 0), 13, 2));
  }
  ExpectError([&] { OpenStereoSequence(root, SequenceOptions{}); },
              {root.string(), "unmatched timestamps", WassName(2, 1400251234767LL, 13, 1),
               WassName(2, 1400251234774LL, 13, 2), "7 ms"});
  SequenceOptions loose;
  loose.max_skew = 0.010;
  const StereoSequence seq = OpenStereoSequence(root, loose);
  EXPECT_NEAR(seq.max_camera_skew, 0.007, 1e-12);
  SequenceOptions unchecked;
  unchecked.max_skew = -1;
  EXPECT_EQ(OpenStereoSequence(root, unchecked).frames.size(), 4u);
}

TEST(Sequence, WassMissingFrameNumberListsNames) {
  const fs::path root = TestDir();
  for (int i = 0; i < 5; ++i) {
    const long long t = 1400251234567LL + 100LL * i;
    WriteTiny(root / "input" / "cam0" / WassName(i, t, 13, 1));
    if (i != 3) WriteTiny(root / "input" / "cam1" / WassName(i, t, 13, 2));
  }
  ExpectError([&] { OpenStereoSequence(root, SequenceOptions{}); },
              {"do not hold the same WASS frame numbers", (root / "input" / "cam0").string(),
               WassName(3, 1400251234867LL, 13, 1)});
}

TEST(Sequence, KeepUnpairedKeepsAFrameWithoutPartnerInOrder) {
  {  // WASS: cam1 dropped frame 3; its time comes from cam0's timestamp.
    const fs::path root = TestDir() / "wass";
    for (int i = 0; i < 5; ++i) {
      const long long t = 1400251234567LL + 100LL * i;
      WriteTiny(root / "input" / "cam0" / WassName(i, t, 13, 1));
      if (i != 3) WriteTiny(root / "input" / "cam1" / WassName(i, t, 13, 2));
    }
    SequenceOptions o;
    o.keep_unpaired = true;
    const StereoSequence seq = OpenStereoSequence(root, o);
    ASSERT_EQ(seq.frames.size(), 5u);
    for (int i = 0; i < 5; ++i) {
      EXPECT_EQ(seq.frames[size_t(i)].frame_number, i);
      EXPECT_NEAR(seq.frames[size_t(i)].time, 0.1 * i, 1e-9);
      EXPECT_FALSE(seq.frames[size_t(i)].cam0.empty());
      EXPECT_EQ(seq.frames[size_t(i)].cam1.empty(), i == 3);
    }
  }
  {  // Plain, identical names: cam0 lacks 000004, cam1 lacks 000005.
    const fs::path root = TestDir() / "plain";
    WriteAll(root / "cam0", {"000001.png", "000002.png", "000003.png", "000005.png"});
    WriteAll(root / "cam1", {"000001.png", "000002.png", "000003.png", "000004.png"});
    SequenceOptions o;
    o.keep_unpaired = true;
    o.fps = 2;
    const StereoSequence seq = OpenStereoSequence(root, o);
    ASSERT_EQ(seq.frames.size(), 5u);
    EXPECT_EQ(seq.frames[3].cam0, fs::path());
    EXPECT_EQ(seq.frames[3].cam1.filename(), "000004.png");
    EXPECT_EQ(seq.frames[4].cam0.filename(), "000005.png");
    EXPECT_EQ(seq.frames[4].cam1, fs::path());
    EXPECT_NEAR(seq.frames[4].time, 2.0, 1e-12);
  }
  {  // Pairing by position cannot tell which frame is missing: still an error.
    const fs::path root = TestDir() / "position";
    WriteAll(root / "cam0", {"L1.png", "L2.png", "L3.png"});
    WriteAll(root / "cam1", {"R1.png", "R2.png"});
    SequenceOptions o;
    o.keep_unpaired = true;
    ExpectError([&] { OpenStereoSequence(root, o); }, {"different frame counts"});
  }
}

TEST(Sequence, WassMixedNamesAndDecreasingTimestamps) {
  {
    const fs::path root = TestDir() / "mixed";
    WriteAll(root / "input" / "cam0", {WassName(0, 1400251234567LL, 13, 1), "extra.png"});
    WriteAll(root / "input" / "cam1", {WassName(0, 1400251234567LL, 13, 2), "extra.png"});
    ExpectError([&] { OpenStereoSequence(root, SequenceOptions{}); },
                {(root / "input" / "cam0").string(), "extra.png", "mixed file names"});
  }
  {
    const fs::path root = TestDir() / "decreasing";
    const long long t[] = {1400251234567LL, 1400251234667LL, 1400251234600LL};
    for (int i = 0; i < 3; ++i) {
      WriteTiny(root / "input" / "cam0" / WassName(i, t[i], 13, 1));
      WriteTiny(root / "input" / "cam1" / WassName(i, t[i], 13, 2));
    }
    ExpectError([&] { OpenStereoSequence(root, SequenceOptions{}); },
                {"do not increase", WassName(2, t[2], 13, 1)});
  }
}

TEST(Sequence, PlainCountMismatchListsUnmatchedNames) {
  const fs::path root = TestDir();
  WriteAll(root / "cam0", {"L1.png", "L2.png", "L3.png", "L4.png"});
  WriteAll(root / "cam1", {"R1.png", "R2.png"});
  ExpectError([&] { OpenStereoSequence(root, SequenceOptions{}); },
              {"different frame counts", (root / "cam0").string(), "4 images", "has 2",
               "L3.png", "L4.png"});
}

TEST(Sequence, PlainPartialNameOverlapListsUnmatchedNames) {
  const fs::path root = TestDir();
  WriteAll(root / "cam0", {"000001.png", "000002.png", "000003.png", "000005.png"});
  WriteAll(root / "cam1", {"000001.png", "000002.png", "000003.png", "000004.png"});
  ExpectError([&] { OpenStereoSequence(root, SequenceOptions{}); },
              {root.string(), "000005.png", "000004.png", "only in"});
}

TEST(Sequence, MixedExtensionsAreAnError) {
  const fs::path root = TestDir();
  WriteAll(root / "cam0", {"000001.png", "000002.tif"});
  WriteAll(root / "cam1", {"000001.png", "000002.png"});
  ExpectError([&] { OpenStereoSequence(root, SequenceOptions{}); },
              {(root / "cam0").string(), "mixed image extensions", ".png", ".tif"});
}

TEST(Sequence, MissingFoldersAndImages) {
  const fs::path root = TestDir();
  ExpectError([&] { OpenStereoSequence(root / "nope", SequenceOptions{}); },
              {(root / "nope").string(), "does not exist"});
  ExpectError([&] { OpenStereoSequence(root, SequenceOptions{}); },
              {root.string(), "no camera folders"});
  WriteAll(root / "cam0", {"a.png"});
  ExpectError([&] { OpenStereoSequence(root, SequenceOptions{}); },
              {(root / "cam1").string(), "missing"});
  fs::create_directories(root / "cam1");
  std::ofstream(root / "cam1" / "readme.txt") << "no images here";
  ExpectError([&] { OpenStereoSequence(root, SequenceOptions{}); },
              {(root / "cam1").string(), "no images"});
  // An empty image is listed: it is a frame that fails when read (a NaN frame), not an error
  // of the whole sequence.
  std::ofstream(root / "cam1" / "a.png");  // 0 bytes
  EXPECT_EQ(OpenStereoSequence(root, SequenceOptions{}).frames.size(), 1u);
  WriteTiny(root / "cam1" / "a.png");
  SequenceOptions opt;
  opt.config_dir = root / "calib";
  ExpectError([&] { OpenStereoSequence(root, opt); }, {(root / "calib").string()});
  fs::create_directories(root / "calib");
  EXPECT_EQ(OpenStereoSequence(root, opt).config_dir, root / "calib");
}

TEST(Sequence, BadOptions) {
  const auto bad = [](const std::function<void(SequenceOptions&)>& edit, const std::string& field) {
    SequenceOptions opt;
    edit(opt);
    ExpectError([&] { opt.Check(); }, {field});
    ExpectError([&] { OpenStereoSequence(TestRoot(), opt); }, {field});
  };
  bad([](SequenceOptions& o) { o.fps = -1; }, "fps");
  bad([](SequenceOptions& o) { o.first = -1; }, "first");
  bad([](SequenceOptions& o) { o.count = 0; }, "count");
  bad([](SequenceOptions& o) { o.step = 0; }, "step");
  bad([](SequenceOptions& o) { o.timestamp_unit = "s"; }, "timestamp_unit");
  EXPECT_NO_THROW(SequenceOptions{}.Check());
}

TEST(Sequence, ArcticDataOpensAsPlain) {
  const fs::path root = fs::path(WHVS_SHARED_DATA_DIR) / "arctic";
  if (!fs::exists(root)) GTEST_SKIP() << root << " not present";
  SequenceOptions opt;
  opt.fps = 1;
  const StereoSequence seq = OpenStereoSequence(root, opt);
  EXPECT_EQ(seq.layout, "plain");
  EXPECT_EQ(seq.config_dir, root / "config");
  EXPECT_TRUE(fs::is_directory(seq.config_dir));
  ASSERT_EQ(seq.frames.size(), 6u);
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(seq.frames[i].cam0, root / "cam0" / (Num(i + 1) + ".tiff"));
    EXPECT_EQ(seq.frames[i].cam1, root / "cam1" / (Num(i + 1) + ".tiff"));
    EXPECT_FALSE(seq.frames[i].has_timestamp);
    EXPECT_DOUBLE_EQ(seq.frames[i].time, i);
  }
}

}  // namespace
}  // namespace whvs
