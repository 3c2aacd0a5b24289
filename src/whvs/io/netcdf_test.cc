#include "whvs/io/netcdf.h"

#include <gtest/gtest.h>
#include <netcdf.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <string>
#include <system_error>
#include <vector>

#include "whvs/core/error.h"
#include "whvs/core/test_support.h"

namespace whvs {
namespace {

namespace fs = std::filesystem;

using whvs::testing::TestDir;
using whvs::testing::TestRoot;

// Number of entries in a directory (to see that no temporary file is left behind).
size_t EntryCount(const fs::path& dir) {
  size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    (void)e;
    ++n;
  }
  return n;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Netcdf, RoundTripAllTypesAndAttributes) {
  const fs::path dir = TestDir();
  const fs::path file = dir / "sea.nc";
  const size_t nt = 3, ny = 4, nx = 5;

  const std::vector<double> x = {0.0, 0.5, 1.0, 1.5, 2.0};
  const std::vector<double> y = {-1.0, -0.5, 0.0, 0.5};
  std::vector<float> f(ny * nx);
  std::vector<int> mask(ny * nx);
  std::vector<uint8_t> valid(ny * nx);
  for (size_t i = 0; i < f.size(); ++i) {
    f[i] = 0.25f * static_cast<float>(i) - 1.0f;
    mask[i] = static_cast<int>(i) * 1000 - 7;
    valid[i] = static_cast<uint8_t>(i * 13 % 256);
  }
  f[3] = std::numeric_limits<float>::quiet_NaN();

  {
    NetcdfWriter w(file);
    w.AddDimension("time", 0);
    w.AddDimension("y", ny);
    w.AddDimension("x", nx);
    w.AddVariable("time", NcType::kDouble, {"time"});
    w.AddVariable("x", NcType::kDouble, {"x"});
    w.AddVariable("y", NcType::kDouble, {"y"});
    w.AddVariable("depth", NcType::kFloat, {"y", "x"});
    w.AddVariable("label", NcType::kInt, {"y", "x"}, /*deflate=*/0);
    w.AddVariable("valid", NcType::kUByte, {"y", "x"}, /*deflate=*/9);
    w.AddVariable("eta", NcType::kFloat, {"time", "y", "x"});
    w.AddVariable("hs", NcType::kDouble, {});
    w.SetFillValue("eta", std::numeric_limits<float>::quiet_NaN());
    w.SetFillValue("label", -999.0);
    w.SetAttribute("depth", "_FillValue", 1e30);  // routed to SetFillValue (float type)
    w.SetAttribute("", "Conventions", "CF-1.8");
    w.SetAttribute("", "title", std::string("WHVS test"));
    w.SetAttribute("time", "units", "seconds since 2024-01-01 00:00:00");
    w.SetAttribute("x", "units", "m");
    w.SetAttribute("x", "axis", "X");
    w.SetAttribute("y", "units", "m");
    w.SetAttribute("eta", "units", "m");
    w.SetAttribute("eta", "long_name", "sea surface elevation");
    w.SetAttribute("eta", "standard_name", "sea_surface_height_above_mean_sea_level");
    w.SetAttribute("eta", "valid_range", std::vector<double>{-10.0, 10.0});
    w.SetAttribute("", "fps", 12.5);
    w.EndDefine();

    w.Write("x", x);
    w.Write("y", y);
    w.Write("depth", f);
    w.Write("label", mask);
    w.Write("valid", valid);
    w.Write("hs", std::vector<double>{1.75});
    for (size_t t = 0; t < nt; ++t) {
      std::vector<float> slab(ny * nx);
      for (size_t i = 0; i < slab.size(); ++i) slab[i] = static_cast<float>(100 * t + i) * 0.01f;
      w.WriteSlab("eta", {t, 0, 0}, {1, ny, nx}, slab.data());
      const double tt = 0.08 * static_cast<double>(t);
      w.WriteSlab("time", {t}, {1}, &tt);
    }
    w.SetAttribute("eta", "comment", "attribute set after EndDefine");
    EXPECT_FALSE(fs::exists(file)) << "final file must not exist before Close()";
    EXPECT_TRUE(fs::exists(w.temporary_path()));
    w.Close();
    EXPECT_FALSE(fs::exists(w.temporary_path()));
  }
  ASSERT_TRUE(fs::exists(file));
  EXPECT_EQ(EntryCount(dir), 1u);

  NetcdfReader r(file);
  EXPECT_TRUE(r.HasVariable("eta"));
  EXPECT_FALSE(r.HasVariable("nope"));
  EXPECT_TRUE(r.HasDimension("time"));
  EXPECT_EQ(r.DimensionLength("time"), nt);
  EXPECT_EQ(r.Shape("eta"), (std::vector<size_t>{nt, ny, nx}));
  EXPECT_EQ(r.Dimensions("eta"), (std::vector<std::string>{"time", "y", "x"}));
  EXPECT_EQ(r.Shape("hs"), std::vector<size_t>{});
  EXPECT_EQ(r.Dimensions("hs"), std::vector<std::string>{});
  EXPECT_EQ(r.VariableNames(), (std::vector<std::string>{"time", "x", "y", "depth", "label",
                                                          "valid", "eta", "hs"}));

  EXPECT_EQ(r.ReadDouble("x"), x);
  EXPECT_EQ(r.ReadDouble("y"), y);
  const auto time = r.ReadDouble("time");
  ASSERT_EQ(time.size(), nt);
  for (size_t t = 0; t < nt; ++t) EXPECT_EQ(time[t], 0.08 * static_cast<double>(t));
  const auto f2 = r.ReadFloat("depth");
  ASSERT_EQ(f2.size(), f.size());
  for (size_t i = 0; i < f.size(); ++i) {
    if (std::isnan(f[i])) {
      EXPECT_TRUE(std::isnan(f2[i]));
    } else {
      EXPECT_EQ(f2[i], f[i]) << i;
    }
  }
  EXPECT_EQ(r.ReadInt("label"), mask);
  const auto v2 = r.ReadDouble("valid");  // any numeric type reads as double
  ASSERT_EQ(v2.size(), valid.size());
  for (size_t i = 0; i < valid.size(); ++i) EXPECT_EQ(v2[i], valid[i]);
  EXPECT_EQ(r.ReadDouble("hs"), std::vector<double>{1.75});

  const auto eta = r.ReadFloat("eta");
  ASSERT_EQ(eta.size(), nt * ny * nx);
  for (size_t t = 0; t < nt; ++t) {
    for (size_t i = 0; i < ny * nx; ++i) {
      EXPECT_EQ(eta[t * ny * nx + i], static_cast<float>(100 * t + i) * 0.01f);
    }
  }
  const auto step1 = r.ReadSlabFloat("eta", {1, 0, 0}, {1, ny, nx});
  EXPECT_EQ(step1, std::vector<float>(eta.begin() + ny * nx, eta.begin() + 2 * ny * nx));
  const auto column = r.ReadSlabDouble("eta", {0, 2, 3}, {nt, 1, 1});
  ASSERT_EQ(column.size(), nt);
  EXPECT_EQ(column[2], static_cast<double>(eta[2 * ny * nx + 2 * nx + 3]));

  EXPECT_EQ(r.AttributeString("", "Conventions"), "CF-1.8");
  EXPECT_EQ(r.AttributeString("", "title"), "WHVS test");
  EXPECT_EQ(r.AttributeString("eta", "units"), "m");
  EXPECT_EQ(r.AttributeString("eta", "long_name"), "sea surface elevation");
  EXPECT_EQ(r.AttributeString("eta", "comment"), "attribute set after EndDefine");
  EXPECT_EQ(r.AttributeDouble("", "fps"), 12.5);
  EXPECT_EQ(r.AttributeDoubles("eta", "valid_range"), (std::vector<double>{-10.0, 10.0}));
  EXPECT_TRUE(std::isnan(r.AttributeDouble("eta", "_FillValue")));
  EXPECT_EQ(r.AttributeDouble("label", "_FillValue"), -999.0);
  EXPECT_EQ(r.AttributeDouble("depth", "_FillValue"), static_cast<double>(1e30f));
  EXPECT_TRUE(r.HasAttribute("", "Conventions"));
  EXPECT_TRUE(r.HasAttribute("x", "axis"));
  EXPECT_FALSE(r.HasAttribute("x", "long_name"));
  EXPECT_FALSE(r.HasAttribute("nope", "units"));

  // Errors name the file and what was asked for.
  std::string msg = ErrorOf([&] { r.ReadDouble("nope"); });
  EXPECT_NE(msg.find(file.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("'nope'"), std::string::npos) << msg;
  msg = ErrorOf([&] { r.AttributeString("eta", "missing"); });
  EXPECT_NE(msg.find(file.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("'missing'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'eta'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("Attribute not found"), std::string::npos) << msg;
  msg = ErrorOf([&] { r.AttributeDouble("eta", "units"); });
  EXPECT_NE(msg.find("numeric"), std::string::npos) << msg;
  msg = ErrorOf([&] { r.AttributeString("", "fps"); });
  EXPECT_NE(msg.find("text"), std::string::npos) << msg;
  msg = ErrorOf([&] { r.AttributeDouble("eta", "valid_range"); });
  EXPECT_NE(msg.find("one value"), std::string::npos) << msg;
}

TEST(Netcdf, WholeWriteOfUnlimitedVariableInfersRecords) {
  const fs::path file = TestDir() / "t.nc";
  {
    NetcdfWriter w(file);
    w.AddDimension("time", 0);
    w.AddDimension("x", 2);
    w.AddVariable("v", NcType::kDouble, {"time", "x"});
    w.EndDefine();
    w.Write("v", std::vector<double>{1, 2, 3, 4, 5, 6});
    const std::string msg = [&] {
      try {
        w.Write("v", std::vector<double>{1, 2, 3});
      } catch (const Error& e) {
        return std::string(e.what());
      }
      return std::string();
    }();
    EXPECT_NE(msg.find("multiple"), std::string::npos) << msg;
    w.Close();
  }
  NetcdfReader r(file);
  EXPECT_EQ(r.Shape("v"), (std::vector<size_t>{3, 2}));
  EXPECT_EQ(r.ReadDouble("v"), (std::vector<double>{1, 2, 3, 4, 5, 6}));
}

TEST(Netcdf, NoFileBeforeCloseAndNoneLeftWithoutClose) {
  const fs::path dir = TestDir();
  const fs::path file = dir / "partial.nc";
  fs::path tmp;
  EXPECT_THROW(
      {
        NetcdfWriter w(file);
        tmp = w.temporary_path();
        w.AddDimension("x", 3);
        w.AddVariable("v", NcType::kFloat, {"x"});
        w.EndDefine();
        EXPECT_TRUE(fs::exists(tmp));
        EXPECT_FALSE(fs::exists(file));
        w.Write("v", std::vector<float>{1, 2});  // wrong size: throws, writer destroyed
      },
      Error);
  EXPECT_FALSE(tmp.empty());
  EXPECT_FALSE(fs::exists(tmp));
  EXPECT_FALSE(fs::exists(file));
  EXPECT_EQ(EntryCount(dir), 0u);
}

TEST(Netcdf, FailedWriteKeepsPreviousFile) {
  const fs::path dir = TestDir();
  const fs::path file = dir / "keep.nc";
  {
    NetcdfWriter w(file);
    w.AddDimension("x", 1);
    w.AddVariable("v", NcType::kInt, {"x"});
    w.EndDefine();
    w.Write("v", std::vector<int>{42});
    w.Close();
  }
  {
    NetcdfWriter w(file);
    w.AddDimension("x", 1);
    // destroyed without Close()
  }
  EXPECT_EQ(EntryCount(dir), 1u);
  NetcdfReader r(file);
  EXPECT_EQ(r.ReadInt("v"), std::vector<int>{42});
}

TEST(Netcdf, WriterErrorsNameFileAndVariable) {
  const fs::path file = TestDir() / "err.nc";
  NetcdfWriter w(file);
  w.AddDimension("y", 2);
  w.AddDimension("x", 3);
  w.AddVariable("eta", NcType::kFloat, {"y", "x"});

  std::string msg = ErrorOf([&] { w.AddVariable("bad", NcType::kFloat, {"z"}); });
  EXPECT_NE(msg.find(file.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("'bad'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'z'"), std::string::npos) << msg;

  msg = ErrorOf([&] { w.AddVariable("eta", NcType::kFloat, {"x"}); });
  EXPECT_NE(msg.find("'eta'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("NetCDF:"), std::string::npos) << msg;  // nc_strerror text

  msg = ErrorOf([&] { w.AddDimension("x", 4); });
  EXPECT_NE(msg.find("'x'"), std::string::npos) << msg;

  msg = ErrorOf([&] { w.SetAttribute("nope", "units", "m"); });
  EXPECT_NE(msg.find("'nope'"), std::string::npos) << msg;

  msg = ErrorOf([&] { w.Write("eta", std::vector<float>(6, 0.f)); });
  EXPECT_NE(msg.find("before EndDefine"), std::string::npos) << msg;

  w.EndDefine();
  msg = ErrorOf([&] { w.AddDimension("t", 0); });
  EXPECT_NE(msg.find("after EndDefine"), std::string::npos) << msg;

  std::vector<float> slab(6, 1.f);
  msg = ErrorOf([&] { w.WriteSlab("eta", {1, 0}, {2, 3}, slab.data()); });  // past y=2
  EXPECT_NE(msg.find(file.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("'eta'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("NetCDF:"), std::string::npos) << msg;

  msg = ErrorOf([&] { w.WriteSlab("eta", {0}, {1}, slab.data()); });
  EXPECT_NE(msg.find("dimensions"), std::string::npos) << msg;

  w.Close();
  msg = ErrorOf([&] { w.Close(); });
  EXPECT_NE(msg.find("twice"), std::string::npos) << msg;
}

TEST(Netcdf, GroupsVariablesAttributesAndVlenRoundTrip) {
  const fs::path file = TestDir() / "groups.nc";
  {
    NetcdfWriter w(file);
    w.AddDimension("count", 0);
    w.AddGroup("meta");
    w.AddGroup("meta/inner");
    w.AddDimension("meta/V3", 3);
    w.AddVariable("meta/K", NcType::kDouble, {"V3", "V3"});
    // A dimension of the root group is visible from the subgroup.
    w.AddVariable("meta/inner/n", NcType::kUInt, {"count"});
    w.AddVariable("frame", NcType::kUInt64, {"count"});
    w.AddVlenBytesVariable("blobs", "count");
    w.SetAttribute("meta/", "info", "made by a test");
    w.SetAttribute("meta/", "fps", 8.0);
    w.SetIntAttribute("meta/", "image_width", 2456);
    w.SetAttribute("meta/K", "units", "px");
    w.EndDefine();
    w.Write("meta/K", std::vector<double>{1, 2, 3, 4, 5, 6, 7, 8, 9});
    w.Write("meta/inner/n", std::vector<int>{4, 5});
    w.Write("frame", std::vector<int>{10, 11});
    w.WriteVlenBytes("blobs", 0, {1, 2, 3});
    w.WriteVlenBytes("blobs", 1, {});
    w.Close();
  }
  NetcdfReader r(file);
  EXPECT_TRUE(r.HasGroup("meta"));
  EXPECT_TRUE(r.HasGroup("meta/inner"));
  EXPECT_FALSE(r.HasGroup("nope"));
  EXPECT_EQ(r.GroupNames(), std::vector<std::string>{"meta"});
  EXPECT_EQ(r.GroupNames("meta"), std::vector<std::string>{"inner"});
  EXPECT_EQ(r.VariableNames("meta"), std::vector<std::string>{"K"});
  EXPECT_EQ(r.VariableNames(), (std::vector<std::string>{"frame", "blobs"}));
  EXPECT_TRUE(r.HasVariable("meta/K"));
  EXPECT_FALSE(r.HasVariable("K"));
  EXPECT_TRUE(r.HasDimension("meta/V3"));
  EXPECT_FALSE(r.HasDimension("V3"));
  EXPECT_EQ(r.DimensionLength("meta/V3"), 3u);
  EXPECT_EQ(r.Shape("meta/K"), (std::vector<size_t>{3, 3}));
  EXPECT_EQ(r.Dimensions("meta/inner/n"), std::vector<std::string>{"count"});
  EXPECT_EQ(r.ReadDouble("meta/K")[5], 6.0);
  EXPECT_EQ(r.ReadInt("meta/inner/n"), (std::vector<int>{4, 5}));
  EXPECT_EQ(r.VariableType("meta/inner/n"), "uint");
  EXPECT_EQ(r.VariableType("frame"), "uint64");
  EXPECT_EQ(r.VariableType("blobs"), "vlen ubyte");
  EXPECT_EQ(r.ReadInt("frame"), (std::vector<int>{10, 11}));
  EXPECT_EQ(r.ReadVlenBytes("blobs", 0), (std::vector<uint8_t>{1, 2, 3}));
  EXPECT_TRUE(r.ReadVlenBytes("blobs", 1).empty());
  EXPECT_EQ(r.AttributeString("meta/", "info"), "made by a test");
  EXPECT_EQ(r.AttributeDouble("meta/", "fps"), 8.0);
  EXPECT_EQ(r.AttributeDouble("meta/", "image_width"), 2456.0);
  EXPECT_EQ(r.AttributeString("meta/K", "units"), "px");
  EXPECT_TRUE(r.HasAttribute("meta/", "fps"));
  EXPECT_FALSE(r.HasAttribute("", "fps"));  // group attributes are not global ones
  EXPECT_FALSE(r.HasAttribute("nope/", "fps"));
  // Errors name the file and the missing group.
  const std::string e = ErrorOf([&] { r.ReadDouble("nope/K"); });
  EXPECT_NE(e.find("groups.nc"), std::string::npos) << e;
  EXPECT_NE(e.find("group 'nope'"), std::string::npos) << e;
  EXPECT_NE(ErrorOf([&] { r.ReadVlenBytes("blobs", 2); }).find("no element 2"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { r.ReadVlenBytes("frame", 0); }).find("expected a vlen"), std::string::npos);
}

TEST(Netcdf, GroupWriterErrorsNameTheGroup) {
  NetcdfWriter w(TestDir() / "bad.nc");
  const std::string e = ErrorOf([&] { w.AddVariable("meta/K", NcType::kDouble, {}); });
  EXPECT_NE(e.find("group 'meta'"), std::string::npos) << e;
  const std::string e2 = ErrorOf([&] { w.AddGroup("a/b"); });
  EXPECT_NE(e2.find("group 'a'"), std::string::npos) << e2;
}

TEST(Netcdf, CopyDefinitionsAndDataReproduceTheFile) {
  const fs::path dir = TestDir();
  const fs::path a = dir / "a.nc", b = dir / "b.nc";
  {
    NetcdfWriter w(a);
    w.AddDimension("time", 0);
    w.AddDimension("x", 3);
    w.AddVariable("time", NcType::kDouble, {"time"});
    w.AddVariable("eta", NcType::kFloat, {"time", "x"}, 4);
    w.AddVariable("scalar", NcType::kInt, {});
    w.SetFillValue("eta", std::numeric_limits<float>::quiet_NaN());
    w.SetAttribute("eta", "units", "m");
    w.SetAttribute("", "Conventions", "CF-1.8");
    w.SetAttribute("", "matrix", std::vector<double>{1, 2, 3});
    w.EndDefine();
    w.Write("time", std::vector<double>{0.0, 0.125});
    w.Write("eta", std::vector<float>{1, 2, 3, 4, std::numeric_limits<float>::quiet_NaN(), 6});
    w.Write("scalar", std::vector<int>{42});
    w.Close();
  }
  {
    NetcdfReader src(a);
    NetcdfWriter w(b);
    w.CopyDefinitions(src);
    w.AddGroup("extra");
    w.EndDefine();
    w.CopyData(src);
    // The unlimited dimension stays unlimited: a third record can be appended.
    const float third[3] = {7, 8, 9};
    w.WriteSlab("eta", {2, 0}, {1, 3}, third);
    const double t2 = 0.25;
    w.WriteSlab("time", {2}, {1}, &t2);
    w.Close();
  }
  NetcdfReader r(b);
  EXPECT_EQ(r.VariableNames(), (std::vector<std::string>{"time", "eta", "scalar"}));
  EXPECT_EQ(r.ReadDouble("time"), (std::vector<double>{0.0, 0.125, 0.25}));
  const auto eta = r.ReadFloat("eta");
  ASSERT_EQ(eta.size(), 9u);
  EXPECT_EQ(eta[3], 4.0f);
  EXPECT_TRUE(std::isnan(eta[4]));
  EXPECT_EQ(eta[8], 9.0f);
  EXPECT_EQ(r.DimensionLength("time"), 3u);
  EXPECT_EQ(r.ReadInt("scalar"), std::vector<int>{42});
  EXPECT_EQ(r.VariableType("eta"), "float");
  EXPECT_EQ(r.AttributeString("eta", "units"), "m");
  EXPECT_TRUE(std::isnan(r.AttributeDouble("eta", "_FillValue")));
  EXPECT_EQ(r.AttributeString("", "Conventions"), "CF-1.8");
  EXPECT_EQ(r.AttributeDoubles("", "matrix"), (std::vector<double>{1, 2, 3}));
  EXPECT_TRUE(r.HasGroup("extra"));
}

TEST(Netcdf, ReadingNonNetcdfFileThrowsWithName) {
  const fs::path dir = TestDir();
  const fs::path file = dir / "not_netcdf.nc";
  std::ofstream(file) << "this is plain text, not HDF5 nor classic netCDF\n";
  std::string msg = ErrorOf([&] { NetcdfReader r(file); });
  EXPECT_NE(msg.find(file.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("not a NetCDF file"), std::string::npos) << msg;

  msg = ErrorOf([&] { NetcdfReader r(dir / "missing.nc"); });
  EXPECT_NE(msg.find("missing.nc"), std::string::npos) << msg;
}

TEST(Netcdf, CreateInMissingDirectoryThrows) {
  const fs::path file = TestDir() / "no" / "such" / "dir.nc";
  const std::string msg = ErrorOf([&] { NetcdfWriter w(file); });
  EXPECT_NE(msg.find(file.string()), std::string::npos) << msg;
}

// ---- Classic-format files cut short ------------------------------------------------------

std::string ReadAll(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void WriteAll(const fs::path& file, const std::string& bytes) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

void Nc(int status) { ASSERT_EQ(status, NC_NOERR) << nc_strerror(status); }

constexpr size_t kRecords = 5, kNy = 6, kNx = 8;

float EtaValue(size_t t, size_t j, size_t i) { return static_cast<float>(100 * t + 10 * j + i) + 0.5f; }

// A classic file (cmode: 0 = CDF-1, NC_64BIT_OFFSET = CDF-2, NC_64BIT_DATA = CDF-5) with a
// record dimension: fixed x(x), y(y) (double), record eta(time, y, x) (float) and
// count(time) (int), kRecords records, a global attribute. Every size is a multiple of 4,
// so the data end exactly at the end of the file.
void WriteClassicFile(const fs::path& file, int cmode) {
  int nc = -1, dt = -1, dy = -1, dx = -1, vx = -1, vy = -1, veta = -1, vcount = -1;
  Nc(nc_create(file.c_str(), NC_CLOBBER | cmode, &nc));
  Nc(nc_def_dim(nc, "time", NC_UNLIMITED, &dt));
  Nc(nc_def_dim(nc, "y", kNy, &dy));
  Nc(nc_def_dim(nc, "x", kNx, &dx));
  Nc(nc_def_var(nc, "x", NC_DOUBLE, 1, &dx, &vx));
  Nc(nc_def_var(nc, "y", NC_DOUBLE, 1, &dy, &vy));
  const int eta_dims[3] = {dt, dy, dx};
  Nc(nc_def_var(nc, "eta", NC_FLOAT, 3, eta_dims, &veta));
  Nc(nc_def_var(nc, "count", NC_INT, 1, &dt, &vcount));
  const char title[] = "classic test";
  Nc(nc_put_att_text(nc, NC_GLOBAL, "title", sizeof(title) - 1, title));
  Nc(nc_put_att_text(nc, veta, "units", 1, "m"));
  Nc(nc_enddef(nc));
  std::vector<double> x(kNx), y(kNy);
  for (size_t i = 0; i < kNx; ++i) x[i] = 0.5 * static_cast<double>(i);
  for (size_t j = 0; j < kNy; ++j) y[j] = -1.0 + 0.25 * static_cast<double>(j);
  Nc(nc_put_var_double(nc, vx, x.data()));
  Nc(nc_put_var_double(nc, vy, y.data()));
  std::vector<float> eta(kRecords * kNy * kNx);
  for (size_t t = 0; t < kRecords; ++t)
    for (size_t j = 0; j < kNy; ++j)
      for (size_t i = 0; i < kNx; ++i) eta[(t * kNy + j) * kNx + i] = EtaValue(t, j, i);
  const size_t start[3] = {0, 0, 0}, count[3] = {kRecords, kNy, kNx};
  Nc(nc_put_vara_float(nc, veta, start, count, eta.data()));
  const int counts[kRecords] = {7, 8, 9, 10, 11};
  Nc(nc_put_vara_int(nc, vcount, start, count, counts));
  Nc(nc_close(nc));
}

void ExpectClassicContents(const fs::path& file) {
  NetcdfReader r(file);
  EXPECT_EQ(r.DimensionLength("time"), kRecords);
  EXPECT_EQ(r.AttributeString("", "title"), "classic test");
  const auto x = r.ReadDouble("x");
  ASSERT_EQ(x.size(), kNx);
  EXPECT_EQ(x[7], 3.5);
  const auto eta = r.ReadFloat("eta");
  ASSERT_EQ(eta.size(), kRecords * kNy * kNx);
  for (size_t t = 0; t < kRecords; ++t)
    for (size_t j = 0; j < kNy; ++j)
      for (size_t i = 0; i < kNx; ++i) ASSERT_EQ(eta[(t * kNy + j) * kNx + i], EtaValue(t, j, i));
  EXPECT_EQ(r.ReadInt("count"), (std::vector<int>{7, 8, 9, 10, 11}));
}

TEST(Netcdf, ClassicFileCutShortIsAnError) {
  const fs::path dir = TestDir();
  const struct {
    int cmode;
    const char* name;
    char version;
  } formats[] = {{0, "cdf1.nc", 1}, {NC_64BIT_OFFSET, "cdf2.nc", 2}, {NC_64BIT_DATA, "cdf5.nc", 5}};
  for (const auto& format : formats) {
    SCOPED_TRACE(format.name);
    const fs::path file = dir / format.name;
    WriteClassicFile(file, format.cmode);
    const std::string full = ReadAll(file);
    ASSERT_EQ(full.substr(0, 4), std::string("CDF") + format.version);
    ASSERT_GT(full.size(), 1000u);
    ExpectClassicContents(file);  // intact: every value as written

    const fs::path cut = dir / (std::string("cut_") + format.name);
    // Cut in the data (last byte, last record, half, in x and in y, the fixed variables): the
    // header needs the whole file.
    const size_t header = full.size() - 8 * (kNx + kNy) - kRecords * (4 * kNy * kNx + 4);
    for (const size_t n : {full.size() - 1, full.size() - 4, full.size() - 200, full.size() / 2, header + 1,
                           header + 8 * kNx + 3}) {
      WriteAll(cut, full.substr(0, n));
      EXPECT_EQ(ErrorOf([&] { NetcdfReader r(cut); }),
                cut.string() + ": truncated NetCDF file (" + std::to_string(n) + " bytes, the header needs " +
                    std::to_string(full.size()) + ")");
    }
    // Cut in the header itself.
    WriteAll(cut, full.substr(0, 10));
    EXPECT_EQ(ErrorOf([&] { NetcdfReader r(cut); }),
              cut.string() + ": truncated NetCDF file (10 bytes, the header is cut off in " +
                  (format.version == 5 ? "numrecs" : "dimension list") + " at byte 10)");  // 64-bit numrecs in CDF-5
    WriteAll(cut, full.substr(0, header - 1));
    EXPECT_EQ(ErrorOf([&] { NetcdfReader r(cut); }),
              cut.string() + ": truncated NetCDF file (" + std::to_string(header - 1) +
                  " bytes, the header is cut off in a variable's begin at byte " + std::to_string(header - 1) + ")");
    WriteAll(cut, full.substr(0, 60));
    EXPECT_EQ(ErrorOf([&] { NetcdfReader r(cut); }).rfind(cut.string() + ": truncated NetCDF file (60 bytes, the header is cut off in ", 0), 0u);
    // Shorter than the magic number: netCDF's own error, still naming the file.
    WriteAll(cut, full.substr(0, 3));
    EXPECT_EQ(ErrorOf([&] { NetcdfReader r(cut); }).rfind(cut.string() + ": not a NetCDF file / cannot open (", 0), 0u);
    // Extra bytes after the data are harmless; the intact file reads unchanged.
    WriteAll(cut, full + std::string(16, '\0'));
    ExpectClassicContents(cut);
    ExpectClassicContents(file);
  }
}

// A file with byte record variables of 3 bytes per record: one record variable is stored
// unpadded (recsize 3), two are padded to 4 bytes each (recsize 8), and the padding after
// the last value is not needed to read the file.
TEST(Netcdf, ClassicRecordPaddingRules) {
  const fs::path dir = TestDir();
  for (const int nrecvars : {1, 2}) {
    SCOPED_TRACE(nrecvars);
    const fs::path file = dir / ("bytes" + std::to_string(nrecvars) + ".nc");
    int nc = -1, dt = -1, dx = -1, v[2] = {-1, -1};
    Nc(nc_create(file.c_str(), NC_CLOBBER, &nc));
    Nc(nc_def_dim(nc, "time", NC_UNLIMITED, &dt));
    Nc(nc_def_dim(nc, "x", 3, &dx));
    const int dims[2] = {dt, dx};
    for (int k = 0; k < nrecvars; ++k) Nc(nc_def_var(nc, k == 0 ? "a" : "b", NC_BYTE, 2, dims, &v[k]));
    Nc(nc_enddef(nc));
    signed char values[15];
    for (int i = 0; i < 15; ++i) values[i] = static_cast<signed char>(i + 1);
    const size_t start[2] = {0, 0}, count[2] = {5, 3};
    for (int k = 0; k < nrecvars; ++k) Nc(nc_put_vara_schar(nc, v[k], start, count, values));
    Nc(nc_close(nc));

    const std::string full = ReadAll(file);
    // The header of this file: 96 bytes with one variable, 136 with two (CDF-1).
    const size_t header = nrecvars == 1 ? 96 : 136;
    const size_t recsize = nrecvars == 1 ? 3 : 8;
    ASSERT_EQ(full.size(), header + 5 * recsize);
    // The last value of the last record variable ends 4 * recsize + (its offset) + 3 bytes in.
    const size_t data_end = header + 4 * recsize + (nrecvars == 1 ? 0 : 4) + 3;
    const fs::path cut = dir / "cut.nc";
    WriteAll(cut, full.substr(0, data_end));
    {
      NetcdfReader r(cut);
      const auto a = r.ReadInt(nrecvars == 1 ? "a" : "b");
      ASSERT_EQ(a.size(), 15u);
      for (int i = 0; i < 15; ++i) EXPECT_EQ(a[i], i + 1);
    }
    WriteAll(cut, full.substr(0, data_end - 1));
    EXPECT_EQ(ErrorOf([&] { NetcdfReader r(cut); }),
              cut.string() + ": truncated NetCDF file (" + std::to_string(data_end - 1) + " bytes, the header needs " +
                  std::to_string(data_end) + ")");
  }
}

TEST(Netcdf, Netcdf4FileCutShortIsAnErrorNamingTheFile) {
  const fs::path dir = TestDir();
  const fs::path file = dir / "eta4.nc";
  {
    NetcdfWriter w(file);
    w.AddDimension("x", 1000);
    w.AddVariable("eta", NcType::kFloat, {"x"}, /*deflate=*/0);
    w.EndDefine();
    std::vector<float> v(1000);
    for (size_t i = 0; i < v.size(); ++i) v[i] = static_cast<float>(i);
    w.Write("eta", v);
    w.Close();
  }
  const std::string full = ReadAll(file);
  const fs::path cut = dir / "cut4.nc";
  for (const size_t n : {full.size() - 1, full.size() / 2, size_t{100}, size_t{40}}) {
    WriteAll(cut, full.substr(0, n));
    EXPECT_EQ(ErrorOf([&] { NetcdfReader r(cut); }),
              cut.string() + ": truncated NetCDF file (" + std::to_string(n) + " bytes, the header needs " +
                  std::to_string(full.size()) + ")");
  }
  // Inside the superblock, and cut before the HDF5 signature is complete.
  WriteAll(cut, full.substr(0, 20));
  EXPECT_EQ(ErrorOf([&] { NetcdfReader r(cut); }).rfind(cut.string() + ": truncated NetCDF file (20 bytes, the header is cut off in ", 0), 0u);
  WriteAll(cut, full.substr(0, 6));
  EXPECT_EQ(ErrorOf([&] { NetcdfReader r(cut); }).rfind(cut.string() + ": not a NetCDF file / cannot open (", 0), 0u);
  NetcdfReader r(file);
  EXPECT_EQ(r.ReadFloat("eta")[999], 999.0f);
}

}  // namespace
}  // namespace whvs
