// WASS calibration folder I/O (OpenCV FileStorage XML matrices):
//   intrinsics_00.xml, intrinsics_01.xml  3x3 K of cam0 / cam1
//   distortion_00.xml, distortion_01.xml  5 coefficients (1x5 or 5x1; k1 k2 p1 p2 k3)
//   ext_R.xml, ext_T.xml                  cam1_from_cam0 (3x3, 3x1), x1 = R x0 + T
// On reading, the node name does not matter (the first matrix node of the file is used).
// The image size is not stored by WASS: it is passed in (or read from an image).
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <string>

#include "whvs/camera/camera.h"

namespace whvs {

// Reads the first matrix node of an OpenCV FileStorage file (XML/YAML/JSON).
// The text is checked before OpenCV parses it (storage_check.h: XML well-formedness, YAML /
// JSON structure), and the matrix node's rows, cols, dt and data are checked against each
// other before anything is allocated. Throws whvs::Error naming the file when it is missing,
// unreadable, malformed, truncated, or holds no (consistent) matrix.
Eigen::MatrixXd ReadOpenCvMatrix(const std::filesystem::path& file);
// Writes one matrix node (CV_64F) named `node` to an OpenCV FileStorage XML file,
// atomically (temporary name, then rename).
void WriteOpenCvMatrix(const std::filesystem::path& file, const std::string& node,
                       const Eigen::MatrixXd& m);

// True when both ext_R.xml and ext_T.xml exist in `config_dir`.
bool HasWassExtrinsics(const std::filesystem::path& config_dir);

// Reads the four intrinsic files (and the extrinsics when present; otherwise
// cam1_from_cam0 is identity/zero and `*has_extrinsics` is set false). Sizes are checked
// (K 3x3, distortion 5 values, R 3x3 rotation, T 3 values); errors name the file.
// width/height are assigned to both cameras.
StereoRig ReadWassCalibration(const std::filesystem::path& config_dir, int width, int height,
                              bool* has_extrinsics = nullptr);

// Writes all six files (creating the folder).
void WriteWassCalibration(const StereoRig& rig, const std::filesystem::path& config_dir);

}  // namespace whvs
