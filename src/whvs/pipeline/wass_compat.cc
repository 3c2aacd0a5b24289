#include "whvs/pipeline/wass_compat.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "whvs/core/error.h"
#include "whvs/core/version.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"

namespace whvs {
namespace {

using Mat4 = Eigen::Matrix4d;

Mat4 Homogeneous(const Rigid3& r) {
  Mat4 m = Mat4::Identity();
  m.topLeftCorner<3, 3>() = r.R;
  m.topRightCorner<3, 1>() = r.t;
  return m;
}

// WASS's toNorm: pixel (u, v) -> (2u/W - 1, 2v/H - 1).
Mat4 ToNorm(int width, int height) {
  Mat4 m = Mat4::Identity();
  m(0, 0) = 2.0 / width;
  m(0, 2) = -1;
  m(1, 1) = 2.0 / height;
  m(1, 2) = -1;
  return m;
}

Mat4 Intrinsics4(const Eigen::Matrix3d& K) {
  Mat4 m = Mat4::Identity();
  m.topLeftCorner<3, 3>() = K;
  return m;
}

template <typename M>
std::vector<double> RowMajor(const M& m) {
  std::vector<double> v;
  for (int r = 0; r < m.rows(); ++r)
    for (int c = 0; c < m.cols(); ++c) v.push_back(m(r, c));
  return v;
}

// cam0's raw image, lens distortion removed with the same camera matrix (WASS's
// "undistorted" image, the one P0plane projects into), JPEG-encoded.
std::vector<uint8_t> UndistortedJpeg(const std::filesystem::path& file, const Camera& cam, int quality) {
  const cv::Mat raw = ReadGrayImage(file);
  WHVS_CHECK(raw.cols == cam.width && raw.rows == cam.height, file.string(), ": image is ", raw.cols, "x", raw.rows,
             ", the calibration says ", cam.width, "x", cam.height);
  cv::Mat K(3, 3, CV_64F), dist(1, 5, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K.at<double>(r, c) = cam.K(r, c);
  for (int i = 0; i < 5; ++i) dist.at<double>(0, i) = cam.dist(i);
  cv::Mat undistorted;
  cv::undistort(raw, undistorted, K, dist, K);
  std::vector<uint8_t> jpeg;
  WHVS_CHECK(cv::imencode(".jpg", undistorted, jpeg, {cv::IMWRITE_JPEG_QUALITY, quality}), file.string(),
             ": JPEG encoding failed");
  return jpeg;
}

}  // namespace

void WassLayoutMeta::Check() const {
  rig.Check("WASS layout: stereo rig");
  WHVS_CHECK(std::isfinite(fps) && fps >= 0, "WASS layout: fps must be >= 0, got ", fps);
  WHVS_CHECK(jpeg_quality >= 1 && jpeg_quality <= 100, "WASS layout: jpeg_quality must be in 1..100, got ",
             jpeg_quality);
}

WassLayoutMeta WassLayoutMetaFor(const StereoRig& rig, const StereoSequence& seq, double fps) {
  WassLayoutMeta meta;
  meta.rig = rig;
  meta.fps = fps;
  for (const StereoFrame& fr : seq.frames) {
    meta.cam0_images.push_back(fr.cam0);
    meta.frame_numbers.push_back(fr.frame_number >= 0 ? fr.frame_number : fr.source_index);
  }
  std::filesystem::path root = seq.root;
  if (root.filename().empty()) root = root.parent_path();  // "runs/a1/" -> "a1"
  meta.timestring = root.filename().string();
  return meta;
}

void AddWassLayout(const std::filesystem::path& eta_nc, const WassLayoutMeta& meta) {
  meta.Check();
  const std::string f = eta_nc.string();
  NetcdfReader src(eta_nc);
  for (const char* v : {"x", "y", "time", "eta"})
    WHVS_CHECK(src.HasVariable(v), f, ": no variable '", v, "' (not an eta.nc of whvs reconstruct)");
  for (const char* v : {"Z", "X_grid", "scale"})
    WHVS_CHECK(!src.HasVariable(v), f, ": already has a WASS layout (variable '", v, "')");
  WHVS_CHECK(!src.HasGroup("meta"), f, ": already has a WASS layout (group 'meta')");
  WHVS_CHECK(src.Dimensions("eta") == (std::vector<std::string>{"time", "y", "x"}), f,
             ": variable 'eta' must be over (time, y, x)");
  const std::vector<double> xs = src.ReadDouble("x"), ys = src.ReadDouble("y"), times = src.ReadDouble("time");
  const size_t nx = xs.size(), ny = ys.size(), nt = times.size();
  WHVS_CHECK(nx >= 2 && ny >= 2, f, ": the WASS layout needs at least 2 x 2 grid cells, got ", nx, " x ", ny);
  const double dx = xs[1] - xs[0], dy = ys[1] - ys[0];
  WHVS_CHECK(dx > 0 && std::fabs(dx - dy) <= 1e-6 * dx, f, ": variables 'x'/'y': WASS needs square cells ",
             "increasing along x and y, got dx = ", dx, ", dy = ", dy);
  const double baseline = src.AttributeDouble("", "baseline");
  const std::string unit = src.AttributeString("", "length_unit");
  WHVS_CHECK(unit == "m" || unit == "baseline", f, ": global attribute 'length_unit' must be \"m\" or \"baseline\", got \"",
             unit, "\"");
  const std::vector<double> s = src.AttributeDoubles("", "sea_from_cam0_of_mean_plane");
  WHVS_CHECK(s.size() == 12, f, ": global attribute 'sea_from_cam0_of_mean_plane' must hold 12 values (3x4), has ",
             s.size());
  Rigid3 sea_from_cam0;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) sea_from_cam0.R(r, c) = s[size_t(4 * r + c)];
    sea_from_cam0.t(r) = s[size_t(4 * r + 3)];
  }
  WHVS_CHECK((sea_from_cam0.R.transpose() * sea_from_cam0.R - Eigen::Matrix3d::Identity()).norm() < 1e-6, f,
             ": global attribute 'sea_from_cam0_of_mean_plane' is not a rigid transform");
  WHVS_CHECK(meta.cam0_images.empty() || meta.cam0_images.size() == nt, f, ": ", meta.cam0_images.size(),
             " cam0 images for ", nt, " time steps");
  WHVS_CHECK(meta.frame_numbers.empty() || meta.frame_numbers.size() == nt, f, ": ", meta.frame_numbers.size(),
             " frame numbers for ", nt, " time steps");
  double fps = meta.fps;
  if (fps <= 0 && nt >= 2 && times[1] > times[0]) fps = 1.0 / (times[1] - times[0]);

