// Seeded fuzz passes over the PFM and NetCDF readers: random bit flips, byte changes,
// truncations, insertions and deletions of a valid file. Every read either returns or
// throws whvs::Error; any other exception (or a crash) fails, and some mutated inputs
// must be rejected, so that the readers are seen to check what they read.
#include <gtest/gtest.h>
#include <netcdf.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "whvs/core/error.h"
#include "whvs/core/test_support.h"
#include "whvs/io/netcdf.h"
#include "whvs/io/pfm.h"

namespace whvs {
namespace {

namespace fs = std::filesystem;
using whvs::testing::ReadBytes;
using whvs::testing::TestDir;
using whvs::testing::WriteBytes;

// 1..4 random edits; positions below `limit` (the whole string when limit is 0), except
// truncations, which may cut anywhere.
std::string Mutate(const std::string& in, size_t limit, std::mt19937& rng) {
  std::string s = in;
  const int edits = 1 + static_cast<int>(rng() % 4);
  for (int e = 0; e < edits && !s.empty(); ++e) {
    const size_t span = limit == 0 ? s.size() : std::min(limit, s.size());
    const size_t at = rng() % span;
    switch (rng() % 6) {
      case 0:
        s[at] = static_cast<char>(s[at] ^ (1 << (rng() % 8)));
        break;
      case 1:
        s[at] = static_cast<char>(rng() % 256);
        break;
      case 2:
        s.resize(rng() % s.size());
        break;
      case 3:
        s.insert(at, std::string(1 + rng() % 4, static_cast<char>(rng() % 256)));
        break;
      case 4:
        s.erase(at, 1 + rng() % 4);
        break;
      default:  // a large value in a 32-bit big-endian field
        if (at + 4 <= s.size()) {
          s[at] = static_cast<char>(0x7F);
          s[at + 1] = static_cast<char>(0xFF);
        }
        break;
    }
  }
  return s;
}

TEST(Fuzz, PfmReaderReturnsOrThrowsError) {
  const fs::path dir = TestDir();
  cv::Mat image(5, 7, CV_32FC1);
  for (int r = 0; r < image.rows; ++r)
    for (int c = 0; c < image.cols; ++c) image.at<float>(r, c) = 0.5f * static_cast<float>(r * 7 + c);
  WritePfm(dir / "base.pfm", image);
  const std::string base = ReadBytes(dir / "base.pfm");
  const size_t header = base.size() - 5 * 7 * sizeof(float);
  ASSERT_EQ(base.substr(0, header), "Pf\n7 5\n-1.0\n");

  const fs::path file = dir / "fuzz.pfm";
  std::mt19937 rng(7141u);
  const int kRuns = 4000;
  int rejected = 0, returned = 0;
  for (int run = 0; run < kRuns; ++run) {
    // Most edits in the header, where the parsing is; a quarter anywhere.
    const std::string s = Mutate(base, run % 4 == 0 ? 0 : header + 2, rng);
    WriteBytes(file, s);
    try {
      const cv::Mat m = ReadPfm(file);
      EXPECT_EQ(m.type(), CV_32FC1);
      EXPECT_FALSE(m.empty());
      // What is returned is what the header says, and the data were there.
      EXPECT_LE(m.total() * sizeof(float), s.size());
      ++returned;
    } catch (const Error& e) {
      EXPECT_EQ(std::string(e.what()).rfind(file.string() + ": ", 0), 0u) << e.what();
      ++rejected;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "run " << run << ": not a whvs::Error: " << e.what();
    }
  }
  RecordProperty("rejected", rejected);
  EXPECT_EQ(rejected + returned, kRuns);
  EXPECT_GT(rejected, kRuns / 4);
  EXPECT_GT(returned, kRuns / 20);
}

void Nc(int status) { ASSERT_EQ(status, NC_NOERR) << nc_strerror(status); }

// A small CDF-2 file: a record dimension, fixed and record variables, attributes.
void WriteClassic(const fs::path& file) {
  int nc = -1, dt = -1, dx = -1, vx = -1, veta = -1, vflag = -1;
  Nc(nc_create(file.c_str(), NC_CLOBBER | NC_64BIT_OFFSET, &nc));
  Nc(nc_def_dim(nc, "time", NC_UNLIMITED, &dt));
  Nc(nc_def_dim(nc, "x", 6, &dx));
  Nc(nc_def_var(nc, "x", NC_DOUBLE, 1, &dx, &vx));
  const int dims[2] = {dt, dx};
  Nc(nc_def_var(nc, "eta", NC_FLOAT, 2, dims, &veta));
  Nc(nc_def_var(nc, "flag", NC_SHORT, 2, dims, &vflag));
  Nc(nc_put_att_text(nc, NC_GLOBAL, "title", 4, "fuzz"));
  const double range[2] = {-5.0, 5.0};
  Nc(nc_put_att_double(nc, veta, "valid_range", NC_FLOAT, 2, range));
  Nc(nc_enddef(nc));
  const double x[6] = {0, 1, 2, 3, 4, 5};
  Nc(nc_put_var_double(nc, vx, x));
  float eta[4 * 6];
  short flag[4 * 6];
  for (int i = 0; i < 24; ++i) {
    eta[i] = 0.25f * static_cast<float>(i);
    flag[i] = static_cast<short>(i);
  }
  const size_t start[2] = {0, 0}, count[2] = {4, 6};
  Nc(nc_put_vara_float(nc, veta, start, count, eta));
  Nc(nc_put_vara_short(nc, vflag, start, count, flag));
  Nc(nc_close(nc));
}

TEST(Fuzz, ClassicNetcdfReaderReturnsOrThrowsError) {
  const fs::path dir = TestDir();
  WriteClassic(dir / "base.nc");
  const std::string base = ReadBytes(dir / "base.nc");
  // The header ends where the data of x (the first variable) begin: 48 bytes of x, 4
  // records of 24 + 12 bytes.
  const size_t header = base.size() - 48 - 4 * (24 + 12);
  {
    NetcdfReader r(dir / "base.nc");
    ASSERT_EQ(r.ReadFloat("eta")[23], 5.75f);
  }

  const fs::path file = dir / "fuzz.nc";
  std::mt19937 rng(9061u);
  const int kRuns = 3000;
  int rejected = 0, returned = 0;
  for (int run = 0; run < kRuns; ++run) {
    const std::string s = Mutate(base, header, rng);
    WriteBytes(file, s);
    try {
      NetcdfReader r(file);
      for (const std::string& v : r.VariableNames()) {
        const std::vector<double> values = r.ReadDouble(v);
        size_t n = 1;
        for (size_t d : r.Shape(v)) n *= d;
        EXPECT_EQ(values.size(), n);
      }
      ++returned;
    } catch (const Error& e) {
      EXPECT_EQ(std::string(e.what()).rfind(file.string() + ": ", 0), 0u) << e.what();
      ++rejected;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "run " << run << ": not a whvs::Error: " << e.what();
    }
  }
  RecordProperty("rejected", rejected);
  EXPECT_EQ(rejected + returned, kRuns);
  EXPECT_GT(rejected, kRuns / 4);
  EXPECT_GT(returned, 0);
}

}  // namespace
}  // namespace whvs
