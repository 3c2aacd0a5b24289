// Tests of the WASS calibration folder reader/writer, on synthetic and on the arctic data.
#include "whvs/camera/wass_calibration.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

#include "whvs/core/error.h"

namespace whvs {
namespace {

namespace fs = std::filesystem;

// A fresh, empty temporary folder per test, removed at the end.
class WassCalibrationTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("whvs_wass_test_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  static void WriteText(const fs::path& file, const std::string& text) {
    std::ofstream out(file);
    out << text;
  }

  fs::path dir_;
};

StereoRig SyntheticRig() {
  StereoRig rig;
  rig.cam0.width = rig.cam1.width = 2456;
  rig.cam0.height = rig.cam1.height = 2058;
  rig.cam0.K << 2460.123456789012, 0.0, 1231.987654321098, 0.0, 2458.5, 1026.25, 0.0, 0.0, 1.0;
  rig.cam1.K << 2455.0, 0.0, 1220.3, 0.0, 2454.1, 1030.7, 0.0, 0.0, 1.0;
  rig.cam0.dist << -0.12, 0.08, 5e-4, -3e-4, -0.01;
  rig.cam1.dist << -0.11, 0.07, -2e-4, 1e-4, 1.234567890123e-3;
  rig.cam1_from_cam0.R =
      Eigen::AngleAxisd(0.025, Eigen::Vector3d(0.1, 1.0, 0.05).normalized()).toRotationMatrix();
  rig.cam1_from_cam0.t = -rig.cam1_from_cam0.R * Eigen::Vector3d(2.03, 0.011, -0.037);
  return rig;
}

// Expects `fn` to throw whvs::Error whose message contains every needle.
template <typename Fn>
void ExpectError(Fn fn, std::initializer_list<std::string> needles) {
  try {
    fn();
    ADD_FAILURE() << "expected whvs::Error";
  } catch (const Error& e) {
    for (const auto& needle : needles)
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos)
          << "'" << needle << "' not in: " << e.what();
  }
}

