#include "whvs/io/netcdf.h"

#include <netcdf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <mutex>
#include <system_error>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"

namespace whvs {
namespace {

// HDF5 (serial build) is not thread-safe: all netCDF calls go through this lock.
std::recursive_mutex& NcMutex() {
  static std::recursive_mutex mutex;
  return mutex;
}
using Lock = std::lock_guard<std::recursive_mutex>;

nc_type ToNcType(NcType type) {
  switch (type) {
    case NcType::kFloat:
      return NC_FLOAT;
    case NcType::kDouble:
      return NC_DOUBLE;
    case NcType::kInt:
      return NC_INT;
    case NcType::kUByte:
      return NC_UBYTE;
    case NcType::kUInt:
      return NC_UINT;
    case NcType::kUInt64:
      return NC_UINT64;
  }
  WHVS_THROW("NcType: invalid value ", static_cast<int>(type));
}

std::string Quoted(const std::string& kind, const std::string& name) {
  return kind + " '" + name + "'";
}

std::string AttWhat(const std::string& var, const std::string& name) {
  if (var.empty()) return Quoted("global attribute", name);
  if (var.back() == '/') return Quoted("attribute", name) + " of " + Quoted("group", var.substr(0, var.size() - 1));
  return Quoted("attribute", name) + " of " + Quoted("variable", var);
}

size_t Product(const std::vector<size_t>& v) {
  size_t p = 1;
  for (size_t x : v) p *= x;
  return p;
}

// Typed dispatch onto the netCDF C API.
int PutVara(int ncid, int varid, const size_t* s, const size_t* c, const float* d) {
  return nc_put_vara_float(ncid, varid, s, c, d);
}
int PutVara(int ncid, int varid, const size_t* s, const size_t* c, const double* d) {
  return nc_put_vara_double(ncid, varid, s, c, d);
}
int PutVara(int ncid, int varid, const size_t* s, const size_t* c, const int* d) {
  return nc_put_vara_int(ncid, varid, s, c, d);
}
int PutVara(int ncid, int varid, const size_t* s, const size_t* c, const uint8_t* d) {
  return nc_put_vara_uchar(ncid, varid, s, c, d);
}
int PutVar(int ncid, int varid, const float* d) { return nc_put_var_float(ncid, varid, d); }
int PutVar(int ncid, int varid, const double* d) { return nc_put_var_double(ncid, varid, d); }
int PutVar(int ncid, int varid, const int* d) { return nc_put_var_int(ncid, varid, d); }
int PutVar(int ncid, int varid, const uint8_t* d) { return nc_put_var_uchar(ncid, varid, d); }

int GetVar(int ncid, int varid, double* d) { return nc_get_var_double(ncid, varid, d); }
int GetVar(int ncid, int varid, float* d) { return nc_get_var_float(ncid, varid, d); }
int GetVar(int ncid, int varid, int* d) { return nc_get_var_int(ncid, varid, d); }
int GetVara(int ncid, int varid, const size_t* s, const size_t* c, double* d) {
  return nc_get_vara_double(ncid, varid, s, c, d);
}
int GetVara(int ncid, int varid, const size_t* s, const size_t* c, float* d) {
  return nc_get_vara_float(ncid, varid, s, c, d);
}

// "meta/intr0" -> group "meta", leaf "intr0"; "intr0" -> group "", leaf "intr0";
// "meta/" -> group "meta", leaf "" (the group itself).
void SplitPath(const std::string& qualified, std::string* group, std::string* leaf) {
  const size_t slash = qualified.rfind('/');
  if (slash == std::string::npos) {
    group->clear();
    *leaf = qualified;
  } else {
    *group = qualified.substr(0, slash);
    *leaf = qualified.substr(slash + 1);
  }
  while (!group->empty() && group->front() == '/') group->erase(0, 1);
}

// The id of group `group` ("a/b", "" = root) below `root`, or a netCDF status < 0.
int FindGroup(int root, const std::string& group, int* grpid) {
  int g = root;
  size_t begin = 0;
  while (begin < group.size()) {
    size_t end = group.find('/', begin);
    if (end == std::string::npos) end = group.size();
    const std::string part = group.substr(begin, end - begin);
    if (!part.empty()) {
      int child = -1;
      const int status = nc_inq_ncid(g, part.c_str(), &child);
      if (status != NC_NOERR) return status;
      g = child;
    }
    begin = end + 1;
  }
  *grpid = g;
  return NC_NOERR;
}

std::string TypeName(nc_type type) {
  switch (type) {
    case NC_BYTE: return "byte";
    case NC_CHAR: return "char";
    case NC_SHORT: return "short";
    case NC_INT: return "int";
    case NC_FLOAT: return "float";
    case NC_DOUBLE: return "double";
    case NC_UBYTE: return "ubyte";
    case NC_USHORT: return "ushort";
    case NC_UINT: return "uint";
    case NC_INT64: return "int64";
    case NC_UINT64: return "uint64";
    case NC_STRING: return "string";
    default: return "user";
  }
}

// ---- File size against the header ------------------------------------------------------
//
// nc_open accepts a classic file cut short and reads the missing data as fill values or
// whatever the buffer held, with no error. The header says how large the file must be, so
// it is parsed here first (format: https://docs.unidata.ucar.edu/netcdf-c/current/
// file_format_specifications.html) and a short file rejected before nc_open sees it.

// Sequential reads from the start of a file (big-endian for the classic formats, little-endian
// for HDF5), with the number of bytes read so far.
class HeaderBytes {
 public:
  HeaderBytes(const std::filesystem::path& path, uint64_t file_size)
      : in_(path, std::ios::binary), path_(path.string()), size_(file_size) {
    WHVS_CHECK(in_.good(), path_, ": cannot open for reading");
  }

  uint64_t pos() const { return pos_; }
  uint64_t size() const { return size_; }
  uint64_t remaining() const { return size_ - pos_; }

  // Reads n bytes into `out` (or skips them when out is null).
  void Read(uint64_t n, unsigned char* out, const char* what) {
    if (n > remaining()) {
      WHVS_THROW(path_, ": truncated NetCDF file (", size_, " bytes, the header is cut off in ", what,
                 " at byte ", size_, ")");
    }
    if (out != nullptr) {
      in_.read(reinterpret_cast<char*>(out), static_cast<std::streamsize>(n));
    } else {
      in_.seekg(static_cast<std::streamoff>(n), std::ios::cur);
    }
    WHVS_CHECK(in_.good(), path_, ": error while reading the NetCDF header");
    pos_ += n;
  }
  uint64_t Unsigned(int bytes, const char* what) {
    unsigned char b[8] = {};
    Read(static_cast<uint64_t>(bytes), b, what);
    uint64_t v = 0;
    for (int i = 0; i < bytes; ++i) v = (v << 8) | b[i];
    return v;
  }
  // A little-endian value (HDF5).
  uint64_t LittleUnsigned(int bytes, const char* what) {
    unsigned char b[8] = {};
    Read(static_cast<uint64_t>(bytes), b, what);
    uint64_t v = 0;
    for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | b[i];
    return v;
  }
  uint64_t NonNegative64(const char* what) {
    const uint64_t v = Unsigned(8, what);
    if (v > 0x7FFFFFFFFFFFFFFFull) Malformed(std::string(what) + " is negative");
    return v;
  }

