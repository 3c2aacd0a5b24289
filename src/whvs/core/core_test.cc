#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "whvs/core/cpu_load.h"
#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/core/logging.h"
#include "whvs/core/parallel.h"
#include "whvs/core/progress.h"

namespace whvs {
namespace {

// The kernel's counters as /proc shows them (proc(5)): the busy ticks of the summary line, a
// process's utime + stime behind a command name with spaces and parentheses, the cores others
// used between two readings.
TEST(CpuLoad, ParsesCountersAndSubtractsOwnTime) {
  EXPECT_EQ(OtherCpuLoad::BusyTicks("cpu  100 5 40 9000 7 3 2 1 0 0"), 100 + 5 + 40 + 3 + 2 + 1);
  EXPECT_EQ(OtherCpuLoad::BusyTicks("cpu0 100 5 40 9000 7 3 2 1 0 0"), -1);  // a per-core line
  EXPECT_EQ(OtherCpuLoad::BusyTicks("cpu 1 2 3"), -1);
  const std::string stat = "4144 (my (odd) prog) R 4137 4137 26885 0 -1 4194304 130 0 0 0 250 31 0 0 20 0 1";
  EXPECT_EQ(OtherCpuLoad::ProcessTicks(stat), 250 + 31);
  EXPECT_EQ(OtherCpuLoad::ProcessTicks("4144 (x) R 1 2"), -1);
  EXPECT_EQ(OtherCpuLoad::ProcessTicks("no parenthesis"), -1);
  // 2 s at 100 ticks/s: 300 busy ticks of which 180 ours -> others used 0.6 cores.
  EXPECT_NEAR(OtherCpuLoad::OtherCores(1000, 500, 1300, 680, 100, 2.0), 0.6, 1e-12);
  EXPECT_EQ(OtherCpuLoad::OtherCores(1000, 500, 1100, 650, 100, 2.0), 0.0);  // counter skew: not negative
  EXPECT_EQ(OtherCpuLoad::OtherCores(-1, 500, 1100, 650, 100, 2.0), -1);
  OtherCpuLoad load;  // on this machine: readable, a finite number of cores
  const double cores = load.Sample();
  EXPECT_TRUE(cores == -1 || (cores >= 0 && cores < 4096)) << cores;
}

TEST(Error, CheckThrowsWithMessage) {
  try {
    WHVS_CHECK(1 + 1 == 3, "scene.json: field 'hs' must be > 0, got ", -1.5);
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "scene.json: field 'hs' must be > 0, got -1.5");
  }
}

TEST(Fs, WriteAtomicallyLeavesNothingOnFailure) {
  const auto dir = std::filesystem::temp_directory_path() / "whvs_core_test";
  std::filesystem::create_directories(dir);
  const auto target = dir / "out.txt";
  std::filesystem::remove(target);
  EXPECT_THROW(WriteAtomically(target,
                               [](const std::filesystem::path& tmp) {
                                 std::ofstream(tmp) << "half";
                                 WHVS_THROW("disk full");
                               }),
               Error);
  EXPECT_FALSE(std::filesystem::exists(target));
  EXPECT_FALSE(std::filesystem::exists(TemporaryPathFor(target)));
  WriteAtomically(target, [](const std::filesystem::path& tmp) { std::ofstream(tmp) << "whole"; });
  EXPECT_EQ(ReadTextFile(target), "whole");
  std::filesystem::remove_all(dir);
}

TEST(Fs, WriteFolderAtomicallyReplacesOnlyWhenComplete) {
  namespace fs = std::filesystem;
  const auto dir = fs::temp_directory_path() / "whvs_core_test_folder";
  fs::remove_all(dir);
  const auto out = dir / "run";
  fs::create_directories(out);
  std::ofstream(out / "old.txt") << "previous run";
  WriteOutputMarker(out, "test");
  // A failing fill leaves the previous folder as it was and no partial folder.
  EXPECT_THROW(WriteFolderAtomically(out, "test",
                                     [](const fs::path& partial) {
                                       EXPECT_TRUE(IsWhvsOutputFolder(partial));  // only the marker
                                       EXPECT_EQ(std::distance(fs::directory_iterator(partial),
                                                               fs::directory_iterator()), 1);
                                       std::ofstream(partial / "eta.nc") << "half";
                                       WHVS_THROW("disk full");
                                     }),
               Error);
  EXPECT_EQ(ReadTextFile(out / "old.txt"), "previous run");
  EXPECT_FALSE(fs::exists(dir / "run.partial"));
  // A complete fill replaces it, also when the path ends in a separator.
  WriteFolderAtomically(out.string() + "/", "test",
                        [](const fs::path& partial) { std::ofstream(partial / "eta.nc") << "whole"; });
  EXPECT_EQ(ReadTextFile(out / "eta.nc"), "whole");
  EXPECT_TRUE(IsWhvsOutputFolder(out));
  EXPECT_FALSE(fs::exists(out / "old.txt"));
  EXPECT_FALSE(fs::exists(dir / "run.partial"));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);  // nothing set aside left
  fs::remove_all(dir);
}

