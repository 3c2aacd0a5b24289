// Image and JSON files: atomic writers and checked readers.
#pragma once

#include <filesystem>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

namespace whvs {

// Writes an image with cv::imwrite, format chosen by the extension (case-insensitive):
//   .png          8/16-bit, 1/3/4 channels
//   .tif / .tiff  8/16-bit or 32-bit float, 1/3/4 channels
//   .jpg / .jpeg  8-bit, 1/3 channels
// Other depths are refused instead of being silently converted. The file is written under a
// temporary name that keeps the extension ("name.tmp<pid>.png"), then renamed. Throws
// whvs::Error naming the file on failure.
void WriteImage(const std::filesystem::path& path, const cv::Mat& image);

// True for the temporary names WriteImage uses ("NAME.tmpDIGITS.EXT"), which a killed
// process may leave behind.
bool IsTemporaryImagePath(const std::filesystem::path& path);

// Reads an 8- or 16-bit image (cv::IMREAD_UNCHANGED) and returns it single-channel
// (CV_8UC1 or CV_16UC1): 3-channel BGR and 4-channel BGRA images are converted to gray.
// Throws "<file>: cannot read image (expected PNG/TIFF/JPEG)" when OpenCV cannot decode it.
cv::Mat ReadGrayImage(const std::filesystem::path& path);

// Writes JSON with a 2-space indent and a final newline, atomically.
void WriteJson(const std::filesystem::path& path, const nlohmann::json& value);

// Parses a JSON file; throws whvs::Error naming the file and the parse error (line/column).
nlohmann::json ReadJson(const std::filesystem::path& path);

}  // namespace whvs