TEST_F(WassCalibrationTest, WriteReadRoundTripIsExact) {
  const StereoRig rig = SyntheticRig();
  WriteWassCalibration(rig, dir_ / "config");
  EXPECT_TRUE(HasWassExtrinsics(dir_ / "config"));
  bool has_extrinsics = false;
  const StereoRig back = ReadWassCalibration(dir_ / "config", 2456, 2058, &has_extrinsics);
  EXPECT_TRUE(has_extrinsics);
  EXPECT_EQ(back.cam0.width, 2456);
  EXPECT_EQ(back.cam1.height, 2058);
  EXPECT_LT((back.cam0.K - rig.cam0.K).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((back.cam1.K - rig.cam1.K).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((back.cam0.dist - rig.cam0.dist).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((back.cam1.dist - rig.cam1.dist).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((back.cam1_from_cam0.R - rig.cam1_from_cam0.R).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((back.cam1_from_cam0.t - rig.cam1_from_cam0.t).cwiseAbs().maxCoeff(), 1e-12);
  // No temporary files are left behind.
  int n_files = 0;
  for (const auto& entry : fs::directory_iterator(dir_ / "config")) {
    ++n_files;
    EXPECT_EQ(entry.path().extension(), ".xml") << entry.path();
  }
  EXPECT_EQ(n_files, 6);
}

TEST_F(WassCalibrationTest, ReadsArcticCalibrationWithoutExtrinsics) {
  const fs::path config = fs::path(WHVS_SHARED_DATA_DIR) / "arctic" / "config";
  EXPECT_FALSE(HasWassExtrinsics(config));
  bool has_extrinsics = true;
  const StereoRig rig = ReadWassCalibration(config, 2448, 2048, &has_extrinsics);
  EXPECT_FALSE(has_extrinsics);
  EXPECT_EQ(rig.cam0.width, 2448);
  EXPECT_EQ(rig.cam1.height, 2048);
  // Values read by eye from config/intrinsics_00.xml, distortion_00.xml, *_01.xml (node name
  // "intrinsics_penne" in all four files, distortion stored as 5x1).
  EXPECT_DOUBLE_EQ(rig.cam0.K(0, 0), 1.4545090013417221e+03);
  EXPECT_DOUBLE_EQ(rig.cam0.K(1, 1), 1.4511652070194525e+03);
  EXPECT_DOUBLE_EQ(rig.cam0.K(0, 2), 1.2250225065585889e+03);
  EXPECT_DOUBLE_EQ(rig.cam0.K(1, 2), 9.5321837237280170e+02);
  EXPECT_DOUBLE_EQ(rig.cam0.dist[0], 1.0719907487166889e-02);
  EXPECT_DOUBLE_EQ(rig.cam0.dist[4], -3.5040943719899867e-02);
  EXPECT_DOUBLE_EQ(rig.cam1.K(0, 0), 1.4532077911312088e+03);
  EXPECT_DOUBLE_EQ(rig.cam1.K(0, 2), 1.2203749684325021e+03);
  EXPECT_DOUBLE_EQ(rig.cam1.dist[0], 2.0892748842832674e-02);
  EXPECT_DOUBLE_EQ(rig.cam1.dist[3], -8.7336860537809825e-04);
  // Same as the raw matrices.
  EXPECT_EQ(ReadOpenCvMatrix(config / "intrinsics_00.xml"), Eigen::MatrixXd(rig.cam0.K));
  const Eigen::MatrixXd d1 = ReadOpenCvMatrix(config / "distortion_01.xml");
  ASSERT_EQ(d1.rows(), 5);
  ASSERT_EQ(d1.cols(), 1);
  EXPECT_EQ(Eigen::VectorXd(d1.col(0)), Eigen::VectorXd(rig.cam1.dist));
  // No extrinsics: identity and zero.
  EXPECT_EQ(rig.cam1_from_cam0.R, Eigen::Matrix3d::Identity());
  EXPECT_EQ(rig.cam1_from_cam0.t, Eigen::Vector3d::Zero());
}

TEST_F(WassCalibrationTest, ReadIgnoresNodeNameAndSkipsNonMatrixNodes) {
  Eigen::MatrixXd m(2, 3);
  m << 1.5, -2.25, 3.0, 4.0, 1e-300, -7.125e12;
  WriteOpenCvMatrix(dir_ / "foo.xml", "foo", m);
  EXPECT_EQ(ReadOpenCvMatrix(dir_ / "foo.xml"), m);
  {
    std::ifstream in(dir_ / "foo.xml");
    std::string first_line;
    std::getline(in, first_line);
    EXPECT_EQ(first_line, "<?xml version=\"1.0\"?>");
  }
  // A scalar and a plain map before the matrix; integer data converts to double.
  WriteText(dir_ / "mixed.xml",
            "<?xml version=\"1.0\"?>\n<opencv_storage>\n<comment>1</comment>\n"
            "<info><a>2</a></info>\n"
            "<bar type_id=\"opencv-matrix\"><rows>1</rows><cols>3</cols><dt>i</dt>"
            "<data>4 5 6</data></bar>\n</opencv_storage>\n");
  const Eigen::MatrixXd mixed = ReadOpenCvMatrix(dir_ / "mixed.xml");
  ASSERT_EQ(mixed.rows(), 1);
  ASSERT_EQ(mixed.cols(), 3);
  EXPECT_EQ(mixed(0, 2), 6.0);
  // YAML is chosen by extension.
  WriteOpenCvMatrix(dir_ / "m.yml", "whatever", m);
  EXPECT_EQ(ReadOpenCvMatrix(dir_ / "m.yml"), m);
}

TEST_F(WassCalibrationTest, MissingOrEmptyFilesAreErrors) {
  ExpectError([&] { ReadOpenCvMatrix(dir_ / "nope.xml"); }, {"nope.xml", "file not found"});
  WriteText(dir_ / "empty.xml",
            "<?xml version=\"1.0\"?>\n<opencv_storage>\n<a>1</a>\n</opencv_storage>\n");
  ExpectError([&] { ReadOpenCvMatrix(dir_ / "empty.xml"); }, {"empty.xml", "matrix"});
  WriteText(dir_ / "garbage.xml", "this is not xml <<<");
  ExpectError([&] { ReadOpenCvMatrix(dir_ / "garbage.xml"); }, {"garbage.xml"});
  ExpectError([&] { ReadWassCalibration(dir_ / "no_such_dir", 100, 100); }, {"no_such_dir"});
  // One intrinsics file missing.
  WriteWassCalibration(SyntheticRig(), dir_ / "c");
  fs::remove(dir_ / "c" / "distortion_01.xml");
  ExpectError([&] { ReadWassCalibration(dir_ / "c", 2456, 2058); },
              {"distortion_01.xml", "file not found"});
  // ext_T without ext_R.
  WriteWassCalibration(SyntheticRig(), dir_ / "d");
  fs::remove(dir_ / "d" / "ext_R.xml");
  EXPECT_FALSE(HasWassExtrinsics(dir_ / "d"));
  ExpectError([&] { ReadWassCalibration(dir_ / "d", 2456, 2058); },
              {"ext_R.xml", "file not found"});
}

TEST_F(WassCalibrationTest, BadContentsAreErrorsNamingTheFile) {
  const StereoRig rig = SyntheticRig();
  const fs::path c = dir_ / "c";

  // 2x3 intrinsics.
  WriteWassCalibration(rig, c);
  WriteOpenCvMatrix(c / "intrinsics_00.xml", "K", Eigen::MatrixXd::Ones(2, 3));
  ExpectError([&] { ReadWassCalibration(c, 2456, 2058); },
              {"intrinsics_00.xml", "expected a 3x3 matrix, got 2x3"});

  // 4 distortion values.
  WriteWassCalibration(rig, c);
  WriteOpenCvMatrix(c / "distortion_01.xml", "D", Eigen::MatrixXd::Zero(1, 4));
  ExpectError([&] { ReadWassCalibration(c, 2456, 2058); },
              {"distortion_01.xml", "expected 5 values", "1x4"});

  // NaN in the intrinsics (OpenCV writes it as .Nan).
  WriteWassCalibration(rig, c);
  Eigen::MatrixXd K = rig.cam1.K;
  K(0, 2) = std::numeric_limits<double>::quiet_NaN();
  WriteOpenCvMatrix(c / "intrinsics_01.xml", "K", K);
  ExpectError([&] { ReadWassCalibration(c, 2456, 2058); }, {"intrinsics_01.xml", "non-finite"});

  // Not a rotation.
  WriteWassCalibration(rig, c);
  Eigen::MatrixXd R = rig.cam1_from_cam0.R;
  R(0, 1) += 0.01;
  WriteOpenCvMatrix(c / "ext_R.xml", "R", R);
  ExpectError([&] { ReadWassCalibration(c, 2456, 2058); }, {"ext_R.xml", "not a rotation"});

  // Zero translation.
  WriteWassCalibration(rig, c);
  WriteOpenCvMatrix(c / "ext_T.xml", "T", Eigen::MatrixXd::Zero(3, 1));
  ExpectError([&] { ReadWassCalibration(c, 2456, 2058); }, {"ext_T.xml", "zero"});

  // Invalid K structure (negative focal length).
  WriteWassCalibration(rig, c);
  K = rig.cam0.K;
  K(0, 0) = -K(0, 0);
  WriteOpenCvMatrix(c / "intrinsics_00.xml", "K", K);
  ExpectError([&] { ReadWassCalibration(c, 2456, 2058); }, {"intrinsics_00.xml", "focal"});

  // Bad image size.
  WriteWassCalibration(rig, c);
  ExpectError([&] { ReadWassCalibration(c, 0, 2058); }, {"intrinsics_00.xml", "image size"});
}

// Each of the six files cut at every byte: an error naming that file, or (once the root
// element is complete) the calibration exactly as written.
TEST_F(WassCalibrationTest, EveryTruncationOfEveryFileIsAnErrorNamingIt) {
  const StereoRig rig = SyntheticRig();
  const fs::path c = dir_ / "c";
  WriteWassCalibration(rig, c);
  int errors = 0, reads = 0;
  for (const char* name : {"intrinsics_00.xml", "intrinsics_01.xml", "distortion_00.xml", "distortion_01.xml",
                           "ext_R.xml", "ext_T.xml"}) {
    const fs::path file = c / name;
    std::string full;
    {
      std::ifstream in(file, std::ios::binary);
      full.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
    const size_t root_end = full.find("</opencv_storage>") + std::string("</opencv_storage>").size();
    for (size_t n = 0; n <= full.size(); ++n) {
      {
        fs::remove(file);  // a new file rather than one truncated in place: much faster to write
        std::ofstream out(file, std::ios::binary);
        out.write(full.data(), static_cast<std::streamsize>(n));
      }
      try {
        const StereoRig back = ReadWassCalibration(c, 2456, 2058);
        EXPECT_GE(n, root_end) << name;
        EXPECT_LT((back.cam1.K - rig.cam1.K).cwiseAbs().maxCoeff(), 1e-12);
        EXPECT_LT((back.cam1_from_cam0.t - rig.cam1_from_cam0.t).cwiseAbs().maxCoeff(), 1e-12);
        ++reads;
      } catch (const Error& e) {
        EXPECT_LT(n, root_end) << name;
        EXPECT_EQ(std::string(e.what()).rfind(file.string() + ": ", 0), 0u) << e.what();
        ++errors;
      }
    }
    std::ofstream(file, std::ios::binary | std::ios::trunc) << full;
  }
  // Only the final newline of each file may be missing.
  EXPECT_EQ(reads, 2 * 6);
  EXPECT_GT(errors, 6 * 200);
}

TEST_F(WassCalibrationTest, MoreBadSizesAndValuesAreErrors) {
  const StereoRig rig = SyntheticRig();
  const fs::path c = dir_ / "c";

  // 2x2 rotation.
  WriteWassCalibration(rig, c);
  WriteOpenCvMatrix(c / "ext_R.xml", "R", Eigen::MatrixXd::Identity(2, 2));
  ExpectError([&] { ReadWassCalibration(c, 2456, 2058); }, {"ext_R.xml", "expected a 3x3 matrix, got 2x2"});

  // 4 translation values.
  WriteWassCalibration(rig, c);
  WriteOpenCvMatrix(c / "ext_T.xml", "T", Eigen::MatrixXd::Ones(4, 1));
  ExpectError([&] { ReadWassCalibration(c, 2456, 2058); }, {"ext_T.xml", "expected 3 values", "4x1"});

  // -Inf in the translation, +Inf in the distortion.
  WriteWassCalibration(rig, c);
  Eigen::MatrixXd T = rig.cam1_from_cam0.t;
  T(1) = -std::numeric_limits<double>::infinity();
  WriteOpenCvMatrix(c / "ext_T.xml", "T", T);
  ExpectError([&] { ReadWassCalibration(c, 2456, 2058); }, {"ext_T.xml", "non-finite"});
  WriteWassCalibration(rig, c);
  Eigen::MatrixXd D = rig.cam0.dist;
  D(2) = std::numeric_limits<double>::infinity();
  WriteOpenCvMatrix(c / "distortion_00.xml", "D", D);
  ExpectError([&] { ReadWassCalibration(c, 2456, 2058); }, {"distortion_00.xml", "non-finite"});
}

TEST_F(WassCalibrationTest, InconsistentMatrixNodesAreErrors) {
  auto matrix = [](const std::string& rows, const std::string& cols, const std::string& dt,
                   const std::string& data) {
    return "<?xml version=\"1.0\"?>\n<opencv_storage>\n<K type_id=\"opencv-matrix\">\n  <rows>" + rows +
           "</rows>\n  <cols>" + cols + "</cols>\n  <dt>" + dt + "</dt>\n  <data>" + data +
           "</data></K>\n</opencv_storage>\n";
  };
  const fs::path f = dir_ / "k.xml";
  const std::string nine = "1. 0. 2. 0. 1. 3. 0. 0. 1.";
  WriteText(f, matrix("3", "3", "d", "1. 0. 2. 0. 1. 3. 0. 0."));
  ExpectError([&] { ReadOpenCvMatrix(f); }, {"k.xml: matrix node 'K': data holds 8 numbers, expected 3x3 = 9"});
  // A huge size is rejected from the data count, before anything is allocated.
  WriteText(f, matrix("100000", "100000", "d", nine));
  ExpectError([&] { ReadOpenCvMatrix(f); },
              {"k.xml: matrix node 'K': data holds 9 numbers, expected 100000x100000 = 10000000000"});
  WriteText(f, matrix("-3", "3", "d", nine));
  ExpectError([&] { ReadOpenCvMatrix(f); }, {"k.xml: matrix node 'K': rows and cols must be positive, got -3x3"});
  WriteText(f, matrix("3.5", "3", "d", nine));
  ExpectError([&] { ReadOpenCvMatrix(f); }, {"k.xml: matrix node 'K': rows and cols must be integers"});
  WriteText(f, matrix("3", "3", "q", nine));
  ExpectError([&] { ReadOpenCvMatrix(f); }, {"k.xml: matrix node 'K': dt 'q' is not an element type"});
  WriteText(f, matrix("3", "3", "d", "1. 0. 2. 0. one 3. 0. 0. 1."));
  ExpectError([&] { ReadOpenCvMatrix(f); }, {"k.xml: matrix node 'K': data element 4 is not a number"});
  WriteText(f, matrix("1", "3", "\"3d\"", nine));  // OpenCV quotes a dt that starts with a digit
  ExpectError([&] { ReadOpenCvMatrix(f); }, {"k.xml", "expected a single-channel matrix, got 3 channels"});
  // Malformed XML is reported by the well-formedness check, before OpenCV parses it.
  WriteText(f, matrix("3", "3", "d", nine).substr(0, 60));
  ExpectError([&] { ReadOpenCvMatrix(f); }, {"k.xml: malformed XML (unexpected end of file"});
  WriteText(f, matrix("3", "3", "d", nine));
  Eigen::MatrixXd K(3, 3);
  K << 1, 0, 2, 0, 1, 3, 0, 0, 1;
  EXPECT_EQ(ReadOpenCvMatrix(f), K);
}

}  // namespace
}  // namespace whvs
