#include "whvs/pipeline/wass_compat.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "whvs/core/error.h"
#include "whvs/core/test_support.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"

namespace whvs {
namespace {
namespace fs = std::filesystem;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr int kW = 640, kH = 480;
constexpr double kBaseline = 2.03;

// A rig with cam0 10 m above the sea, looking along +X pitched 45 degrees down; cam1 2.03 m to
// cam0's right (x_cam1 = x_cam0 - (2.03, 0, 0)).
StereoRig TestRig() {
  StereoRig rig;
  for (Camera* c : {&rig.cam0, &rig.cam1}) {
    c->width = kW, c->height = kH;
    c->K << 1000, 0, 320, 0, 1000, 240, 0, 0, 1;
  }
  rig.cam1.K(0, 0) = rig.cam1.K(1, 1) = 1010;
  rig.cam1_from_cam0.t = Eigen::Vector3d(-kBaseline, 0, 0);
  return rig;
}

Rigid3 SeaFromCam0() {
  const double c = std::cos(M_PI / 4), s = std::sin(M_PI / 4);
  Rigid3 r;
  r.R.col(0) = Eigen::Vector3d(0, -1, 0);   // image right = -Y (Y is to the left)
  r.R.col(1) = Eigen::Vector3d(-s, 0, -c);  // image down
  r.R.col(2) = Eigen::Vector3d(c, 0, -s);   // optical axis
  r.t = Eigen::Vector3d(0, 0, 10);
  return r;
}

// eta[t, i, j] = t + 0.1 i + 0.01 j metres (a different value in every cell and step),
// NaN at (1, 1, 2); 2 steps, ny = 2, nx = 3 (so that y and x cannot be confused).
const std::vector<double> kX{5.0, 5.5, 6.0}, kY{-1.0, -0.5}, kT{0.0, 0.125};
float Eta(size_t t, size_t i, size_t j) { return (t == 1 && i == 1 && j == 2) ? kNaN : float(t + 0.1 * i + 0.01 * j); }

void WriteCfEta(const fs::path& file, const std::string& length_unit = "m") {
  NetcdfWriter w(file);
  w.AddDimension("time", 0);
  w.AddDimension("y", kY.size());
  w.AddDimension("x", kX.size());
  w.AddVariable("time", NcType::kDouble, {"time"});
  w.SetAttribute("time", "units", "s");
  w.AddVariable("x", NcType::kDouble, {"x"});
  w.SetAttribute("x", "units", "m");
  w.AddVariable("y", NcType::kDouble, {"y"});
  w.SetAttribute("y", "units", "m");
  w.AddVariable("eta", NcType::kFloat, {"time", "y", "x"});
  w.SetFillValue("eta", kNaN);
  w.SetAttribute("eta", "units", "m");
  w.SetAttribute("", "Conventions", "CF-1.8");
  w.SetAttribute("", "baseline", kBaseline);
  w.SetAttribute("", "length_unit", length_unit);
  const Rigid3 s = SeaFromCam0();
  std::vector<double> v;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) v.push_back(s.R(r, c));
    v.push_back(s.t(r));
  }
  w.SetAttribute("", "sea_from_cam0_of_mean_plane", v);
  w.EndDefine();
  w.Write("time", kT);
  w.Write("x", kX);
  w.Write("y", kY);
  std::vector<float> eta;
  for (size_t t = 0; t < kT.size(); ++t)
    for (size_t i = 0; i < kY.size(); ++i)
      for (size_t j = 0; j < kX.size(); ++j) eta.push_back(Eta(t, i, j));
  w.Write("eta", eta);
  w.Close();
}

// Independent projection: sea point -> pixel of a pinhole camera.
Eigen::Vector2d Pixel(const Camera& cam, const Rigid3& cam_from_sea, const Eigen::Vector3d& p) {
  const Eigen::Vector3d c = cam_from_sea * p;
  return {cam.K(0, 0) * c.x() / c.z() + cam.K(0, 2), cam.K(1, 1) * c.y() / c.z() + cam.K(1, 2)};
}