  // Geometry: grid (= sea frame) -> cameras.
  const Rigid3 cam0_from_sea = sea_from_cam0.Inverse();
  const Rigid3 cam1_from_sea = meta.rig.cam1_from_cam0 * cam0_from_sea;
  const int W = meta.rig.cam0.width, H = meta.rig.cam0.height;
  const Mat4 P0 = ToNorm(W, H) * Intrinsics4(meta.rig.cam0.K) * Homogeneous(cam0_from_sea);
  const Mat4 P1 = ToNorm(meta.rig.cam1.width, meta.rig.cam1.height) * Intrinsics4(meta.rig.cam1.K) *
                  Homogeneous(cam1_from_sea);

  // Grids (X, Y) = (ny, nx), as wassgridsurface's numpy meshgrid.
  std::vector<double> xg(ny * nx), yg(ny * nx), kx(ny * nx), ky(ny * nx);
  for (size_t i = 0; i < ny; ++i) {
    for (size_t j = 0; j < nx; ++j) {
      xg[i * nx + j] = 1000.0 * xs[j];
      yg[i * nx + j] = 1000.0 * ys[i];
      kx[i * nx + j] = (double(j) - double(nx / 2)) / double(nx) * (2 * M_PI / dx);
      ky[i * nx + j] = (double(i) - double(ny / 2)) / double(ny) * (2 * M_PI / dy);
    }
  }