  [[noreturn]] void Malformed(const std::string& what) const {
    WHVS_THROW(path_, ": malformed NetCDF header (", what, ", byte ", pos_, ")");
  }

 private:
  std::ifstream in_;
  std::string path_;
  uint64_t size_ = 0;
  uint64_t pos_ = 0;
};

// a * b + c, or false on overflow past 2^63.
bool MulAdd(uint64_t a, uint64_t b, uint64_t c, uint64_t* out) {
  const unsigned __int128 r = static_cast<unsigned __int128>(a) * b + c;
  if (r > static_cast<unsigned __int128>(0x7FFFFFFFFFFFFFFFull)) return false;
  *out = static_cast<uint64_t>(r);
  return true;
}

uint64_t PadTo4(uint64_t n) { return (n + 3) / 4 * 4; }

// The number of bytes of one value of a classic nc_type, 0 for an unknown type.
uint64_t ClassicTypeSize(uint64_t type, int version) {
  static const uint64_t sizes[] = {0, 1, 1, 2, 4, 4, 8, 1, 2, 4, 8, 8};  // NC_BYTE .. NC_UINT64
  if (type < 1 || type > 11) return 0;
  if (type > 6 && version != 5) return 0;  // the unsigned and 64-bit types are CDF-5 only
  return sizes[type];
}

// Where the data the header of a classic file (CDF-1, CDF-2, CDF-5) describes end: for
// fixed-size variables begin + their size, for record variables begin + (numrecs - 1) *
// recsize + their size in one record (recsize = the sum of the record variables' padded
// sizes, unpadded when there is only one record variable). Padding after the last value is
// not required. Throws for a header that is cut off or malformed.
uint64_t ClassicDataEnd(HeaderBytes& h, int version) {
  const bool cdf5 = version == 5;
  // Counts and lengths: 32-bit in CDF-1/2 (read unsigned, as the netCDF library does), 64-bit
  // non-negative in CDF-5.
  auto count = [&](const char* what) { return cdf5 ? h.NonNegative64(what) : h.Unsigned(4, what); };
  const uint64_t numrecs_raw = cdf5 ? h.Unsigned(8, "numrecs") : h.Unsigned(4, "numrecs");
  const bool streaming = numrecs_raw == (cdf5 ? ~0ull : 0xFFFFFFFFull);
  if (!streaming && numrecs_raw > 0x7FFFFFFFFFFFFFFFull) h.Malformed("numrecs is negative");
  const uint64_t numrecs = streaming ? 0 : numrecs_raw;

  // A list: tag (0 = absent, or the expected tag) and element count.
  auto list = [&](uint32_t tag, const char* what, uint64_t min_element_bytes) {
    const uint64_t t = h.Unsigned(4, what);
    const uint64_t n = count(what);
    if (t == 0) {
      if (n != 0) h.Malformed(std::string("absent ") + what + " with a non-zero count");
      return uint64_t{0};
    }
    if (t != tag) h.Malformed(std::string("expected the tag of the ") + what);
    // More elements than the rest of the file can hold: the header is cut off (or corrupt).
    if (n > h.remaining() / min_element_bytes) h.Read(h.remaining() + 1, nullptr, what);
    return n;
  };
  const uint64_t count_bytes = cdf5 ? 8 : 4;
  auto name = [&](const char* what) {
    const uint64_t len = count(what);
    if (len == 0) h.Malformed(std::string("empty ") + what);
    h.Read(PadTo4(len), nullptr, what);
  };
  // An attribute list (global or a variable's): name, nc_type, nelems, padded values.
  auto attributes = [&](const char* what) {
    const uint64_t n = list(0x0C, what, count_bytes + 4 + 4 + count_bytes);
    for (uint64_t i = 0; i < n; ++i) {
      name("an attribute name");
      const uint64_t type = h.Unsigned(4, "an attribute type");
      const uint64_t type_size = ClassicTypeSize(type, version);
      if (type_size == 0) h.Malformed("unknown attribute type " + std::to_string(type));
      const uint64_t nelems = count("an attribute length");
      uint64_t bytes = 0;
      if (!MulAdd(nelems, type_size, 0, &bytes)) h.Malformed("attribute too large");
      h.Read(PadTo4(bytes), nullptr, "attribute values");
    }
  };

  // Dimensions (length 0 = the record dimension, at most one).
  const uint64_t ndims = list(0x0A, "dimension list", count_bytes + 4 + count_bytes);
  std::vector<uint64_t> dim_len(ndims);
  int record_dim = -1;
  for (uint64_t i = 0; i < ndims; ++i) {
    name("a dimension name");
    dim_len[i] = count("a dimension length");
    if (dim_len[i] == 0) {
      if (record_dim >= 0) h.Malformed("two record dimensions");
      record_dim = static_cast<int>(i);
    }
  }
  attributes("global attribute list");

  struct Var {
    bool record = false;
    uint64_t bytes = 0;  // unpadded size of the whole variable, or of one record
    uint64_t begin = 0;
  };
  const uint64_t nvars = list(0x0B, "variable list", count_bytes + 4 + count_bytes + 4 + 4 + 4 + 4 + 4);
  std::vector<Var> vars(nvars);
  for (uint64_t v = 0; v < nvars; ++v) {
    name("a variable name");
    const uint64_t rank = count("a variable's number of dimensions");
    if (rank > h.remaining() / count_bytes) h.Read(h.remaining() + 1, nullptr, "a variable's dimension ids");
    uint64_t elements = 1;
    for (uint64_t k = 0; k < rank; ++k) {
      const uint64_t id = count("a variable's dimension id");
      if (id >= ndims) h.Malformed("dimension id " + std::to_string(id) + " of a variable is not defined");
      if (static_cast<int>(id) == record_dim) {
        if (k != 0) h.Malformed("the record dimension is not a variable's first dimension");
        vars[v].record = true;
        continue;
      }
      if (!MulAdd(elements, dim_len[id], 0, &elements)) h.Malformed("a variable's size overflows");
    }
    attributes("variable attribute list");
    const uint64_t type = h.Unsigned(4, "a variable type");
    const uint64_t type_size = ClassicTypeSize(type, version);
    if (type_size == 0) h.Malformed("unknown variable type " + std::to_string(type));
    if (!MulAdd(elements, type_size, 0, &vars[v].bytes)) h.Malformed("a variable's size overflows");
    count("a variable's vsize");  // redundant (and clipped for large variables): recomputed above
    vars[v].begin = version == 1 ? h.Unsigned(4, "a variable's begin") : h.NonNegative64("a variable's begin");
  }

  uint64_t end = h.pos();  // the header itself
  uint64_t recsize = 0, nrecvars = 0;
  for (const Var& var : vars) {
    if (!var.record) continue;
    ++nrecvars;
    recsize += PadTo4(var.bytes);
  }
  if (nrecvars == 1) {
    for (const Var& var : vars) {
      if (var.record) recsize = var.bytes;
    }
  }
  for (const Var& var : vars) {
    if (var.bytes == 0) continue;
    uint64_t var_end = 0;
    if (!var.record) {
      if (!MulAdd(1, var.begin, var.bytes, &var_end)) h.Malformed("a variable's end overflows");
    } else {
      if (numrecs == 0) continue;
      if (!MulAdd(numrecs - 1, recsize, var.begin, &var_end) || !MulAdd(1, var_end, var.bytes, &var_end))
        h.Malformed("the record data end overflows");
    }
    end = std::max(end, var_end);
  }
  return end;
}

// The end of file address recorded in the superblock of an HDF5 file (netCDF-4; fields
// little-endian), or 0 when the superblock version is not one of 0..3 or no address is
// recorded. HDF5 itself refuses a file shorter than that; the check here names the sizes.
uint64_t Hdf5StoredEnd(HeaderBytes& h) {
  h.Read(8, nullptr, "the HDF5 signature");
  const uint64_t version = h.LittleUnsigned(1, "the HDF5 superblock version");
  uint64_t offset_size = 0;
  if (version == 0 || version == 1) {
    h.Read(4, nullptr, "the HDF5 superblock");
    offset_size = h.LittleUnsigned(1, "the HDF5 superblock");
    h.Read(2 + 2 + 2 + 4 + (version == 1 ? 4 : 0), nullptr, "the HDF5 superblock");
  } else if (version == 2 || version == 3) {
    offset_size = h.LittleUnsigned(1, "the HDF5 superblock");
    h.Read(2, nullptr, "the HDF5 superblock");
  } else {
    return 0;
  }
  if (offset_size != 2 && offset_size != 4 && offset_size != 8) h.Malformed("HDF5 size of offsets");
  auto address = [&]() {
    const uint64_t a = h.LittleUnsigned(static_cast<int>(offset_size), "the HDF5 superblock");
    return a;
  };
  const uint64_t base = address();
  if (version <= 1) address();  // free-space info address
  else address();               // superblock extension address
  const uint64_t eof = address();
  const uint64_t undefined = offset_size == 8 ? ~0ull : (1ull << (8 * offset_size)) - 1;
  if (eof == undefined) return 0;  // not recorded
  uint64_t end = 0;
  if (!MulAdd(1, base, eof, &end)) h.Malformed("HDF5 end of file address");
  return end;
}

// Throws "<file>: truncated NetCDF file (N bytes, the header needs M)" when the file is
// shorter than its header says. Files that are neither classic nor HDF5 are left to nc_open.
void CheckNetcdfFileSize(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return;
  const uint64_t size = std::filesystem::file_size(path, ec);
  if (ec || size < 4) return;
  unsigned char magic[8] = {};
  {
    std::ifstream in(path, std::ios::binary);
    in.read(reinterpret_cast<char*>(magic), static_cast<std::streamsize>(std::min<uint64_t>(size, 8)));
    if (!in) return;
  }
  HeaderBytes h(path, size);
  uint64_t needed = 0;
  if (magic[0] == 'C' && magic[1] == 'D' && magic[2] == 'F' && (magic[3] == 1 || magic[3] == 2 || magic[3] == 5)) {
    h.Read(4, nullptr, "the magic number");
    needed = ClassicDataEnd(h, magic[3]);
  } else if (size >= 8 && std::memcmp(magic, "\x89HDF\r\n\x1a\n", 8) == 0) {
    needed = Hdf5StoredEnd(h);
  } else {
    return;
  }
  WHVS_CHECK(size >= needed, path.string(), ": truncated NetCDF file (", size, " bytes, the header needs ",
             needed, ")");
}

}  // namespace

// Resolves a (possibly group-qualified) name to its group id (and, for variables, varid).
static int NcGroupId(int root, const std::filesystem::path& file, const std::string& group) {
  int g = -1;
  const int status = FindGroup(root, group, &g);
  if (status != NC_NOERR) {
    WHVS_THROW(file.string(), ": no ", Quoted("group", group), " (", nc_strerror(status), ")");
  }
  return g;
}

static NcRef NcVar(int root, const std::filesystem::path& file, const std::string& var) {
  std::string group, leaf;
  SplitPath(var, &group, &leaf);
  NcRef ref;
  ref.grp = NcGroupId(root, file, group);
  const int status = nc_inq_varid(ref.grp, leaf.c_str(), &ref.id);
  if (status != NC_NOERR) {
    WHVS_THROW(file.string(), ": no ", Quoted("variable", var), " (", nc_strerror(status), ")");
  }
  return ref;
}

static NcRef NcAtt(int root, const std::filesystem::path& file, const std::string& var) {
  if (var.empty()) return {root, NC_GLOBAL};
  if (var.back() == '/') return {NcGroupId(root, file, var.substr(0, var.size() - 1)), NC_GLOBAL};
  return NcVar(root, file, var);
}

// ============================================================================================
// NetcdfWriter
// ============================================================================================

NetcdfWriter::NetcdfWriter(const std::filesystem::path& path)
    : path_(path), tmp_(TemporaryPathFor(path)) {
  Lock lock(NcMutex());
  const int status = nc_create(tmp_.c_str(), NC_NETCDF4 | NC_CLOBBER, &ncid_);
  if (status != NC_NOERR) {
    std::error_code ec;
    std::filesystem::remove(tmp_, ec);
    WHVS_THROW(path_.string(), ": cannot create NetCDF file (temporary ", tmp_.string(),
               "): ", nc_strerror(status));
  }
}

NetcdfWriter::~NetcdfWriter() {
  if (state_ == State::kClosed) return;
  Lock lock(NcMutex());
  // Discarded unfinished: nc_abort, not nc_close, which flushes first and, on a full disk,
  // fails with the file left open in HDF5 (then closed again, and crashing, at exit).
  nc_abort(ncid_);
  std::error_code ec;
  std::filesystem::remove(tmp_, ec);
}

namespace {
// What a failed write most often means: HDF5 reports a full disk as a plain "HDF error".
std::string WriteFailureHint(int status) {
  return status == NC_EHDFERR || status == NC_EIO ? " (is the disk full or the folder not writable?)" : "";
}
}  // namespace

void NetcdfWriter::Check(int status, const std::string& op, const std::string& what) const {
  if (status != NC_NOERR) {
    WHVS_THROW(path_.string(), ": ", op, " ", what, ": ", nc_strerror(status), WriteFailureHint(status));
  }
}

void NetcdfWriter::RequireState(State state, const std::string& op) const {
  if (state_ == state) return;
  if (state_ == State::kClosed) WHVS_THROW(path_.string(), ": ", op, " after Close()");
  if (state == State::kDefine) WHVS_THROW(path_.string(), ": ", op, " after EndDefine()");
  WHVS_THROW(path_.string(), ": ", op, " before EndDefine()");
}

NcRef NetcdfWriter::Var(const std::string& var) const { return NcVar(ncid_, path_, var); }
NcRef NetcdfWriter::Att(const std::string& var) const { return NcAtt(ncid_, path_, var); }

void NetcdfWriter::AddGroup(const std::string& path) {
  Lock lock(NcMutex());
  RequireState(State::kDefine, "AddGroup");
  std::string parent, leaf;
  SplitPath(path, &parent, &leaf);
  WHVS_CHECK(!leaf.empty(), path_.string(), ": AddGroup: empty group name in '", path, "'");
  const int g = NcGroupId(ncid_, path_, parent);
  int child = -1;
  Check(nc_def_grp(g, leaf.c_str(), &child), "nc_def_grp", Quoted("group", path));
}

void NetcdfWriter::AddDimension(const std::string& name, size_t size) {
  Lock lock(NcMutex());
  RequireState(State::kDefine, "AddDimension");
  int dimid = -1;
  std::string group, leaf;
  SplitPath(name, &group, &leaf);
  Check(nc_def_dim(NcGroupId(ncid_, path_, group), leaf.c_str(), size == 0 ? NC_UNLIMITED : size, &dimid),
        "nc_def_dim", Quoted("dimension", name));
}

void NetcdfWriter::AddVariable(const std::string& name, NcType type,
                               const std::vector<std::string>& dims, int deflate) {
  Lock lock(NcMutex());
  RequireState(State::kDefine, "AddVariable");
  WHVS_CHECK(deflate >= 0 && deflate <= 9, path_.string(), ": ", Quoted("variable", name),
             ": deflate level must be in 0..9, got ", deflate);
  std::string group, leaf;
  SplitPath(name, &group, &leaf);
  const int g = NcGroupId(ncid_, path_, group);
  std::vector<int> dimids;
  for (const auto& d : dims) {
    int dimid = -1;  // netCDF-4 finds dimensions of the group and of its ancestors
    const int status = nc_inq_dimid(g, d.c_str(), &dimid);
    if (status != NC_NOERR) {
      WHVS_THROW(path_.string(), ": ", Quoted("variable", name), ": unknown ",
                 Quoted("dimension", d), " (", nc_strerror(status), ")");
    }
    dimids.push_back(dimid);
  }
  int varid = -1;
  Check(nc_def_var(g, leaf.c_str(), ToNcType(type), static_cast<int>(dimids.size()),
                   dimids.empty() ? nullptr : dimids.data(), &varid),
        "nc_def_var", Quoted("variable", name));
  if (deflate > 0 && !dimids.empty()) {
    Check(nc_def_var_deflate(g, varid, /*shuffle=*/1, /*deflate=*/1, deflate),
          "nc_def_var_deflate", Quoted("variable", name));
  }
}

void NetcdfWriter::SetAttribute(const std::string& var, const std::string& name,
                                const std::string& value) {
  Lock lock(NcMutex());
  WHVS_CHECK(state_ != State::kClosed, path_.string(), ": SetAttribute after Close()");
  const NcRef ref = Att(var);
  Check(nc_put_att_text(ref.grp, ref.id, name.c_str(), value.size(), value.data()),
        "nc_put_att_text", AttWhat(var, name));
}

void NetcdfWriter::SetAttribute(const std::string& var, const std::string& name, double value) {
  SetAttribute(var, name, std::vector<double>{value});
}

void NetcdfWriter::SetAttribute(const std::string& var, const std::string& name,
                                const std::vector<double>& values) {
  Lock lock(NcMutex());
  WHVS_CHECK(state_ != State::kClosed, path_.string(), ": SetAttribute after Close()");
  WHVS_CHECK(!values.empty(), path_.string(), ": ", AttWhat(var, name),
             ": a numeric attribute needs at least one value");
  if (!var.empty() && name == "_FillValue") {
    WHVS_CHECK(values.size() == 1, path_.string(), ": ", AttWhat(var, name),
               ": expected one value");
    PutFill(var, values[0]);
    return;
  }
  const NcRef ref = Att(var);
  const int varid = ref.id, g = ref.grp;
  nc_type type = NC_DOUBLE;
  // CF: these attributes must have the type of the variable they describe.
  if (!var.empty() && (name == "valid_min" || name == "valid_max" || name == "valid_range" ||
                       name == "missing_value")) {
    Check(nc_inq_vartype(g, varid, &type), "nc_inq_vartype", Quoted("variable", var));
  }
  Check(nc_put_att_double(g, varid, name.c_str(), type, values.size(), values.data()),
        "nc_put_att_double", AttWhat(var, name));
}

void NetcdfWriter::SetFillValue(const std::string& var, float value) {
  PutFill(var, static_cast<double>(value));
}

void NetcdfWriter::SetFillValue(const std::string& var, double value) { PutFill(var, value); }

void NetcdfWriter::PutFill(const std::string& var, double value) {
  Lock lock(NcMutex());
  RequireState(State::kDefine, "SetFillValue");
  const NcRef ref = Var(var);
  const int varid = ref.id, g = ref.grp;
  nc_type type = NC_NAT;
  Check(nc_inq_vartype(g, varid, &type), "nc_inq_vartype", Quoted("variable", var));
  const std::string what = Quoted("variable", var);
  int status = NC_NOERR;
  switch (type) {
    case NC_FLOAT: {
      const float v = static_cast<float>(value);
      status = nc_def_var_fill(g, varid, NC_FILL, &v);
      break;
    }
    case NC_DOUBLE:
      status = nc_def_var_fill(g, varid, NC_FILL, &value);
      break;
    case NC_INT: {
      WHVS_CHECK(std::isfinite(value) && value == std::floor(value) &&
                     value >= std::numeric_limits<int>::min() &&
                     value <= std::numeric_limits<int>::max(),
                 path_.string(), ": ", what, ": fill value ", value, " is not a 32-bit integer");
      const int v = static_cast<int>(value);
      status = nc_def_var_fill(g, varid, NC_FILL, &v);
      break;
    }
    case NC_UBYTE: {
      WHVS_CHECK(std::isfinite(value) && value == std::floor(value) && value >= 0 &&
                     value <= 255,
                 path_.string(), ": ", what, ": fill value ", value, " is not in 0..255");
      const unsigned char v = static_cast<unsigned char>(value);
      status = nc_def_var_fill(g, varid, NC_FILL, &v);
      break;
    }
    default:
      WHVS_THROW(path_.string(), ": ", what, ": unsupported type for a fill value");
  }
  Check(status, "nc_def_var_fill", what);
}

void NetcdfWriter::EndDefine() {
  Lock lock(NcMutex());
  RequireState(State::kDefine, "EndDefine");
  Check(nc_enddef(ncid_), "nc_enddef", "(leaving define mode)");
  state_ = State::kData;
}

void NetcdfWriter::WholeVariableExtent(const std::string& var, const NcRef& ref, size_t n,
                                       std::vector<size_t>* start,
                                       std::vector<size_t>* count) const {
  const std::string what = Quoted("variable", var);
  const int g = ref.grp, varid = ref.id;
  int ndims = 0;
  Check(nc_inq_varndims(g, varid, &ndims), "nc_inq_varndims", what);
  std::vector<int> dimids(ndims);
  if (ndims > 0) Check(nc_inq_vardimid(g, varid, dimids.data()), "nc_inq_vardimid", what);
  // Unlimited dimensions of the variable's group and of its ancestors.
  std::vector<int> unlim;
  for (int grp = g;;) {
    int nunlim = 0;
    Check(nc_inq_unlimdims(grp, &nunlim, nullptr), "nc_inq_unlimdims", what);
    std::vector<int> u(nunlim);
    if (nunlim > 0) Check(nc_inq_unlimdims(grp, &nunlim, u.data()), "nc_inq_unlimdims", what);
    unlim.insert(unlim.end(), u.begin(), u.end());
    int parent = -1;
    if (nc_inq_grp_parent(grp, &parent) != NC_NOERR) break;
    grp = parent;
  }

  start->assign(ndims, 0);
  count->assign(ndims, 0);
  size_t fixed = 1;
  int unlimited_index = -1;
  for (int i = 0; i < ndims; ++i) {
    bool is_unlimited = false;
    for (int u : unlim) is_unlimited = is_unlimited || (u == dimids[i]);
    if (is_unlimited) {
      WHVS_CHECK(unlimited_index < 0, path_.string(), ": ", what,
                 " has several unlimited dimensions: write it with WriteSlab()");
      unlimited_index = i;
      continue;
    }
    size_t len = 0;
    Check(nc_inq_dimlen(g, dimids[i], &len), "nc_inq_dimlen", what);
    (*count)[i] = len;
    fixed *= len;
  }
  if (unlimited_index < 0) {
    WHVS_CHECK(n == fixed, path_.string(), ": ", what, ": expected ", fixed,
               " values for the whole variable, got ", n);
  } else {
    WHVS_CHECK(fixed > 0 && n % fixed == 0, path_.string(), ": ", what, ": ", n,
               " values is not a multiple of the ", fixed,
               " values of one record along the unlimited dimension");
    (*count)[unlimited_index] = n / fixed;
  }
}

template <typename T>
void NetcdfWriter::WriteAll(const std::string& var, const std::vector<T>& data) {
  Lock lock(NcMutex());
  RequireState(State::kData, "Write");
  const NcRef ref = Var(var);
  const int varid = ref.id, g = ref.grp;
  std::vector<size_t> start, count;
  WholeVariableExtent(var, ref, data.size(), &start, &count);
  if (data.empty()) return;
  if (start.empty()) {
    Check(PutVar(g, varid, data.data()), "nc_put_var", Quoted("variable", var));
  } else {
    Check(PutVara(g, varid, start.data(), count.data(), data.data()), "nc_put_vara",
          Quoted("variable", var));
  }
}

void NetcdfWriter::Write(const std::string& var, const std::vector<float>& data) {
  WriteAll(var, data);
}
void NetcdfWriter::Write(const std::string& var, const std::vector<double>& data) {
  WriteAll(var, data);
}
void NetcdfWriter::Write(const std::string& var, const std::vector<int>& data) {
  WriteAll(var, data);
}
void NetcdfWriter::Write(const std::string& var, const std::vector<uint8_t>& data) {
  WriteAll(var, data);
}

template <typename T>
void NetcdfWriter::WriteHyperslab(const std::string& var, const std::vector<size_t>& start,
                                  const std::vector<size_t>& count, const T* data) {
  Lock lock(NcMutex());
  RequireState(State::kData, "WriteSlab");
  const NcRef ref = Var(var);
  const int varid = ref.id, g = ref.grp;
  const std::string what = Quoted("variable", var);
  int ndims = 0;
  Check(nc_inq_varndims(g, varid, &ndims), "nc_inq_varndims", what);
  WHVS_CHECK(start.size() == static_cast<size_t>(ndims) &&
                 count.size() == static_cast<size_t>(ndims),
             path_.string(), ": WriteSlab ", what, ": start/count have ", start.size(), "/",
             count.size(), " entries, the variable has ", ndims, " dimensions");
  if (Product(count) == 0) return;
  WHVS_CHECK(data != nullptr, path_.string(), ": WriteSlab ", what, ": null data");
  if (ndims == 0) {
    Check(PutVar(g, varid, data), "nc_put_var", what);
  } else {
    Check(PutVara(g, varid, start.data(), count.data(), data), "nc_put_vara", what);
  }
}

void NetcdfWriter::WriteSlab(const std::string& var, const std::vector<size_t>& start,
                             const std::vector<size_t>& count, const float* data) {
  WriteHyperslab(var, start, count, data);
}
void NetcdfWriter::WriteSlab(const std::string& var, const std::vector<size_t>& start,
                             const std::vector<size_t>& count, const double* data) {
  WriteHyperslab(var, start, count, data);
}
void NetcdfWriter::WriteSlab(const std::string& var, const std::vector<size_t>& start,
                             const std::vector<size_t>& count, const int* data) {
  WriteHyperslab(var, start, count, data);
}
void NetcdfWriter::WriteSlab(const std::string& var, const std::vector<size_t>& start,
                             const std::vector<size_t>& count, const uint8_t* data) {
  WriteHyperslab(var, start, count, data);
}

void NetcdfWriter::SetIntAttribute(const std::string& var, const std::string& name, long long value) {
  Lock lock(NcMutex());
  WHVS_CHECK(state_ != State::kClosed, path_.string(), ": SetAttribute after Close()");
  const NcRef ref = Att(var);
  Check(nc_put_att_longlong(ref.grp, ref.id, name.c_str(), NC_INT64, 1, &value), "nc_put_att_longlong",
        AttWhat(var, name));
}

void NetcdfWriter::AddVlenBytesVariable(const std::string& name, const std::string& dim) {
  Lock lock(NcMutex());
  RequireState(State::kDefine, "AddVlenBytesVariable");
  if (vlen_type_ < 0) {
    Check(nc_def_vlen(ncid_, "vlenu8", NC_UBYTE, &vlen_type_), "nc_def_vlen", Quoted("type", "vlenu8"));
  }
  std::string group, leaf;
  SplitPath(name, &group, &leaf);
  const int g = NcGroupId(ncid_, path_, group);
  int dimid = -1;
  const int status = nc_inq_dimid(g, dim.c_str(), &dimid);
  if (status != NC_NOERR) {
    WHVS_THROW(path_.string(), ": ", Quoted("variable", name), ": unknown ", Quoted("dimension", dim), " (",
               nc_strerror(status), ")");
  }
  int varid = -1;
  Check(nc_def_var(g, leaf.c_str(), vlen_type_, 1, &dimid, &varid), "nc_def_var", Quoted("variable", name));
}

void NetcdfWriter::WriteVlenBytes(const std::string& var, size_t index, const std::vector<uint8_t>& bytes) {
  Lock lock(NcMutex());
  RequireState(State::kData, "WriteVlenBytes");
  const NcRef ref = Var(var);
  nc_vlen_t v;
  v.len = bytes.size();
  v.p = const_cast<uint8_t*>(bytes.data());
  const size_t start[1] = {index}, count[1] = {1};
  Check(nc_put_vara(ref.grp, ref.id, start, count, &v), "nc_put_vara (vlen)", Quoted("variable", var));
}

void NetcdfWriter::CopyDefinitions(const NetcdfReader& src) {
  Lock lock(NcMutex());
  RequireState(State::kDefine, "CopyDefinitions");
  const int in = src.ncid_;
  const std::string from = " (copying from " + src.path().string() + ")";
  int ndims = 0, nvars = 0, natts = 0, unlimdim = -1;
  Check(nc_inq(in, &ndims, &nvars, &natts, &unlimdim), "nc_inq", from);
  std::vector<int> dimids(ndims);
  if (ndims > 0) Check(nc_inq_dimids(in, &ndims, dimids.data(), 0), "nc_inq_dimids", from);
  int nunlim = 0;
  Check(nc_inq_unlimdims(in, &nunlim, nullptr), "nc_inq_unlimdims", from);
  std::vector<int> unlim(nunlim);
  if (nunlim > 0) Check(nc_inq_unlimdims(in, &nunlim, unlim.data()), "nc_inq_unlimdims", from);
  for (int d : dimids) {
    char name[NC_MAX_NAME + 1] = {};
    size_t len = 0;
    Check(nc_inq_dim(in, d, name, &len), "nc_inq_dim", from);
    bool is_unlimited = false;
    for (int u : unlim) is_unlimited = is_unlimited || u == d;
    int out = -1;
    Check(nc_def_dim(ncid_, name, is_unlimited ? NC_UNLIMITED : len, &out), "nc_def_dim",
          Quoted("dimension", name) + from);
  }
  for (int a = 0; a < natts; ++a) {
    char name[NC_MAX_NAME + 1] = {};
    Check(nc_inq_attname(in, NC_GLOBAL, a, name), "nc_inq_attname", from);
    Check(nc_copy_att(in, NC_GLOBAL, name, ncid_, NC_GLOBAL), "nc_copy_att", AttWhat("", name) + from);
  }
  for (int v = 0; v < nvars; ++v) {
    char name[NC_MAX_NAME + 1] = {};
    nc_type type = NC_NAT;
    int vndims = 0, vnatts = 0;
    int vdims[NC_MAX_VAR_DIMS];
    Check(nc_inq_var(in, v, name, &type, &vndims, vdims, &vnatts), "nc_inq_var", from);
    const std::string what = Quoted("variable", name) + from;
    WHVS_CHECK(type > 0 && type <= NC_UINT64 && type != NC_STRING, path_.string(), ": ", what,
               ": only numeric and char variables can be copied");
    std::vector<int> out_dims(vndims);
    for (int i = 0; i < vndims; ++i) {
      char dname[NC_MAX_NAME + 1] = {};
      Check(nc_inq_dimname(in, vdims[i], dname), "nc_inq_dimname", what);
      Check(nc_inq_dimid(ncid_, dname, &out_dims[i]), "nc_inq_dimid", what);
    }
    int out = -1;
    Check(nc_def_var(ncid_, name, type, vndims, vndims > 0 ? out_dims.data() : nullptr, &out), "nc_def_var", what);
    int shuffle = 0, deflate = 0, level = 0;
    if (vndims > 0 && nc_inq_var_deflate(in, v, &shuffle, &deflate, &level) == NC_NOERR && deflate) {
      Check(nc_def_var_deflate(ncid_, out, shuffle, 1, level), "nc_def_var_deflate", what);
    }
    for (int a = 0; a < vnatts; ++a) {
      char aname[NC_MAX_NAME + 1] = {};
      Check(nc_inq_attname(in, v, a, aname), "nc_inq_attname", what);
      Check(nc_copy_att(in, v, aname, ncid_, out), "nc_copy_att", Quoted("attribute", aname) + " of " + what);
    }
  }
}

void NetcdfWriter::CopyData(const NetcdfReader& src) {
  Lock lock(NcMutex());
  RequireState(State::kData, "CopyData");
  const int in = src.ncid_;
  const std::string from = " (copying from " + src.path().string() + ")";
  int nvars = 0;
  Check(nc_inq_nvars(in, &nvars), "nc_inq_nvars", from);
  for (int v = 0; v < nvars; ++v) {
    char name[NC_MAX_NAME + 1] = {};
    nc_type type = NC_NAT;
    int ndims = 0;
    int dims[NC_MAX_VAR_DIMS];
    Check(nc_inq_var(in, v, name, &type, &ndims, dims, nullptr), "nc_inq_var", from);
    const std::string what = Quoted("variable", name) + from;
    const NcRef out = Var(name);
    size_t type_size = 0;
    Check(nc_inq_type(in, type, nullptr, &type_size), "nc_inq_type", what);
    std::vector<size_t> shape(ndims);
    for (int i = 0; i < ndims; ++i) Check(nc_inq_dimlen(in, dims[i], &shape[i]), "nc_inq_dimlen", what);
    // One slice along the first dimension at a time (a record of an unlimited time axis).
    const size_t n0 = ndims > 0 ? shape[0] : 1;
    size_t per = 1;
    for (int i = 1; i < ndims; ++i) per *= shape[i];
    std::vector<unsigned char> buffer(per * type_size);
    for (size_t k = 0; k < n0; ++k) {
      if (ndims == 0) {
        Check(nc_get_var(in, v, buffer.data()), "nc_get_var", what);
        Check(nc_put_var(out.grp, out.id, buffer.data()), "nc_put_var", what);
        continue;
      }
      if (per == 0) break;
      std::vector<size_t> start(ndims, 0), count = shape;
      start[0] = k;
      count[0] = 1;
      Check(nc_get_vara(in, v, start.data(), count.data(), buffer.data()), "nc_get_vara", what);
      Check(nc_put_vara(out.grp, out.id, start.data(), count.data(), buffer.data()), "nc_put_vara", what);
    }
  }
}

void NetcdfWriter::Close() {
  Lock lock(NcMutex());
  WHVS_CHECK(state_ != State::kClosed, path_.string(), ": Close() called twice");
  const int status = nc_close(ncid_);
  if (status != NC_NOERR) nc_abort(ncid_);  // a failed close (full disk) may leave the file open in HDF5
  state_ = State::kClosed;
  ncid_ = -1;
  std::error_code ec;
  if (status != NC_NOERR) {
    std::filesystem::remove(tmp_, ec);
    WHVS_THROW(path_.string(), ": nc_close: ", nc_strerror(status), WriteFailureHint(status));
  }
  std::filesystem::rename(tmp_, path_, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(tmp_, ignored);
    WHVS_THROW(path_.string(), ": cannot rename the temporary file ", tmp_.string(),
               " to the final name: ", ec.message());
  }
}

// ============================================================================================
// NetcdfReader
// ============================================================================================

NetcdfReader::NetcdfReader(const std::filesystem::path& path) : path_(path) {
  CheckNetcdfFileSize(path_);
  Lock lock(NcMutex());
  const int status = nc_open(path_.c_str(), NC_NOWRITE, &ncid_);
  if (status != NC_NOERR) {
    ncid_ = -1;
    WHVS_THROW(path_.string(), ": not a NetCDF file / cannot open (", nc_strerror(status), ")");
  }
}

NetcdfReader::~NetcdfReader() {
  if (ncid_ < 0) return;
  Lock lock(NcMutex());
  nc_close(ncid_);
}

void NetcdfReader::Check(int status, const std::string& op, const std::string& what) const {
  if (status != NC_NOERR) {
    WHVS_THROW(path_.string(), ": ", op, " ", what, ": ", nc_strerror(status));
  }
}

NcRef NetcdfReader::Var(const std::string& var) const { return NcVar(ncid_, path_, var); }
NcRef NetcdfReader::Att(const std::string& var) const { return NcAtt(ncid_, path_, var); }

bool NetcdfReader::HasVariable(const std::string& name) const {
  Lock lock(NcMutex());
  std::string group, leaf;
  SplitPath(name, &group, &leaf);
  int g = -1, varid = -1;
  return FindGroup(ncid_, group, &g) == NC_NOERR && nc_inq_varid(g, leaf.c_str(), &varid) == NC_NOERR;
}

bool NetcdfReader::HasDimension(const std::string& name) const {
  Lock lock(NcMutex());
  std::string group, leaf;
  SplitPath(name, &group, &leaf);
  int g = -1, dimid = -1;
  return FindGroup(ncid_, group, &g) == NC_NOERR && nc_inq_dimid(g, leaf.c_str(), &dimid) == NC_NOERR;
}

bool NetcdfReader::HasAttribute(const std::string& var, const std::string& name) const {
  Lock lock(NcMutex());
  int g = ncid_, varid = NC_GLOBAL;
  if (!var.empty()) {
    std::string group, leaf;
    SplitPath(var, &group, &leaf);
    if (FindGroup(ncid_, group, &g) != NC_NOERR) return false;
    if (!leaf.empty() && nc_inq_varid(g, leaf.c_str(), &varid) != NC_NOERR) return false;
  }
  int attid = -1;
  return nc_inq_attid(g, varid, name.c_str(), &attid) == NC_NOERR;
}

std::vector<std::string> NetcdfReader::VariableNames(const std::string& group) const {
  Lock lock(NcMutex());
  const int g = NcGroupId(ncid_, path_, group);
  const std::string what = Quoted("group", group.empty() ? "/" : group);
  int nvars = 0;
  Check(nc_inq_varids(g, &nvars, nullptr), "nc_inq_varids", what);
  std::vector<int> ids(nvars);
  if (nvars > 0) Check(nc_inq_varids(g, &nvars, ids.data()), "nc_inq_varids", what);
  std::vector<std::string> names;
  for (int id : ids) {
    char name[NC_MAX_NAME + 1] = {};
    Check(nc_inq_varname(g, id, name), "nc_inq_varname", what);
    names.emplace_back(name);
  }
  return names;
}

size_t NetcdfReader::DimensionLength(const std::string& name) const {
  Lock lock(NcMutex());
  std::string group, leaf;
  SplitPath(name, &group, &leaf);
  const int g = NcGroupId(ncid_, path_, group);
  int dimid = -1;
  const int status = nc_inq_dimid(g, leaf.c_str(), &dimid);
  if (status != NC_NOERR) {
    WHVS_THROW(path_.string(), ": no ", Quoted("dimension", name), " (", nc_strerror(status),
               ")");
  }
  size_t len = 0;
  Check(nc_inq_dimlen(g, dimid, &len), "nc_inq_dimlen", Quoted("dimension", name));
  return len;
}

std::vector<size_t> NetcdfReader::Shape(const std::string& var) const {
  Lock lock(NcMutex());
  const NcRef ref = Var(var);
  const int varid = ref.id, g = ref.grp;
  const std::string what = Quoted("variable", var);
  int ndims = 0;
  Check(nc_inq_varndims(g, varid, &ndims), "nc_inq_varndims", what);
  std::vector<int> dimids(ndims);
  if (ndims > 0) Check(nc_inq_vardimid(g, varid, dimids.data()), "nc_inq_vardimid", what);
  std::vector<size_t> shape(ndims);
  for (int i = 0; i < ndims; ++i) {
    Check(nc_inq_dimlen(g, dimids[i], &shape[i]), "nc_inq_dimlen", what);
  }
  return shape;
}

std::vector<std::string> NetcdfReader::Dimensions(const std::string& var) const {
  Lock lock(NcMutex());
  const NcRef ref = Var(var);
  const int varid = ref.id, g = ref.grp;
  const std::string what = Quoted("variable", var);
  int ndims = 0;
  Check(nc_inq_varndims(g, varid, &ndims), "nc_inq_varndims", what);
  std::vector<int> dimids(ndims);
  if (ndims > 0) Check(nc_inq_vardimid(g, varid, dimids.data()), "nc_inq_vardimid", what);
  std::vector<std::string> names;
  for (int id : dimids) {
    char name[NC_MAX_NAME + 1] = {};
    Check(nc_inq_dimname(g, id, name), "nc_inq_dimname", what);
    names.emplace_back(name);
  }
  return names;
}

size_t NetcdfReader::Size(const std::string& var) const { return Product(Shape(var)); }

std::vector<double> NetcdfReader::ReadDouble(const std::string& var) const {
  Lock lock(NcMutex());
  const NcRef ref = Var(var);
  const int varid = ref.id, g = ref.grp;
  std::vector<double> data(Size(var));
  if (!data.empty()) {
    Check(GetVar(g, varid, data.data()), "nc_get_var_double", Quoted("variable", var));
  }
  return data;
}

std::vector<float> NetcdfReader::ReadFloat(const std::string& var) const {
  Lock lock(NcMutex());
  const NcRef ref = Var(var);
  const int varid = ref.id, g = ref.grp;
  std::vector<float> data(Size(var));
  if (!data.empty()) {
    Check(GetVar(g, varid, data.data()), "nc_get_var_float", Quoted("variable", var));
  }
  return data;
}

std::vector<int> NetcdfReader::ReadInt(const std::string& var) const {
  Lock lock(NcMutex());
  const NcRef ref = Var(var);
  const int varid = ref.id, g = ref.grp;
  std::vector<int> data(Size(var));
  if (!data.empty()) {
    Check(GetVar(g, varid, data.data()), "nc_get_var_int", Quoted("variable", var));
  }
  return data;
}

void NetcdfReader::CheckSlab(const std::string& var, const std::vector<size_t>& start,
                             const std::vector<size_t>& count) const {
  const size_t ndims = Shape(var).size();
  WHVS_CHECK(start.size() == ndims && count.size() == ndims, path_.string(), ": read slab of ",
             Quoted("variable", var), ": start/count have ", start.size(), "/", count.size(),
             " entries, the variable has ", ndims, " dimensions");
}

std::vector<double> NetcdfReader::ReadSlabDouble(const std::string& var,
                                                 const std::vector<size_t>& start,
                                                 const std::vector<size_t>& count) const {
  Lock lock(NcMutex());
  const NcRef ref = Var(var);
  const int varid = ref.id, g = ref.grp;
  CheckSlab(var, start, count);
  std::vector<double> data(Product(count));
  if (!data.empty()) {
    Check(start.empty() ? GetVar(g, varid, data.data())
                        : GetVara(g, varid, start.data(), count.data(), data.data()),
          "nc_get_vara_double", Quoted("variable", var));
  }
  return data;
}

std::vector<float> NetcdfReader::ReadSlabFloat(const std::string& var,
                                               const std::vector<size_t>& start,
                                               const std::vector<size_t>& count) const {
  Lock lock(NcMutex());
  const NcRef ref = Var(var);
  const int varid = ref.id, g = ref.grp;
  CheckSlab(var, start, count);
  std::vector<float> data(Product(count));
  if (!data.empty()) {
    Check(start.empty() ? GetVar(g, varid, data.data())
                        : GetVara(g, varid, start.data(), count.data(), data.data()),
          "nc_get_vara_float", Quoted("variable", var));
  }
  return data;
}

std::string NetcdfReader::AttributeString(const std::string& var,
                                          const std::string& name) const {
  Lock lock(NcMutex());
  const NcRef ref = Att(var);
  const int varid = ref.id, g = ref.grp;
  const std::string what = AttWhat(var, name);
  nc_type type = NC_NAT;
  size_t len = 0;
  Check(nc_inq_att(g, varid, name.c_str(), &type, &len), "nc_inq_att", what);
  if (type == NC_CHAR) {
    std::string text(len, '\0');
    if (len > 0) Check(nc_get_att_text(g, varid, name.c_str(), &text[0]), "nc_get_att_text",
                       what);
    while (!text.empty() && text.back() == '\0') text.pop_back();  // C writers may add a NUL
    return text;
  }
  if (type == NC_STRING) {
    WHVS_CHECK(len == 1, path_.string(), ": ", what, ": expected one string, found ", len);
    char* value = nullptr;
    Check(nc_get_att_string(g, varid, name.c_str(), &value), "nc_get_att_string", what);
    std::string text = value != nullptr ? value : "";
    nc_free_string(1, &value);
    return text;
  }
  WHVS_THROW(path_.string(), ": ", what, ": expected a text attribute, found a numeric one");
}

std::vector<double> NetcdfReader::AttributeDoubles(const std::string& var,
                                                   const std::string& name) const {
  Lock lock(NcMutex());
  const NcRef ref = Att(var);
  const int varid = ref.id, g = ref.grp;
  const std::string what = AttWhat(var, name);
  nc_type type = NC_NAT;
  size_t len = 0;
  Check(nc_inq_att(g, varid, name.c_str(), &type, &len), "nc_inq_att", what);
  WHVS_CHECK(type != NC_CHAR && type != NC_STRING, path_.string(), ": ", what,
             ": expected a numeric attribute, found text");
  std::vector<double> values(len);
  if (len > 0) {
    Check(nc_get_att_double(g, varid, name.c_str(), values.data()), "nc_get_att_double",
          what);
  }
  return values;
}

double NetcdfReader::AttributeDouble(const std::string& var, const std::string& name) const {
  const auto values = AttributeDoubles(var, name);
  WHVS_CHECK(values.size() == 1, path_.string(), ": ", AttWhat(var, name),
             ": expected one value, found ", values.size());
  return values[0];
}

bool NetcdfReader::HasGroup(const std::string& group) const {
  Lock lock(NcMutex());
  int g = -1;
  return FindGroup(ncid_, group, &g) == NC_NOERR;
}

std::vector<std::string> NetcdfReader::GroupNames(const std::string& group) const {
  Lock lock(NcMutex());
  const int g = NcGroupId(ncid_, path_, group);
  const std::string what = Quoted("group", group.empty() ? "/" : group);
  int n = 0;
  Check(nc_inq_grps(g, &n, nullptr), "nc_inq_grps", what);
  std::vector<int> ids(n);
  if (n > 0) Check(nc_inq_grps(g, &n, ids.data()), "nc_inq_grps", what);
  std::vector<std::string> names;
  for (int id : ids) {
    char name[NC_MAX_NAME + 1] = {};
    Check(nc_inq_grpname(id, name), "nc_inq_grpname", what);
    names.emplace_back(name);
  }
  return names;
}

std::string NetcdfReader::VariableType(const std::string& var) const {
  Lock lock(NcMutex());
  const NcRef ref = Var(var);
  nc_type type = NC_NAT;
  Check(nc_inq_vartype(ref.grp, ref.id, &type), "nc_inq_vartype", Quoted("variable", var));
  if (type <= NC_MAX_ATOMIC_TYPE) return TypeName(type);
  int klass = 0;
  nc_type base = NC_NAT;
  Check(nc_inq_user_type(ref.grp, type, nullptr, nullptr, &base, nullptr, &klass), "nc_inq_user_type",
        Quoted("variable", var));
  return klass == NC_VLEN ? "vlen " + TypeName(base) : "user";
}

std::vector<uint8_t> NetcdfReader::ReadVlenBytes(const std::string& var, size_t index) const {
  Lock lock(NcMutex());
  const NcRef ref = Var(var);
  const std::string what = Quoted("variable", var);
  WHVS_CHECK(VariableType(var) == "vlen ubyte", path_.string(), ": ", what, ": expected a vlen of ubyte, found ",
             VariableType(var));
  const auto shape = Shape(var);
  WHVS_CHECK(shape.size() == 1 && index < shape[0], path_.string(), ": ", what, ": no element ", index);
  nc_vlen_t v{};
  const size_t start[1] = {index}, count[1] = {1};
  Check(nc_get_vara(ref.grp, ref.id, start, count, &v), "nc_get_vara (vlen)", what);
  std::vector<uint8_t> bytes(static_cast<uint8_t*>(v.p), static_cast<uint8_t*>(v.p) + v.len);
  nc_free_vlen(&v);
  return bytes;
}

}  // namespace whvs
