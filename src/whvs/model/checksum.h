// Checksums for verifying weights files (weights_file.h): the zip CRC-32 (ISO 3309, the
// polynomial 0xEDB88320 reflected, as zip and PNG use it) and MD5 (RFC 1321), which the record
// beside a shipped model (models/whvsnet.json, field "md5") holds. Self-contained: no library
// beyond the standard one.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

namespace whvs::model {

// CRC-32 of `n` bytes; pass the previous result as `crc` to continue over several pieces
// (Crc32(b, m, Crc32(a, n)) == CRC-32 of a followed by b). Crc32("123456789") = 0xCBF43926.
uint32_t Crc32(const void* data, size_t n, uint32_t crc = 0);

// Incremental MD5: Update() any number of times, then Hex() (32 lower-case hex digits).
class Md5 {
 public:
  Md5();
  void Update(const void* data, size_t n);
  // The digest of everything updated so far (the object is spent afterwards).
  std::string Hex();

 private:
  void Block(const uint8_t* p);
  std::array<uint32_t, 4> state_;
  std::array<uint8_t, 64> buffer_{};
  uint64_t length_ = 0;  // bytes
};

// MD5 of `n` bytes as 32 lower-case hex digits.
std::string Md5Hex(const void* data, size_t n);

}  // namespace whvs::model
