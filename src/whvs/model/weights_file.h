// Verified reading of torch::save files (WHVS-Net weights, trainer checkpoints).
//
// libtorch's zip reader does not check the CRC-32s its archives record, so a file damaged
// inside a tensor's bytes (the zip's directories intact) loads without complaint and gives
// wrong numbers. OpenVerifiedTorchFile maps the whole file and, before anything uses it:
//   1. when a record <stem>.json lies beside the file (models/whvsnet.pt ->
//      models/whvsnet.json) and holds "md5" (and "bytes"), checks the file's size and MD5
//      against it, so that weights other than the recorded ones are refused too;
//   2. always walks the zip (end of central directory, zip64 when present, every central
//      directory entry and its local header) and checks each entry's CRC-32. torch::save
//      stores the tensors uncompressed (method 0) and deflates some TorchScript code entries
//      (method 8, decoded by inflate.h to check them); any other method is refused.
// Every failure is a whvs::Error whose message begins with the file's path. Cost, measured on
// the shipped 12 MB models/whvsnet.pt (one core, CPU time): MD5 25 ms, zip walk + CRC-32 6 ms,
// ~40 ms in all with the mapping's page faults; LoadWhvsNet takes 150-220 ms with it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace whvs::model {

// One entry of a zip archive: its name, where its data lie in the file, how they are stored,
// and the CRC-32 the central directory records for their decoded bytes.
struct ZipEntry {
  std::string name;
  uint64_t data_offset = 0;  // the stored bytes (compressed with method 8)
  uint64_t stored_size = 0;  // bytes at data_offset
  uint64_t size = 0;         // decoded bytes (= stored_size with method 0)
  uint32_t method = 0;       // 0 stored, 8 deflate
  uint32_t crc32 = 0;
};

// The entries of the zip archive `bytes` (the contents of `path`, which names it in errors),
// in central-directory order; checks the structure but not the CRC-32s.
std::vector<ZipEntry> ReadZipEntries(std::string_view bytes, const std::string& path);

// Checks every entry's CRC-32 (the structure too, as ReadZipEntries).
void VerifyZipChecksums(std::string_view bytes, const std::string& path);

// The record beside `path`: the same name with the extension .json.
std::string WeightsRecordPath(const std::string& path);

// When the record beside `path` exists and holds "md5", checks "bytes" (when present) and
// "md5" against `bytes`. A record without "md5" (or no record) checks nothing.
void VerifyWeightsRecord(std::string_view bytes, const std::string& path);

// A whole file mapped read-only (empty files included); movable, unmapped when destroyed.
class MappedFile {
 public:
  // Throws whvs::Error naming `path` when it is missing, not a regular file or unreadable.
  explicit MappedFile(const std::string& path);
  ~MappedFile();
  MappedFile(MappedFile&& other) noexcept;
  MappedFile& operator=(MappedFile&& other) noexcept;
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  const char* data() const { return static_cast<const char*>(data_); }
  size_t size() const { return size_; }
  std::string_view view() const { return {data(), size_}; }

 private:
  void* data_ = nullptr;
  size_t size_ = 0;
};

// Maps `path` and verifies it (record, then CRC-32s); the caller loads the mapping (torch's
// load_from(data, size)), so that what is loaded is what was verified.
MappedFile OpenVerifiedTorchFile(const std::string& path);

}  // namespace whvs::model