TEST(Fs, AFolderWhvsDidNotWriteIsNeverReplaced) {
  namespace fs = std::filesystem;
  const auto dir = fs::temp_directory_path() / "whvs_core_test_foreign";
  fs::remove_all(dir);
  fs::create_directories(dir / "images");
  std::ofstream(dir / "images" / "0001.png") << "a user's image";
  try {
    CheckOutputFolder(dir / "images", {}, /*overwrite=*/true);
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not written by WHVS"), std::string::npos) << e.what();
  }
  EXPECT_THROW(WriteFolderAtomically(dir / "images", "test", [](const fs::path&) {}), Error);
  EXPECT_EQ(ReadTextFile(dir / "images" / "0001.png"), "a user's image");
  // Nor a foreign folder that happens to have the partial folder's name.
  fs::create_directories(dir / "x.partial");
  std::ofstream(dir / "x.partial" / "notes.txt") << "mine";
  EXPECT_THROW(WriteFolderAtomically(dir / "x", "test", [](const fs::path&) {}), Error);
  EXPECT_EQ(ReadTextFile(dir / "x.partial" / "notes.txt"), "mine");
  EXPECT_FALSE(fs::exists(dir / "x"));
  fs::remove_all(dir);
}

TEST(Fs, AnOutputFolderMayNotBeContainOrLieInsideAnInput) {
  namespace fs = std::filesystem;
  const auto dir = fs::temp_directory_path() / "whvs_core_test_inputs";
  fs::remove_all(dir);
  fs::create_directories(dir / "seq" / "cam0");
  std::ofstream(dir / "seq" / "eta.nc") << "x";
  auto message = [&](const fs::path& out, const fs::path& input) -> std::string {
    try {
      CheckOutputFolder(out, {input}, /*overwrite=*/true);
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  const fs::path seq = dir / "seq";
  EXPECT_NE(message(seq, seq).find("is the input"), std::string::npos);
  EXPECT_NE(message(seq.string() + "/", seq).find("is the input"), std::string::npos);
  EXPECT_NE(message(dir / "seq" / ".." / "seq" / ".", seq).find("is the input"), std::string::npos);
  EXPECT_NE(message(dir, seq).find("contains the input"), std::string::npos);
  EXPECT_NE(message(seq / "out", seq).find("lies inside the input"), std::string::npos);
  EXPECT_NE(message(seq, seq / "eta.nc").find("contains the input"), std::string::npos);
  EXPECT_NE(message(seq / "eta.nc", seq / "eta.nc").find("is the input"), std::string::npos);
  // Beside a file input is fine (e.g. a spectrum folder next to the eta.nc it analyses).
  EXPECT_EQ(message(seq / "spectrum", seq / "eta.nc"), "");
  EXPECT_EQ(message(dir / "seq_out", seq), "");  // a sibling whose name starts alike
  // Through a symbolic link too.
  fs::create_directory_symlink(seq, dir / "link");
  EXPECT_NE(message(dir / "link", seq).find("is the input"), std::string::npos);
  fs::remove_all(dir);
}

TEST(Fs, NormalizePathAndTemporaryNames) {
  namespace fs = std::filesystem;
  EXPECT_EQ(NormalizePath("/a/b/"), fs::path("/a/b"));
  EXPECT_EQ(NormalizePath("/a/./b//c/../d"), fs::path("/a/b/d"));
  EXPECT_EQ(NormalizePath("/"), fs::path("/"));
  EXPECT_TRUE(PathIsWithin("/a/b/c", "/a/b"));
  EXPECT_FALSE(PathIsWithin("/a/bc", "/a/b"));
  EXPECT_TRUE(IsTemporaryPath("/x/eta.nc.tmp.12345"));
  EXPECT_TRUE(IsTemporaryPath(TemporaryPathFor("/x/summary.json")));
  EXPECT_FALSE(IsTemporaryPath("/x/eta.nc"));
  EXPECT_FALSE(IsTemporaryPath("/x/a.tmp.b"));
}

TEST(Progress, ResumedItemsCountAsDoneButNotInTheRate) {
  SetLogLevel(LogLevel::kWarning);  // silent
  Progress p("test", 10, "frames");
  p.Skip(4);
  EXPECT_EQ(p.done(), 4);
  EXPECT_EQ(p.Rate(), 0.0);       // nothing computed here yet: no rate, no ETA
  EXPECT_EQ(p.EtaSeconds(), 0.0);
  p.Advance(2);
  EXPECT_EQ(p.done(), 6);
  const double t = p.ElapsedSeconds();
  // 2 items over the elapsed time (not 6), and the 4 left at that rate.
  EXPECT_NEAR(p.Rate(), 2 / t, 2 / t * 0.5);
  EXPECT_NEAR(p.EtaSeconds(), 4 / p.Rate(), 4 / p.Rate() * 0.5);
  SetLogLevel(LogLevel::kInfo);
}

TEST(ProcessGroup, WithoutALauncherItIsOneProcess) {
  // ctest starts no MPI launcher (and WHVS_MPI is unset): one process, collectives are
  // identities.
  if (std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE") || std::getenv("PMIX_RANK") ||
      std::getenv("WHVS_MPI"))
    GTEST_SKIP() << "started under an MPI launcher";
  ProcessGroup& g = ProcessGroup::World();
  EXPECT_EQ(g.rank(), 0);
  EXPECT_EQ(g.size(), 1);
  EXPECT_FALSE(g.mpi());
  EXPECT_EQ(g.Broadcast("setup"), "setup");
  EXPECT_TRUE(g.AllTrue(true));
  EXPECT_FALSE(g.AllTrue(false));
  g.Barrier();
}

}  // namespace
}  // namespace whvs