  NetcdfWriter w(eta_nc);  // writes eta.nc.tmp.<pid>, renamed over eta.nc by Close()
  w.CopyDefinitions(src);
  const std::string zunit = unit == "m" ? "millimeter" : "1e-3 baseline";
  w.AddDimension("X", ny);
  w.AddDimension("Y", nx);
  w.AddDimension("count", 0);
  w.AddVariable("scale", NcType::kDouble, {});
  w.SetAttribute("scale", "long_name", "scale");
  w.SetAttribute("scale", "units", "meter");
  w.SetAttribute("scale", "comment", unit == "m" ? "WASS layout: stereo baseline in metres"
                                                 : "WASS layout: lengths are in baseline units (baseline unknown), scale 1");
  w.AddVariable("count", NcType::kUInt, {"count"});
  w.SetAttribute("count", "units", "steps");
  w.SetAttribute("count", "long_name", "count");
  w.SetAttribute("count", "field", "time, scalar, series");
  w.AddVariable("workdir", NcType::kUInt64, {"count"});
  w.SetAttribute("workdir", "units", "workdir");
  w.SetAttribute("workdir", "long_name", "WASS-like workdir number (ie. frame index)");
  w.SetAttribute("workdir", "field", "time, scalar, series");
  const auto grid_var = [&](const std::string& name, const std::string& units, const std::string& long_name) {
    w.AddVariable(name, NcType::kDouble, {"X", "Y"});
    w.SetAttribute(name, "units", units);
    w.SetAttribute(name, "long_name", long_name);
    w.SetAttribute(name, "field", name + ", scalar, series");
  };
  grid_var("X_grid", zunit, "X axis grid");
  grid_var("Y_grid", zunit, "Y axis grid");
  grid_var("Kx", "wavenumbers", "Horizontal wavenumbers");
  grid_var("Ky", "wavenumbers", "Vertical wavenumbers");
  w.SetAttribute("Kx", "comment", "rad per metre (per baseline unit if length_unit is baseline)");
  w.SetAttribute("Ky", "comment", "rad per metre (per baseline unit if length_unit is baseline)");
  w.AddVariable("Z", NcType::kFloat, {"count", "X", "Y"});
  w.SetFillValue("Z", std::numeric_limits<float>::quiet_NaN());
  w.SetAttribute("Z", "units", zunit);
  w.SetAttribute("Z", "long_name", "Z data on time over the XY grid");
  w.SetAttribute("Z", "field", "Z, scalar, series");
  w.SetAttribute("Z", "length_unit", unit);
  w.SetAttribute("Z", "comment", "WASS layout: Z[count, X, Y] = 1000 * eta[time, y, x] (X runs along y)");
  w.AddVariable("maskZ", NcType::kFloat, {"X", "Y"});
  w.SetAttribute("maskZ", "units", "");
  w.SetAttribute("maskZ", "long_name", "Z mask over the XY grid");
  w.SetAttribute("maskZ", "field", "Z, scalar, series");
  w.SetAttribute("maskZ", "comment", "1 where any time step has a value, else 0");
  if (!meta.cam0_images.empty()) {
    w.AddVlenBytesVariable("cam0images", "count");
    w.SetAttribute("cam0images", "long_name", "Camera0 undistorted images in JPEG format");
  }
  w.AddGroup("meta");
  w.AddDimension("meta/V3", 3);
  w.AddDimension("meta/V4", 4);
  w.AddDimension("meta/DistV", 5);
  for (const char* v : {"intr0", "intr1"}) w.AddVariable(std::string("meta/") + v, NcType::kDouble, {"V3", "V3"});
  for (const char* v : {"dist0", "dist1"}) w.AddVariable(std::string("meta/") + v, NcType::kDouble, {"DistV"});
  for (const char* v : {"P0plane", "P1plane", "Cam0toGrid", "Cam1toGrid"})
    w.AddVariable(std::string("meta/") + v, NcType::kDouble, {"V4", "V4"});
  w.SetAttribute("meta/P0plane", "comment",
                 "grid (X, Y, Z, 1) in metres -> homogeneous normalized coordinates (2u/W - 1, 2v/H - 1) of cam0's "
                 "undistorted image");
  w.SetAttribute("meta/P1plane", "comment", "as P0plane, for cam1");
  w.SetAttribute("meta/Cam0toGrid", "comment", "grid_from_cam0 (4x4); last column: cam0 centre in the grid frame");
  w.SetAttribute("meta/Cam1toGrid", "comment", "grid_from_cam1 (4x4); last column: cam1 centre in the grid frame");
  w.SetAttribute("meta/", "info", std::string("Generated with WHVS v.") + WHVS_VERSION + " (WASS-compatible layout)");
  w.SetAttribute("meta/", "generator", "WHVS");
  w.SetAttribute("meta/", "baseline", unit == "m" ? baseline : 1.0);
  w.SetAttribute("meta/", "fps", fps);
  w.SetAttribute("meta/", "timestring", meta.timestring);
  w.SetIntAttribute("meta/", "stereo_image_index", 0);
  w.SetIntAttribute("meta/", "image_width", W);
  w.SetIntAttribute("meta/", "image_height", H);
  w.SetAttribute("meta/", "length_unit", unit);
  w.SetAttribute("meta/", "grid_frame",
                 "WHVS sea frame of the mean plane: Z up, Z = 0 on the mean sea plane, origin below cam0, X along the "
                 "horizontal projection of cam0's optical axis, Y = Z x X (right-handed)");

