// WASS calibration folder I/O through cv::FileStorage (see wass_calibration.h).
#include "whvs/camera/wass_calibration.h"

#include <cmath>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>
#include <system_error>

#include "whvs/camera/storage_check.h"
#include "whvs/core/error.h"
#include "whvs/core/fs.h"

namespace whvs {

namespace {

// True when `node` looks like an OpenCV matrix node (a map with rows, cols, dt and data).
// Checked explicitly because cv::read(FileNode, Mat) asserts on other maps.
bool IsMatrixNode(const cv::FileNode& node) {
  return node.isMap() && !node["rows"].empty() && !node["cols"].empty() && !node["dt"].empty() &&
         !node["data"].empty();
}

// cv::FileStorage format flag for a file name: YAML/JSON by extension, XML otherwise. The
// flag is passed explicitly so that temporary names (without the extension) keep the format.
int FormatFor(const std::filesystem::path& file) {
  const std::string ext = file.extension().string();
  if (ext == ".yml" || ext == ".yaml") return cv::FileStorage::FORMAT_YAML;
  if (ext == ".json") return cv::FileStorage::FORMAT_JSON;
  return cv::FileStorage::FORMAT_XML;
}

// Larger than any calibration matrix file; bounds what is read into memory.
constexpr std::streamoff kMaxMatrixFileBytes = 16 << 20;

// Checks a matrix node's fields before cv::read(FileNode, Mat) sees them: rows and cols
// positive integers, dt one element type ("d", or "3d" for 3 channels), and data holding
// rows * cols * channels numbers. OpenCV would otherwise allocate whatever rows x cols says
// before looking at the data.
void CheckMatrixNode(const cv::FileNode& node, const std::string& file) {
  const std::string where = file + ": matrix node '" + node.name() + "'";
  const cv::FileNode rows = node["rows"], cols = node["cols"], dt = node["dt"], data = node["data"];
  WHVS_CHECK(rows.isInt() && cols.isInt(), where, ": rows and cols must be integers");
  const int r = static_cast<int>(rows), c = static_cast<int>(cols);
  WHVS_CHECK(r > 0 && c > 0, where, ": rows and cols must be positive, got ", r, "x", c);
  WHVS_CHECK(dt.isString(), where, ": dt must be a type string such as \"d\"");
  const std::string type = static_cast<std::string>(dt);
  size_t k = 0;
  int channels = 0;
  while (k < type.size() && type[k] >= '0' && type[k] <= '9' && channels <= 4) {
    channels = channels * 10 + (type[k] - '0');
    ++k;
  }
  if (k == 0) channels = 1;
  WHVS_CHECK(k + 1 == type.size() && channels >= 1 && channels <= 4 &&
                 std::string("ucwsifdh").find(type.back()) != std::string::npos,
             where, ": dt '", type, "' is not an element type (expected one of u c w s i f d h, "
             "optionally preceded by a channel count 1..4)");
  const size_t expected = static_cast<size_t>(r) * static_cast<size_t>(c) * static_cast<size_t>(channels);
  const size_t found = data.isSeq() ? data.size() : (data.isInt() || data.isReal()) ? 1 : 0;
  WHVS_CHECK(found == expected, where, ": data holds ", found, " numbers, expected ", r, "x", c,
             channels > 1 ? "x" + std::to_string(channels) : std::string(), " = ", expected);
  if (data.isSeq()) {
    size_t i = 0;
    for (auto it = data.begin(); it != data.end(); ++it, ++i) {
      const cv::FileNode v = *it;
      WHVS_CHECK(v.isInt() || v.isReal(), where, ": data element ", i, " is not a number");
    }
  }
}

std::string SizeString(const Eigen::MatrixXd& m) {
  return std::to_string(m.rows()) + "x" + std::to_string(m.cols());
}

// Reads a matrix and checks its size and that every value is finite.
Eigen::MatrixXd ReadChecked(const std::filesystem::path& file, int rows, int cols) {
  Eigen::MatrixXd m = ReadOpenCvMatrix(file);
  WHVS_CHECK(m.rows() == rows && m.cols() == cols, file.string(), ": expected a ", rows, "x",
             cols, " matrix, got ", SizeString(m));
  WHVS_CHECK(m.allFinite(), file.string(), ": contains a non-finite value (NaN or Inf)");
  return m;
}

// Reads a vector of `n` values stored as 1xn or nx1.
Eigen::VectorXd ReadVector(const std::filesystem::path& file, int n) {
  Eigen::MatrixXd m = ReadOpenCvMatrix(file);
  WHVS_CHECK((m.rows() == 1 && m.cols() == n) || (m.rows() == n && m.cols() == 1), file.string(),
             ": expected ", n, " values (1x", n, " or ", n, "x1), got a ", SizeString(m),
             " matrix");
  WHVS_CHECK(m.allFinite(), file.string(), ": contains a non-finite value (NaN or Inf)");
  return Eigen::Map<const Eigen::VectorXd>(m.data(), n);
}

}  // namespace

Eigen::MatrixXd ReadOpenCvMatrix(const std::filesystem::path& file) {
  const std::string name = file.string();
  WHVS_CHECK(std::filesystem::is_regular_file(file), name, ": file not found");
  // The bytes are read once, checked, and parsed from memory: OpenCV's parsers read past
  // the end of a malformed buffer, so nothing unchecked reaches them.
  std::string text;
  {
    std::ifstream in(file, std::ios::binary);
    WHVS_CHECK(in.good(), name, ": cannot open for reading");
    in.seekg(0, std::ios::end);
    const std::streamoff size = in.tellg();
    WHVS_CHECK(size >= 0 && size <= kMaxMatrixFileBytes, name, ": ", size,
               " bytes is too large for an OpenCV matrix file (at most ", kMaxMatrixFileBytes, ")");
    in.seekg(0, std::ios::beg);
    text.resize(static_cast<size_t>(size));
    if (size > 0) in.read(&text[0], size);
    WHVS_CHECK(in.good(), name, ": error while reading the file");
  }
  CheckStorageText(text, name);

  cv::Mat mat;
  try {
    cv::FileStorage fs(text, cv::FileStorage::READ | cv::FileStorage::MEMORY);
    WHVS_CHECK(fs.isOpened(), name, ": cannot open as an OpenCV FileStorage (XML/YAML/JSON) file");
    const cv::FileNode root = fs.root();
    for (auto it = root.begin(); it != root.end(); ++it) {
      const cv::FileNode node = *it;
      if (!IsMatrixNode(node)) continue;
      CheckMatrixNode(node, name);
      node >> mat;
      break;
    }
  } catch (const Error&) {
    throw;
  } catch (const cv::Exception& e) {
    WHVS_THROW(name, ": cannot parse OpenCV matrix file: ", e.what());
  } catch (const std::exception& e) {  // OpenCV's parsers also throw standard exceptions
    WHVS_THROW(name, ": cannot parse OpenCV matrix file: ", e.what());
  }
  WHVS_CHECK(!mat.empty(), name, ": expected an OpenCV matrix node (type_id=\"opencv-matrix\" "
                                 "with rows, cols, dt, data), found none");
  WHVS_CHECK(mat.channels() == 1, name, ": expected a single-channel matrix, got ",
             mat.channels(), " channels");
  cv::Mat mat64;
  mat.convertTo(mat64, CV_64F);
  Eigen::MatrixXd m;
  cv::cv2eigen(mat64, m);
  return m;
}

void WriteOpenCvMatrix(const std::filesystem::path& file, const std::string& node,
                       const Eigen::MatrixXd& m) {
  cv::Mat mat;
  cv::eigen2cv(m, mat);  // CV_64F
  const int format = FormatFor(file);
  WriteAtomically(file, [&](const std::filesystem::path& tmp) {
    try {
      cv::FileStorage fs(tmp.string(), cv::FileStorage::WRITE | format);
      WHVS_CHECK(fs.isOpened(), file.string(), ": cannot open for writing");
      fs << node << mat;
      fs.release();
    } catch (const cv::Exception& e) {
      WHVS_THROW(file.string(), ": cannot write matrix node '", node, "': ", e.what());
    }
  });
}

bool HasWassExtrinsics(const std::filesystem::path& config_dir) {
  return std::filesystem::is_regular_file(config_dir / "ext_R.xml") &&
         std::filesystem::is_regular_file(config_dir / "ext_T.xml");
}

StereoRig ReadWassCalibration(const std::filesystem::path& config_dir, int width, int height,
                              bool* has_extrinsics) {
  WHVS_CHECK(std::filesystem::is_directory(config_dir), config_dir.string(),
             ": calibration folder not found");
  StereoRig rig;
  Camera* cams[2] = {&rig.cam0, &rig.cam1};
  for (int i = 0; i < 2; ++i) {
    const std::string suffix = i == 0 ? "_00.xml" : "_01.xml";
    const std::filesystem::path k_file = config_dir / ("intrinsics" + suffix);
    const std::filesystem::path d_file = config_dir / ("distortion" + suffix);
    Camera& cam = *cams[i];
    cam.width = width;
    cam.height = height;
    cam.K = ReadChecked(k_file, 3, 3);
    cam.dist = ReadVector(d_file, 5);
    cam.Check(k_file.string());
  }

  const std::filesystem::path r_file = config_dir / "ext_R.xml";
  const std::filesystem::path t_file = config_dir / "ext_T.xml";
  const bool has_r = std::filesystem::is_regular_file(r_file);
  const bool has_t = std::filesystem::is_regular_file(t_file);
  WHVS_CHECK(has_r == has_t, (has_r ? t_file : r_file).string(),
             ": file not found (ext_R.xml and ext_T.xml must be given together)");
  if (has_r) {
    rig.cam1_from_cam0.R = ReadChecked(r_file, 3, 3);
    rig.cam1_from_cam0.t = ReadVector(t_file, 3);
    const Eigen::Matrix3d& R = rig.cam1_from_cam0.R;
    const double orthogonality_error = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm();
    const double det = R.determinant();
    WHVS_CHECK(orthogonality_error <= 1e-6 && std::abs(det - 1.0) <= 1e-6, r_file.string(),
               ": not a rotation matrix (|R^T R - I| = ", orthogonality_error, ", det = ", det,
               "; expected 0 and +1)");
    WHVS_CHECK(rig.cam1_from_cam0.t.norm() > 0.0, t_file.string(),
               ": translation is zero (expected a baseline)");
    rig.Check(config_dir.string());
  }
  if (has_extrinsics) *has_extrinsics = has_r;
  return rig;
}

void WriteWassCalibration(const StereoRig& rig, const std::filesystem::path& config_dir) {
  rig.Check(config_dir.string());
  std::error_code ec;
  std::filesystem::create_directories(config_dir, ec);
  WHVS_CHECK(!ec && std::filesystem::is_directory(config_dir), config_dir.string(),
             ": cannot create calibration folder (", ec.message(), ")");
  const Camera* cams[2] = {&rig.cam0, &rig.cam1};
  for (int i = 0; i < 2; ++i) {
    const std::string suffix = i == 0 ? "_00.xml" : "_01.xml";
    WriteOpenCvMatrix(config_dir / ("intrinsics" + suffix), "intrinsics", cams[i]->K);
    // WASS stores the distortion as a 5x1 column (k1 k2 p1 p2 k3).
    WriteOpenCvMatrix(config_dir / ("distortion" + suffix), "distortion",
                      Eigen::MatrixXd(cams[i]->dist));
  }
  WriteOpenCvMatrix(config_dir / "ext_R.xml", "ext_R", rig.cam1_from_cam0.R);
  WriteOpenCvMatrix(config_dir / "ext_T.xml", "ext_T", Eigen::MatrixXd(rig.cam1_from_cam0.t));
}

}  // namespace whvs