Eigen::Vector2d ApplyPlane(const std::vector<double>& P, const Eigen::Vector3d& p) {
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = P[size_t(4 * r + c)];
  const Eigen::Vector4d q = M * Eigen::Vector4d(p.x(), p.y(), p.z(), 1);
  return {q(0) / q(2), q(1) / q(2)};
}

TEST(WassCompat, LayoutUnitsAxesAndMetaGroup) {
  const fs::path dir = whvs::testing::TestDir();
  const fs::path file = dir / "eta.nc";
  WriteCfEta(file);
  // Two cam0 images: a smooth pattern (JPEG-friendly), the second one brighter.
  std::vector<fs::path> images;
  for (int k = 0; k < 2; ++k) {
    cv::Mat img(kH, kW, CV_8U);
    for (int v = 0; v < kH; ++v)
      for (int u = 0; u < kW; ++u) img.at<uint8_t>(v, u) = uint8_t(40 + 60 * k + (u + v) / 10);
    images.push_back(dir / ("cam0_" + std::to_string(k) + ".png"));
    WriteImage(images.back(), img);
  }
  WassLayoutMeta meta;
  meta.rig = TestRig();
  meta.fps = 8;
  meta.cam0_images = images;
  meta.frame_numbers = {7, 8};
  meta.timestring = "test";
  AddWassLayout(file, meta);

  NetcdfReader r(file);
  // Our CF layout is unchanged.
  EXPECT_EQ(r.Dimensions("eta"), (std::vector<std::string>{"time", "y", "x"}));
  EXPECT_EQ(r.ReadDouble("x"), kX);
  EXPECT_EQ(r.ReadDouble("time"), kT);
  EXPECT_EQ(r.AttributeString("eta", "units"), "m");
  EXPECT_EQ(r.AttributeString("", "Conventions"), "CF-1.8");
  // WASS dimensions: X along the rows (ny), Y along the columns (nx).
  EXPECT_EQ(r.DimensionLength("X"), kY.size());
  EXPECT_EQ(r.DimensionLength("Y"), kX.size());
  EXPECT_EQ(r.DimensionLength("count"), kT.size());
  EXPECT_EQ(r.Dimensions("Z"), (std::vector<std::string>{"count", "X", "Y"}));
  EXPECT_EQ(r.VariableType("Z"), "float");
  EXPECT_EQ(r.VariableType("X_grid"), "double");
  EXPECT_EQ(r.VariableType("count"), "uint");
  EXPECT_EQ(r.VariableType("workdir"), "uint64");
  EXPECT_EQ(r.VariableType("cam0images"), "vlen ubyte");
  EXPECT_EQ(r.AttributeString("Z", "units"), "millimeter");
  EXPECT_EQ(r.AttributeString("X_grid", "units"), "millimeter");
  EXPECT_EQ(r.AttributeString("scale", "units"), "meter");
  EXPECT_EQ(r.Shape("scale"), std::vector<size_t>{});
  EXPECT_DOUBLE_EQ(r.ReadDouble("scale")[0], kBaseline);
  EXPECT_EQ(r.ReadInt("count"), (std::vector<int>{0, 1}));
  EXPECT_EQ(r.ReadInt("workdir"), (std::vector<int>{7, 8}));

  // Z = 1000 eta in the same cell order; X_grid/Y_grid in mm.
  const auto Z = r.ReadFloat("Z"), eta = r.ReadFloat("eta");
  const auto XG = r.ReadDouble("X_grid"), YG = r.ReadDouble("Y_grid"), KX = r.ReadDouble("Kx"), KY = r.ReadDouble("Ky");
  const auto mask = r.ReadFloat("maskZ");
  ASSERT_EQ(Z.size(), 12u);
  for (size_t t = 0; t < 2; ++t)
    for (size_t i = 0; i < 2; ++i)
      for (size_t j = 0; j < 3; ++j) {
        const size_t k = (t * 2 + i) * 3 + j;
        if (std::isnan(Eta(t, i, j))) {
          EXPECT_TRUE(std::isnan(Z[k]));
        } else {
          EXPECT_NEAR(Z[k], 1000.0 * Eta(t, i, j), 1e-3) << t << " " << i << " " << j;  // float: 1e-4 mm at 1.1 m
          EXPECT_EQ(eta[k], Eta(t, i, j));
        }
        if (t == 0) {
          EXPECT_DOUBLE_EQ(XG[i * 3 + j], 1000.0 * kX[j]);
          EXPECT_DOUBLE_EQ(YG[i * 3 + j], 1000.0 * kY[i]);
          // numpy: kx = [i / Nx * 2 pi / dx for i in range(-Nx // 2, ...)], dx = 0.5 m.
          EXPECT_NEAR(KX[i * 3 + j], (double(j) - 1.0) / 3.0 * 2 * M_PI / 0.5, 1e-12);
          EXPECT_NEAR(KY[i * 3 + j], (double(i) - 1.0) / 2.0 * 2 * M_PI / 0.5, 1e-12);
          EXPECT_EQ(mask[i * 3 + j], 1.0f);  // step 0 has every cell
        }
      }

  // meta group: intrinsics, and P0plane/P1plane project grid points where the pinhole
  // cameras see them (normalized 2u/W - 1, 2v/H - 1).
  EXPECT_TRUE(r.HasGroup("meta"));
  EXPECT_EQ(r.ReadDouble("meta/intr0"), (std::vector<double>{1000, 0, 320, 0, 1000, 240, 0, 0, 1}));
  EXPECT_EQ(r.ReadDouble("meta/intr1")[0], 1010);
  EXPECT_EQ(r.Shape("meta/dist0"), std::vector<size_t>{5});
  const StereoRig rig = TestRig();
  const Rigid3 cam0_from_sea = SeaFromCam0().Inverse();
  const Rigid3 cam1_from_sea = rig.cam1_from_cam0 * cam0_from_sea;
  const auto P0 = r.ReadDouble("meta/P0plane"), P1 = r.ReadDouble("meta/P1plane");
  for (const Eigen::Vector3d p : {Eigen::Vector3d(10, 0, 0), Eigen::Vector3d(12, 3, 0.5), Eigen::Vector3d(8, -2, -0.4)}) {
    const Eigen::Vector2d px0 = Pixel(rig.cam0, cam0_from_sea, p), px1 = Pixel(rig.cam1, cam1_from_sea, p);
    const Eigen::Vector2d n0 = ApplyPlane(P0, p), n1 = ApplyPlane(P1, p);
    EXPECT_NEAR(n0.x(), 2 * px0.x() / kW - 1, 1e-9);
    EXPECT_NEAR(n0.y(), 2 * px0.y() / kH - 1, 1e-9);
    EXPECT_NEAR(n1.x(), 2 * px1.x() / kW - 1, 1e-9);
    EXPECT_NEAR(n1.y(), 2 * px1.y() / kH - 1, 1e-9);
  }
  // The sea point straight ahead on the optical axis (10 m ahead, 45 deg) is the image centre.
  EXPECT_NEAR(ApplyPlane(P0, {10, 0, 0}).norm(), 0.0, 1e-9);
  // Camera centres in the grid frame (last columns): cam0 at (0, 0, 10); cam1 2.03 m to its right (-Y).
  const auto C0 = r.ReadDouble("meta/Cam0toGrid"), C1 = r.ReadDouble("meta/Cam1toGrid");
  EXPECT_NEAR(C0[3], 0, 1e-12);
  EXPECT_NEAR(C0[7], 0, 1e-12);
  EXPECT_NEAR(C0[11], 10, 1e-12);
  EXPECT_NEAR(C0[15], 1, 1e-12);
  EXPECT_NEAR(C1[3], 0, 1e-12);
  EXPECT_NEAR(C1[7], -kBaseline, 1e-12);
  EXPECT_NEAR(C1[11], 10, 1e-12);
  // Attributes of meta.
  EXPECT_DOUBLE_EQ(r.AttributeDouble("meta/", "baseline"), kBaseline);
  EXPECT_DOUBLE_EQ(r.AttributeDouble("meta/", "fps"), 8);
  EXPECT_EQ(r.AttributeDouble("meta/", "image_width"), kW);
  EXPECT_EQ(r.AttributeDouble("meta/", "image_height"), kH);
  EXPECT_EQ(r.AttributeString("meta/", "timestring"), "test");
  EXPECT_NEAR(r.AttributeDouble("meta/", "zmin"), 0.0, 1e-6);
  EXPECT_NEAR(r.AttributeDouble("meta/", "zmax"), 1.11, 1e-6);  // t = 1, i = 1, j = 1 (j = 2 is NaN)
  // zmean: the mean of the per-step means (WASS), NaN cells left out.
  const double mean0 = (0.0 + 0.01 + 0.02 + 0.1 + 0.11 + 0.12) / 6, mean1 = (1.0 + 1.01 + 1.02 + 1.1 + 1.11) / 5;
  EXPECT_NEAR(r.AttributeDouble("meta/", "zmean"), (mean0 + mean1) / 2, 1e-6);
  // cam0images: JPEGs of the (here distortion-free) images; q90 JPEG of a smooth ramp is
  // within a few grey levels.
  for (int k = 0; k < 2; ++k) {
    const std::vector<uint8_t> jpeg = r.ReadVlenBytes("cam0images", size_t(k));
    const cv::Mat decoded = cv::imdecode(jpeg, cv::IMREAD_GRAYSCALE);
    ASSERT_EQ(decoded.cols, kW);
    ASSERT_EQ(decoded.rows, kH);
    cv::Mat diff;
    cv::absdiff(decoded, ReadGrayImage(images[size_t(k)]), diff);
    EXPECT_LT(cv::mean(diff)[0], 2.0) << k;
  }
}