  // Z statistics in metres, as wassgridsurface: min of minima, max of maxima, mean of means.
  double zmin = std::numeric_limits<double>::infinity(), zmax = -zmin, zmean_sum = 0;
  size_t zmean_n = 0;
  std::vector<float> mask(ny * nx, 0.0f);
  for (size_t t = 0; t < nt; ++t) {
    const std::vector<float> e = src.ReadSlabFloat("eta", {t, 0, 0}, {1, ny, nx});
    double sum = 0;
    size_t n = 0;
    for (size_t k = 0; k < e.size(); ++k) {
      if (!std::isfinite(e[k])) continue;
      zmin = std::min(zmin, double(e[k]));
      zmax = std::max(zmax, double(e[k]));
      sum += e[k];
      ++n;
      mask[k] = 1.0f;
    }
    if (n > 0) zmean_sum += sum / n, ++zmean_n;
  }
  if (zmean_n == 0) zmin = zmax = 0;
  w.SetAttribute("meta/", "zmin", zmin);
  w.SetAttribute("meta/", "zmax", zmax);
  w.SetAttribute("meta/", "zmean", zmean_n > 0 ? zmean_sum / zmean_n : 0.0);
  w.EndDefine();

  w.CopyData(src);
  w.Write("scale", std::vector<double>{unit == "m" ? baseline : 1.0});
  std::vector<int> count(nt), workdir(nt);
  for (size_t t = 0; t < nt; ++t) {
    count[t] = int(t);
    const long long fn = meta.frame_numbers.empty() ? (long long)t : meta.frame_numbers[t];
    WHVS_CHECK(fn >= 0 && fn <= std::numeric_limits<int>::max(), f, ": frame number ", fn,
               " of time step ", t, " is not a WASS workdir number (0..2^31-1)");
    workdir[t] = int(fn);
  }
  if (nt > 0) {
    w.Write("count", count);
    w.Write("workdir", workdir);
  }
  w.Write("X_grid", xg);
  w.Write("Y_grid", yg);
  w.Write("Kx", kx);
  w.Write("Ky", ky);
  w.Write("maskZ", mask);
  for (size_t t = 0; t < nt; ++t) {
    std::vector<float> z = src.ReadSlabFloat("eta", {t, 0, 0}, {1, ny, nx});
    for (float& v : z) v = std::isfinite(v) ? 1000.0f * v : std::numeric_limits<float>::quiet_NaN();
    w.WriteSlab("Z", {t, 0, 0}, {1, ny, nx}, z.data());
    if (!meta.cam0_images.empty())
      w.WriteVlenBytes("cam0images", t, UndistortedJpeg(meta.cam0_images[t], meta.rig.cam0, meta.jpeg_quality));
  }
  w.Write("meta/intr0", RowMajor(meta.rig.cam0.K));
  w.Write("meta/intr1", RowMajor(meta.rig.cam1.K));
  w.Write("meta/dist0", RowMajor(meta.rig.cam0.dist));
  w.Write("meta/dist1", RowMajor(meta.rig.cam1.dist));
  w.Write("meta/P0plane", RowMajor(P0));
  w.Write("meta/P1plane", RowMajor(P1));
  w.Write("meta/Cam0toGrid", RowMajor(Homogeneous(sea_from_cam0)));
  w.Write("meta/Cam1toGrid", RowMajor(Homogeneous(cam1_from_sea.Inverse())));
  w.Close();
}

}  // namespace whvs
