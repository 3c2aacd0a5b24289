#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/core/logging.h"
#include "whvs/core/parallel.h"
#include "whvs/core/progress.h"

namespace whvs {
namespace {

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
  // A failing fill leaves the previous folder as it was and no partial folder.
  EXPECT_THROW(WriteFolderAtomically(out,
                                     [](const fs::path& partial) {
                                       EXPECT_TRUE(fs::is_empty(partial));
                                       std::ofstream(partial / "eta.nc") << "half";
                                       WHVS_THROW("disk full");
                                     }),
               Error);
  EXPECT_EQ(ReadTextFile(out / "old.txt"), "previous run");
  EXPECT_FALSE(fs::exists(dir / "run.partial"));
  // A complete fill replaces it.
  WriteFolderAtomically(out, [](const fs::path& partial) { std::ofstream(partial / "eta.nc") << "whole"; });
  EXPECT_EQ(ReadTextFile(out / "eta.nc"), "whole");
  EXPECT_FALSE(fs::exists(out / "old.txt"));
  EXPECT_FALSE(fs::exists(dir / "run.partial"));
  fs::remove_all(dir);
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