TEST(WassCompat, BaselineUnitsSaySoAndScaleIsOne) {
  const fs::path file = whvs::testing::TestDir() / "eta.nc";
  WriteCfEta(file, "baseline");
  WassLayoutMeta meta;
  meta.rig = TestRig();
  AddWassLayout(file, meta);
  NetcdfReader r(file);
  EXPECT_EQ(r.AttributeString("Z", "units"), "1e-3 baseline");
  EXPECT_EQ(r.AttributeString("Z", "length_unit"), "baseline");
  EXPECT_EQ(r.AttributeString("meta/", "length_unit"), "baseline");
  EXPECT_DOUBLE_EQ(r.ReadDouble("scale")[0], 1.0);
  EXPECT_DOUBLE_EQ(r.AttributeDouble("meta/", "fps"), 8.0);  // from the time step (0.125 s)
  EXPECT_FALSE(r.HasVariable("cam0images"));
  EXPECT_EQ(r.ReadInt("workdir"), (std::vector<int>{0, 1}));
}

TEST(WassCompat, ErrorsNameTheFileAndLeaveItIntact) {
  const fs::path dir = whvs::testing::TestDir();
  const fs::path file = dir / "eta.nc";
  WriteCfEta(file);
  WassLayoutMeta meta;
  meta.rig = TestRig();
  meta.cam0_images = {dir / "only_one.png"};
  whvs::testing::ExpectError([&] { AddWassLayout(file, meta); }, {"eta.nc", "1 cam0 images for 2 time steps"});
  meta.cam0_images = {dir / "missing0.png", dir / "missing1.png"};
  whvs::testing::ExpectError([&] { AddWassLayout(file, meta); }, {"missing0.png"});
  // The failed rewrite left the original file and no temporary behind.
  EXPECT_FALSE(NetcdfReader(file).HasVariable("Z"));
  size_t entries = 0;
  for (const auto& e : fs::directory_iterator(dir)) (void)e, ++entries;
  EXPECT_EQ(entries, 1u);
  meta.cam0_images.clear();
  AddWassLayout(file, meta);
  whvs::testing::ExpectError([&] { AddWassLayout(file, meta); }, {"eta.nc", "already has a WASS layout"});
  // Not an eta.nc of ours.
  const fs::path other = dir / "other.nc";
  {
    NetcdfWriter w(other);
    w.AddDimension("x", 2);
    w.AddVariable("x", NcType::kDouble, {"x"});
    w.EndDefine();
    w.Write("x", std::vector<double>{0, 1});
    w.Close();
  }
  whvs::testing::ExpectError([&] { AddWassLayout(other, meta); }, {"other.nc", "no variable 'y'"});
}

}  // namespace
}  // namespace whvs
