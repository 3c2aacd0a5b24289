#include "whvs/model/weights_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include <nlohmann/json.hpp>

#include "whvs/core/error.h"
#include "whvs/model/checksum.h"
#include "whvs/model/inflate.h"

namespace whvs::model {

namespace fs = std::filesystem;

namespace {

constexpr uint32_t kLocalHeader = 0x04034b50, kCentralHeader = 0x02014b50, kEndOfCentralDirectory = 0x06054b50,
                   kZip64End = 0x06064b50, kZip64Locator = 0x07064b50;

// Little-endian reads of a zip's fields; `what` names the structure in the error when the
// field lies past the end of the file.
class Reader {
 public:
  Reader(std::string_view bytes, const std::string& path) : b_(bytes), path_(path) {}
  uint64_t U(uint64_t off, int n, const char* what) const {
    WHVS_CHECK(off <= b_.size() && uint64_t(n) <= b_.size() - off, path_, ": the zip's ", what, " (byte ", off,
               ") lies past the end of the file (", b_.size(), " bytes): the file is truncated");
    uint64_t v = 0;
    for (int i = n - 1; i >= 0; --i) v = v << 8 | static_cast<uint8_t>(b_[off + i]);
    return v;
  }
  uint32_t U16(uint64_t off, const char* what) const { return static_cast<uint32_t>(U(off, 2, what)); }
  uint32_t U32(uint64_t off, const char* what) const { return static_cast<uint32_t>(U(off, 4, what)); }
  uint64_t U64(uint64_t off, const char* what) const { return U(off, 8, what); }

