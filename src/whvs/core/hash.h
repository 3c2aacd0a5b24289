// FNV-1a (64 bit) of bytes and of a file's content: the checksums of WHVS's run records and
// the content identity of input files (weights, masks, calibration).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "whvs/core/error.h"

namespace whvs {

// FNV-1a, 64 bit.
inline uint64_t Fnv1a64(const void* data, size_t n, uint64_t h = 1469598103934665603ull) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
  return h;
}

// The hash of a file's bytes (throws whvs::Error naming the file when it cannot be read).
inline uint64_t HashFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  WHVS_CHECK(in.good(), path.string(), ": cannot open file for reading");
  uint64_t h = 1469598103934665603ull;
  std::vector<char> buf(1 << 16);
  while (in) {
    in.read(buf.data(), std::streamsize(buf.size()));
    h = Fnv1a64(buf.data(), size_t(in.gcount()), h);
  }
  return h;
}

// A hash as 16 lower-case hex digits.
inline std::string HashHex(uint64_t h) {
  char s[24];
  std::snprintf(s, sizeof(s), "%016llx", static_cast<unsigned long long>(h));
  return s;
}

}  // namespace whvs
