#include "whvs/core/fs.h"

#include <unistd.h>

#include <fstream>
#include <sstream>

#include "whvs/core/error.h"

namespace whvs {

std::filesystem::path TemporaryPathFor(const std::filesystem::path& path) {
  std::filesystem::path tmp = path;
  tmp += ".tmp." + std::to_string(::getpid());
  return tmp;
}

void WriteAtomically(const std::filesystem::path& path,
                     const std::function<void(const std::filesystem::path& tmp)>& write) {
  const auto tmp = TemporaryPathFor(path);
  try {
    write(tmp);
    std::filesystem::rename(tmp, path);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove_all(tmp, ec);
    throw;
  }
}

void WriteFolderAtomically(const std::filesystem::path& out,
                           const std::function<void(const std::filesystem::path& partial)>& fill) {
  std::filesystem::path partial = out;
  partial += ".partial";
  try {
    std::filesystem::remove_all(partial);
    std::filesystem::create_directories(partial);
    fill(partial);
    if (std::filesystem::exists(out)) std::filesystem::remove_all(out);
    std::filesystem::rename(partial, out);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove_all(partial, ec);
    throw;
  }
}

std::string ReadTextFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  WHVS_CHECK(in.good(), path.string(), ": cannot open file for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace whvs
