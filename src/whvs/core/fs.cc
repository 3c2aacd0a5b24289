#include "whvs/core/fs.h"

#include <unistd.h>

#include <cctype>
#include <fstream>
#include <sstream>

#include "whvs/core/error.h"
#include "whvs/core/version.h"

namespace whvs {

namespace fs = std::filesystem;

fs::path NormalizePath(const fs::path& path) {
  WHVS_CHECK(!path.empty(), "an empty path where a file or folder was expected");
  std::error_code ec;
  fs::path p = fs::weakly_canonical(fs::absolute(path), ec);
  if (ec) p = fs::absolute(path);
  p = p.lexically_normal();
  // "a/b/" normalizes to "a/b/" (an empty last element): drop it.
  if (p.has_parent_path() && p.filename().empty()) p = p.parent_path();
  return p;
}

bool PathIsWithin(const fs::path& inner, const fs::path& outer) {
  const fs::path a = NormalizePath(inner), b = NormalizePath(outer);
  auto ia = a.begin();
  for (auto ib = b.begin(); ib != b.end(); ++ib, ++ia) {
    if (ia == a.end() || *ia != *ib) return false;
  }
  return true;
}

bool IsWhvsOutputFolder(const fs::path& folder) {
  std::error_code ec;
  return fs::is_directory(folder, ec) && fs::is_regular_file(folder / kOutputMarker, ec);
}

void WriteOutputMarker(const fs::path& folder, const std::string& command) {
  const fs::path path = folder / kOutputMarker;
  std::ofstream f(path, std::ios::binary);
  f << "{\"tool\": \"whvs\", \"command\": \"" << command << "\", \"version\": \"" << WHVS_VERSION << "\"}\n";
  WHVS_CHECK(f.good(), path.string(), ": write failed");
}

void CheckOutputOutsideInputs(const fs::path& out, const std::vector<fs::path>& inputs, const std::string& flag) {
  WHVS_CHECK(!out.empty(), flag, ": an output folder is required");
  const fs::path o = NormalizePath(out);
  std::error_code ec;
  for (const fs::path& in : inputs) {
    if (in.empty()) continue;
    const fs::path i = NormalizePath(in);
    const bool folder = fs::is_directory(i, ec);
    WHVS_CHECK(!PathIsWithin(i, o), flag, " ", out.string(), ": the output folder ",
               o == i ? "is" : "contains", " the input ", in.string(),
               "; choose an output folder outside the inputs");
    WHVS_CHECK(!folder || !PathIsWithin(o, i), flag, " ", out.string(), ": the output folder lies inside the input ",
               in.string(), "; choose an output folder outside the inputs");
  }
}

void CheckOutputFolder(const fs::path& out, const std::vector<fs::path>& inputs, bool overwrite,
                       const std::string& flag) {
  CheckOutputOutsideInputs(out, inputs, flag);
  const fs::path o = NormalizePath(out);
  std::error_code ec;
  if (!fs::exists(o, ec)) return;
  WHVS_CHECK(overwrite, out.string(), ": output folder exists (choose another ", flag, " or pass --overwrite)");
  WHVS_CHECK(fs::is_directory(o, ec), out.string(), ": exists and is not a folder; --overwrite replaces only "
             "output folders that WHVS wrote");
  WHVS_CHECK(IsWhvsOutputFolder(o), out.string(), ": exists and was not written by WHVS (no ", kOutputMarker,
             " marker in it); --overwrite replaces only output folders that WHVS wrote: remove it yourself or "
             "choose another ", flag);
}

fs::path TemporaryPathFor(const fs::path& path) {
  fs::path tmp = path;
  tmp += ".tmp." + std::to_string(::getpid());
  return tmp;
}

bool IsTemporaryPath(const fs::path& path) {
  const std::string name = path.filename().string();
  const size_t at = name.rfind(".tmp.");
  if (at == std::string::npos || at + 5 >= name.size()) return false;
  for (size_t k = at + 5; k < name.size(); ++k)
    if (!std::isdigit(static_cast<unsigned char>(name[k]))) return false;
  return true;
}

void WriteAtomically(const fs::path& path, const std::function<void(const fs::path& tmp)>& write) {
  const auto tmp = TemporaryPathFor(path);
  try {
    write(tmp);
    fs::rename(tmp, path);
  } catch (...) {
    std::error_code ec;
    fs::remove_all(tmp, ec);
    throw;
  }
}

void ReplaceFolder(const fs::path& partial, const fs::path& out) {
  std::error_code ec;
  if (!fs::exists(out, ec)) {
    fs::rename(partial, out);
    return;
  }
  WHVS_CHECK(IsWhvsOutputFolder(out), out.string(), ": exists and was not written by WHVS (no ", kOutputMarker,
             " marker); not replaced");
  fs::path aside = out;
  aside += ".replaced." + std::to_string(::getpid());
  fs::remove_all(aside, ec);
  fs::rename(out, aside);
  try {
    fs::rename(partial, out);
  } catch (...) {
    fs::rename(aside, out, ec);  // the previous output back in place
    throw;
  }
  fs::remove_all(aside, ec);
}

fs::path PartialFolderFor(const fs::path& out) {
  fs::path p = NormalizePath(out);
  p += ".partial";
  return p;
}

fs::path MakePartialFolder(const fs::path& out, const std::string& command) {
  const fs::path partial = PartialFolderFor(out);
  std::error_code ec;
  if (fs::exists(partial, ec)) {
    WHVS_CHECK(IsWhvsOutputFolder(partial), partial.string(), ": exists and was not written by WHVS (no ",
               kOutputMarker, " marker); remove it yourself or choose another output folder");
    fs::remove_all(partial);
  }
  fs::create_directories(partial);
  try {
    WriteOutputMarker(partial, command);
  } catch (...) {
    fs::remove_all(partial, ec);
    throw;
  }
  return partial;
}

void WriteFolderAtomically(const fs::path& out_path, const std::string& command,
                           const std::function<void(const fs::path& partial)>& fill) {
  const fs::path out = NormalizePath(out_path);
  const fs::path partial = MakePartialFolder(out, command);
  std::error_code ec;
  try {
    fill(partial);
    ReplaceFolder(partial, out);
  } catch (...) {
    fs::remove_all(partial, ec);
    throw;
  }
}

std::string ReadTextFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  WHVS_CHECK(in.good(), path.string(), ": cannot open file for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  WHVS_CHECK(!in.bad(), path.string(), ": read failed");
  return ss.str();
}

}  // namespace whvs
