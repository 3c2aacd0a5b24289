#include "whvs/io/image.h"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <fstream>
#include <string>
#include <system_error>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"

namespace whvs {
namespace {

std::string LowerExtension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

const char* DepthName(int depth) {
  switch (depth) {
    case CV_8U: return "8-bit unsigned";
    case CV_8S: return "8-bit signed";
    case CV_16U: return "16-bit unsigned";
    case CV_16S: return "16-bit signed";
    case CV_32S: return "32-bit integer";
    case CV_32F: return "32-bit float";
    case CV_64F: return "64-bit float";
    default: return "unknown depth";
  }
}

// "dir/name.png" -> "dir/name.tmp<pid>.png" (the extension selects the encoder).
std::filesystem::path TemporaryImagePath(const std::filesystem::path& path) {
  std::filesystem::path tmp = path.parent_path();
  tmp /= path.stem().string() + ".tmp" + std::to_string(::getpid()) + path.extension().string();
  return tmp;
}

}  // namespace

bool IsTemporaryImagePath(const std::filesystem::path& path) {
  const std::string stem = path.stem().string();
  const size_t at = stem.rfind(".tmp");
  if (at == std::string::npos || at + 4 >= stem.size() || path.extension().empty()) return false;
  for (size_t k = at + 4; k < stem.size(); ++k)
    if (!std::isdigit(static_cast<unsigned char>(stem[k]))) return false;
  return true;
}

void WriteImage(const std::filesystem::path& path, const cv::Mat& image) {
  const std::string file = path.string();
  WHVS_CHECK(!image.empty(), file, ": cannot write an empty image");
  const std::string ext = LowerExtension(path);
  const int depth = image.depth();
  const int channels = image.channels();
  if (ext == ".png") {
    WHVS_CHECK(depth == CV_8U || depth == CV_16U, file, ": PNG needs an 8- or 16-bit unsigned ",
               "image, got ", DepthName(depth));
  } else if (ext == ".tif" || ext == ".tiff") {
    WHVS_CHECK(depth == CV_8U || depth == CV_16U || depth == CV_32F, file,
               ": TIFF needs an 8/16-bit unsigned or 32-bit float image, got ", DepthName(depth));
  } else if (ext == ".jpg" || ext == ".jpeg") {
    WHVS_CHECK(depth == CV_8U, file, ": JPEG needs an 8-bit image, got ", DepthName(depth));
    WHVS_CHECK(channels == 1 || channels == 3, file, ": JPEG needs 1 or 3 channels, got ",
               channels);
  } else {
    WHVS_THROW(file, ": unsupported image extension '", path.extension().string(),
               "' (expected .png, .tif, .tiff, .jpg or .jpeg)");
  }
  WHVS_CHECK(channels == 1 || channels == 3 || channels == 4, file,
             ": expected 1, 3 or 4 channels, got ", channels);

  const std::filesystem::path tmp = TemporaryImagePath(path);
  std::error_code ec;
  bool ok = false;
  std::string reason;
  try {
    ok = cv::imwrite(tmp.string(), image);
  } catch (const cv::Exception& e) {
    reason = e.what();
  }
  if (!ok) {
    std::filesystem::remove(tmp, ec);
    WHVS_THROW(file, ": cannot write image", reason.empty() ? "" : ": ", reason);
  }
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    WHVS_THROW(file, ": cannot rename the temporary file ", tmp.string(), ": ", ec.message());
  }
}

cv::Mat ReadGrayImage(const std::filesystem::path& path) {
  const std::string file = path.string();
  std::error_code ec;
  WHVS_CHECK(std::filesystem::is_regular_file(path, ec), file,
             ": cannot read image (no such file)");
  cv::Mat image;
  try {
    image = cv::imread(file, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    image.release();
  }
  WHVS_CHECK(!image.empty(), file, ": cannot read image (expected PNG/TIFF/JPEG)");
  WHVS_CHECK(image.depth() == CV_8U || image.depth() == CV_16U, file,
             ": expected an 8- or 16-bit image, got ", DepthName(image.depth()));
  switch (image.channels()) {
    case 1:
      return image;
    case 3: {
      cv::Mat gray;
      cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
      return gray;
    }
    case 4: {
      cv::Mat gray;
      cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
      return gray;
    }
    default:
      WHVS_THROW(file, ": expected a 1-, 3- or 4-channel image, got ", image.channels(),
                 " channels");
  }
}

void WriteJson(const std::filesystem::path& path, const nlohmann::json& value) {
  const std::string file = path.string();
  std::string text;
  try {
    text = value.dump(2) + "\n";
  } catch (const nlohmann::json::exception& e) {
    WHVS_THROW(file, ": cannot serialize JSON: ", e.what());
  }
  WriteAtomically(path, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    WHVS_CHECK(out.good(), file, ": cannot open ", tmp.string(), " for writing");
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    out.close();
    WHVS_CHECK(!out.fail(), file, ": error while writing JSON");
  });
}

nlohmann::json ReadJson(const std::filesystem::path& path) {
  const std::string text = ReadTextFile(path);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    WHVS_THROW(path.string(), ": invalid JSON: ", e.what());
  }
}

}  // namespace whvs