 private:
  std::string_view b_;
  const std::string& path_;
};

std::string Hex32(uint32_t v) {
  char buf[11];
  std::snprintf(buf, sizeof buf, "0x%08x", v);
  return buf;
}

// Offset of the end-of-central-directory record (the last one, searched backwards over the
// largest comment a zip may carry); npos when there is none.
uint64_t FindEndOfCentralDirectory(std::string_view b) {
  if (b.size() < 22) return std::string::npos;
  const uint64_t last = b.size() - 22, first = last > 0xFFFF ? last - 0xFFFF : 0;
  for (uint64_t off = last + 1; off-- > first;) {
    if (static_cast<uint8_t>(b[off]) != 0x50 || b[off + 1] != 0x4b || b[off + 2] != 0x05 || b[off + 3] != 0x06)
      continue;
    const uint64_t comment = static_cast<uint8_t>(b[off + 20]) | static_cast<uint8_t>(b[off + 21]) << 8;
    if (off + 22 + comment == b.size()) return off;
  }
  return std::string::npos;
}

}  // namespace

std::vector<ZipEntry> ReadZipEntries(std::string_view bytes, const std::string& path) {
  const Reader r(bytes, path);
  const uint64_t eocd = FindEndOfCentralDirectory(bytes);
  WHVS_CHECK(eocd != std::string::npos, path, ": not a complete zip archive (", bytes.size(),
             " bytes, no end-of-central-directory record at the end): the file is truncated or not a torch::save file");
  uint64_t count = r.U16(eocd + 10, "end of central directory");
  uint64_t cd_size = r.U32(eocd + 12, "end of central directory");
  uint64_t cd_offset = r.U32(eocd + 16, "end of central directory");
  // Zip64 (torch::save writes it): the locator just before the record points to the zip64
  // end of central directory, whose 64-bit fields replace the 16/32-bit ones.
  if (eocd >= 20 && r.U32(eocd - 20, "zip64 locator") == kZip64Locator) {
    const uint64_t z = r.U64(eocd - 20 + 8, "zip64 locator");
    WHVS_CHECK(z + 56 <= eocd && r.U32(z, "zip64 end of central directory") == kZip64End, path,
               ": the zip64 end-of-central-directory record (byte ", z, ") is missing or damaged");
    count = r.U64(z + 32, "zip64 end of central directory");
    cd_size = r.U64(z + 40, "zip64 end of central directory");
    cd_offset = r.U64(z + 48, "zip64 end of central directory");
  } else {
    WHVS_CHECK(count != 0xFFFF && cd_size != 0xFFFFFFFF && cd_offset != 0xFFFFFFFF, path,
               ": a zip64 archive without its zip64 locator: the file is damaged");
  }
  WHVS_CHECK(cd_offset <= eocd && cd_size <= eocd - cd_offset, path, ": the zip's central directory (", cd_size,
             " bytes at byte ", cd_offset, ") does not end before its end record (byte ", eocd,
             "): the file is truncated or damaged");
  std::vector<ZipEntry> entries;
  entries.reserve(static_cast<size_t>(std::min<uint64_t>(count, 1 << 20)));
  uint64_t p = cd_offset;
  const uint64_t cd_end = cd_offset + cd_size;
  for (uint64_t i = 0; i < count; ++i) {
    WHVS_CHECK(p + 46 <= cd_end && r.U32(p, "central directory") == kCentralHeader, path,
               ": the zip's central directory entry ", i + 1, " of ", count, " (byte ", p,
               ") is missing or damaged");
    const uint32_t flags = r.U16(p + 8, "central directory"), method = r.U16(p + 10, "central directory");
    ZipEntry e;
    e.crc32 = r.U32(p + 16, "central directory");
    uint64_t csize = r.U32(p + 20, "central directory"), usize = r.U32(p + 24, "central directory");
    const uint32_t name_len = r.U16(p + 28, "central directory"), extra_len = r.U16(p + 30, "central directory"),
                   comment_len = r.U16(p + 32, "central directory");
    uint64_t local = r.U32(p + 42, "central directory");
    WHVS_CHECK(p + 46 + name_len + extra_len + comment_len <= cd_end, path, ": the zip's central directory entry ",
               i + 1, " (byte ", p, ") runs past the directory's end: the file is damaged");
    e.name = std::string(bytes.substr(p + 46, name_len));
    // Zip64 extended information (header 0x0001): the 64-bit values of the fields set to all ones, in order.
    for (uint64_t x = p + 46 + name_len, x_end = x + extra_len; x + 4 <= x_end;) {
      const uint32_t id = r.U16(x, "extra field"), len = r.U16(x + 2, "extra field");
      uint64_t f = x + 4;
      if (id == 0x0001) {
        if (usize == 0xFFFFFFFF && f + 8 <= x + 4 + len) usize = r.U64(f, "zip64 extra field"), f += 8;
        if (csize == 0xFFFFFFFF && f + 8 <= x + 4 + len) csize = r.U64(f, "zip64 extra field"), f += 8;
        if (local == 0xFFFFFFFF && f + 8 <= x + 4 + len) local = r.U64(f, "zip64 extra field"), f += 8;
      }
      x += 4 + len;
    }
    p += 46 + name_len + extra_len + comment_len;
    WHVS_CHECK(!(flags & 1), path, ": zip entry ", e.name, " is encrypted: not a torch::save file");
    WHVS_CHECK(method == 0 || method == 8, path, ": zip entry ", e.name, " is stored with compression method ",
               method, "; torch::save stores its entries uncompressed (method 0) or deflated (8): not a torch::save file");
    WHVS_CHECK(method != 0 || csize == usize, path, ": zip entry ", e.name, ": stored size ", csize,
               " differs from its size ", usize, " although it is uncompressed: the file is damaged");
    e.method = method;
    // The data follow the local header, whose name and extra field (torch pads the data to
    // 64-byte alignment there) may differ in length from the central directory's.
    WHVS_CHECK(local < cd_offset && r.U32(local, "local header") == kLocalHeader, path, ": zip entry ", e.name,
               ": no local header at byte ", local, ": the file is damaged");
    const uint32_t local_name = r.U16(local + 26, "local header"), local_extra = r.U16(local + 28, "local header");
    WHVS_CHECK(local + 30 + local_name <= bytes.size() && bytes.compare(local + 30, local_name, e.name) == 0, path,
               ": zip entry ", e.name, ": its local header (byte ", local, ") names another entry: the file is damaged");
    e.data_offset = local + 30 + local_name + local_extra;
    e.stored_size = csize;
    e.size = usize;
    WHVS_CHECK(e.data_offset <= cd_offset && e.stored_size <= cd_offset - e.data_offset, path, ": zip entry ",
               e.name, ": its ", e.stored_size, " bytes at byte ", e.data_offset,
               " run into the central directory: the file is damaged");
    entries.push_back(std::move(e));
  }
  return entries;
}

void VerifyZipChecksums(std::string_view bytes, const std::string& path) {
  std::string decoded, why;
  for (const ZipEntry& e : ReadZipEntries(bytes, path)) {
    const char* data = bytes.data() + e.data_offset;
    if (e.method == 8) {
      WHVS_CHECK(Inflate(data, e.stored_size, e.size, &decoded, &why), path, ": zip entry ", e.name,
                 " (deflated, ", e.stored_size, " bytes at byte ", e.data_offset, ") cannot be decoded: ", why,
                 ": the file is damaged");
      data = decoded.data();
    }
    const uint32_t crc = Crc32(data, e.size);
    WHVS_CHECK(crc == e.crc32, path, ": checksum mismatch in zip entry ", e.name, " (CRC-32 of its ", e.size,
               " bytes at byte ", e.data_offset, " is ", Hex32(crc), ", the zip records ", Hex32(e.crc32),
               "): the file is damaged");
  }
}

std::string WeightsRecordPath(const std::string& path) { return fs::path(path).replace_extension(".json").string(); }

void VerifyWeightsRecord(std::string_view bytes, const std::string& path) {
  const std::string record = WeightsRecordPath(path);
  if (record == path || !fs::is_regular_file(record)) return;
  std::ifstream in(record, std::ios::binary);
  WHVS_CHECK(in.good(), record, ": cannot open the record of ", path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    WHVS_THROW(record, ": the record of ", path, " is not valid JSON (", e.what(), ")");
  }
  if (!j.is_object() || !j.contains("md5")) return;  // not a checksum record
  const auto& md5 = j["md5"];
  std::string want = md5.is_string() ? md5.get<std::string>() : "";
  WHVS_CHECK(want.size() == 32 && std::all_of(want.begin(), want.end(),
                                              [](char c) { return std::isxdigit(static_cast<unsigned char>(c)) != 0; }),
             record, ": field md5: expected 32 hex digits, got ", md5.dump());
  if (j.contains("bytes")) {
    const auto& n = j["bytes"];
    WHVS_CHECK(n.is_number_unsigned() || (n.is_number_integer() && n.get<int64_t>() >= 0), record,
               ": field bytes: expected a byte count, got ", n.dump());
    WHVS_CHECK(n.get<uint64_t>() == bytes.size(), path, ": size mismatch (", bytes.size(), " bytes, the record ",
               record, " says ", n.get<uint64_t>(), "): the weights are damaged or not the ones recorded");
  }
  std::transform(want.begin(), want.end(), want.begin(), [](unsigned char c) { return std::tolower(c); });
  const std::string got = Md5Hex(bytes.data(), bytes.size());
  WHVS_CHECK(got == want, path, ": checksum mismatch (md5 ", got, ", the record ", record, " says ", want,
             "): the weights are damaged or not the ones recorded");
}

MappedFile::MappedFile(const std::string& path) {
  std::error_code ec;
  WHVS_CHECK(fs::exists(path, ec), path, ": file not found");
  WHVS_CHECK(fs::is_regular_file(path, ec), path, ": not a regular file");
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  WHVS_CHECK(fd >= 0, path, ": cannot open for reading: ", std::strerror(errno));
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const int err = errno;
    ::close(fd);
    WHVS_THROW(path, ": cannot read its size: ", std::strerror(err));
  }
  size_ = static_cast<size_t>(st.st_size);
  if (size_ > 0) {
    void* p = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd, 0);
    const int err = errno;
    ::close(fd);
    WHVS_CHECK(p != MAP_FAILED, path, ": cannot map for reading: ", std::strerror(err));
    data_ = p;
  } else {
    ::close(fd);
  }
}

MappedFile::~MappedFile() {
  if (data_) ::munmap(data_, size_);
}

MappedFile::MappedFile(MappedFile&& other) noexcept : data_(other.data_), size_(other.size_) {
  other.data_ = nullptr;
  other.size_ = 0;
}

MappedFile& MappedFile::operator=(MappedFile&& other) noexcept {
  if (this != &other) {
    if (data_) ::munmap(data_, size_);
    data_ = other.data_;
    size_ = other.size_;
    other.data_ = nullptr;
    other.size_ = 0;
  }
  return *this;
}

MappedFile OpenVerifiedTorchFile(const std::string& path) {
  MappedFile file(path);
  VerifyWeightsRecord(file.view(), path);
  VerifyZipChecksums(file.view(), path);
  return file;
}

}  // namespace whvs::model
