// A small, safe C++ wrapper over the netCDF C API for CF-style NetCDF-4 files.
//
// The wrapper is generic: it knows dimensions, variables, attributes and hyperslabs, not CF
// conventions. Callers add the CF attributes themselves ("units", "long_name",
// "standard_name", "axis", global "Conventions" = "CF-1.8", ...).
//
// Every netCDF failure becomes a whvs::Error whose message names the file, the operation,
// the variable/dimension/attribute concerned and nc_strerror(), e.g.
//   "out/eta.nc: nc_put_vara variable 'eta': NetCDF: Start+count exceeds dimension bound".
//
// Groups (NetCDF-4): names of dimensions, variables and attribute owners may be qualified by a
// group path, e.g. "meta/intr0" (variable intr0 of group meta), "meta/V3" (a dimension of
// meta). For attributes, `var` is "" for the root group's (global) attributes, "meta/" (with
// the trailing slash) for the attributes of group meta, and "meta/intr0" for a variable's.
// A variable's dimensions are looked up in its group and then its ancestors (netCDF-4 rule).
//
// Thread safety: the HDF5 library underneath is built without thread safety, so every
// netCDF call made through these classes is serialized by one process-wide mutex. Objects
// themselves are not meant to be shared between threads without external locking.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace whvs {

// Stored element type of a variable.
enum class NcType {
  kFloat,   // NC_FLOAT  (32-bit IEEE)
  kDouble,  // NC_DOUBLE (64-bit IEEE)
  kInt,     // NC_INT    (32-bit signed)
  kUByte,   // NC_UBYTE  (uint8)
  kUInt,    // NC_UINT   (32-bit unsigned)
  kUInt64,  // NC_UINT64 (64-bit unsigned)
};

class NetcdfReader;

// A group id and a variable id (NC_GLOBAL for a group's attributes); internal to netcdf.cc.
struct NcRef {
  int grp = -1;
  int id = -1;
};

// Builder for a NetCDF-4 file written atomically: the data go to "<path>.tmp.<pid>", which
// Close() renames to `path`. Nothing exists at `path` before Close() succeeds. The destructor
// of a writer that was not closed (e.g. unwinding from an exception) closes and removes the
// temporary file, leaving any previous file at `path` untouched.
//
// Order of use: AddDimension / AddVariable / SetFillValue / SetAttribute, then EndDefine(),
// then Write / WriteSlab (SetAttribute is still allowed), then Close().
class NetcdfWriter {
 public:
  // Creates the temporary file (NC_NETCDF4, clobbering a stale temporary of the same name).
  // The parent directory must exist.
  explicit NetcdfWriter(const std::filesystem::path& path);
  ~NetcdfWriter();

  NetcdfWriter(const NetcdfWriter&) = delete;
  NetcdfWriter& operator=(const NetcdfWriter&) = delete;
  NetcdfWriter(NetcdfWriter&&) = delete;
  NetcdfWriter& operator=(NetcdfWriter&&) = delete;

  // The final path given to the constructor, and the temporary file being written.
  const std::filesystem::path& path() const { return path_; }
  const std::filesystem::path& temporary_path() const { return tmp_; }

  // --- define mode ---------------------------------------------------------------------
  // Adds a group ("meta", or "a/b" below an existing group "a").
  void AddGroup(const std::string& path);
  // Adds a dimension; size 0 means unlimited (several unlimited dimensions are allowed).
  void AddDimension(const std::string& name, size_t size);
  // Adds a variable over dimensions added before (names, slowest-varying first; an empty
  // list makes a scalar). deflate: zlib level 0 (off) .. 9, with the shuffle filter when > 0;
  // ignored for scalars. Chunk sizes are chosen by the netCDF library.
  void AddVariable(const std::string& name, NcType type, const std::vector<std::string>& dims,
                   int deflate = 1);
  // Attributes on a variable, or global attributes when var is "". Text is stored as NC_CHAR,
  // numbers as NC_DOUBLE, except the CF attributes valid_min, valid_max, valid_range and
  // missing_value of a variable, which take the variable's type (as CF requires), and
  // "_FillValue", which goes through SetFillValue(). Allowed before and after EndDefine()
  // (not after Close(); _FillValue only before EndDefine()).
  void SetAttribute(const std::string& var, const std::string& name, const std::string& value);
  void SetAttribute(const std::string& var, const std::string& name, double value);
  void SetAttribute(const std::string& var, const std::string& name,
                    const std::vector<double>& values);
  // A 64-bit integer attribute (NC_INT64), e.g. an image size that readers use as an integer.
  void SetIntAttribute(const std::string& var, const std::string& name, long long value);
  // A variable of variable-length byte strings (netCDF-4 VLEN of NC_UBYTE, type "vlenu8" in
  // the root group) over one dimension: one blob (e.g. an encoded JPEG) per index.
  void AddVlenBytesVariable(const std::string& name, const std::string& dim);
  // Defines every dimension, global attribute and variable (with its attributes and
  // compression) of src's root group here; the data follow with CopyData() after
  // EndDefine(). Root group only; variables must be numeric or char (no strings, no user
  // types). Used to rewrite a finished file with more content (write a new file, rename).
  void CopyDefinitions(const NetcdfReader& src);
  // Sets the variable's _FillValue (converted to the variable's type; NaN is allowed for
  // float/double variables). Only before EndDefine().
  void SetFillValue(const std::string& var, float value);
  void SetFillValue(const std::string& var, double value);
  // Leaves define mode; Write/WriteSlab are allowed afterwards.
  void EndDefine();

  // --- data mode -----------------------------------------------------------------------
  // Writes the whole variable, row-major (last dimension fastest). data.size() must equal the
  // product of the dimension sizes; a variable with exactly one unlimited dimension takes
  // that dimension's extent from data.size() / (product of the fixed sizes). Values are
  // converted to the stored type by netCDF (an out-of-range value is an error).
  void Write(const std::string& var, const std::vector<float>& data);
  void Write(const std::string& var, const std::vector<double>& data);
  void Write(const std::string& var, const std::vector<int>& data);
  void Write(const std::string& var, const std::vector<uint8_t>& data);
  // Writes a hyperslab: start/count per dimension, e.g. {t, 0, 0} / {1, ny, nx} for one time
  // step of (time, y, x). data holds product(count) values, row-major. Writing past the end of
  // an unlimited dimension extends it.
  void WriteSlab(const std::string& var, const std::vector<size_t>& start,
                 const std::vector<size_t>& count, const float* data);
  void WriteSlab(const std::string& var, const std::vector<size_t>& start,
                 const std::vector<size_t>& count, const double* data);
  void WriteSlab(const std::string& var, const std::vector<size_t>& start,
                 const std::vector<size_t>& count, const int* data);
  void WriteSlab(const std::string& var, const std::vector<size_t>& start,
                 const std::vector<size_t>& count, const uint8_t* data);

  // One element of a AddVlenBytesVariable() variable.
  void WriteVlenBytes(const std::string& var, size_t index, const std::vector<uint8_t>& bytes);
  // Copies the data of every root variable of src (defined by CopyDefinitions), one slice
  // along the first dimension at a time.
  void CopyData(const NetcdfReader& src);

  // nc_close, then renames the temporary file to path(). On failure the temporary file is
  // removed and a whvs::Error thrown. Calling Close() twice is an error.
  void Close();

 private:
  enum class State { kDefine, kData, kClosed };

  NcRef Var(const std::string& var) const;
  NcRef Att(const std::string& var) const;
  void RequireState(State state, const std::string& op) const;
  void Check(int status, const std::string& op, const std::string& what) const;
  // Start/count covering the whole variable for `n` values (see Write()).
  void WholeVariableExtent(const std::string& var, const NcRef& ref, size_t n,
                           std::vector<size_t>* start, std::vector<size_t>* count) const;
  template <typename T>
  void WriteAll(const std::string& var, const std::vector<T>& data);
  template <typename T>
  void WriteHyperslab(const std::string& var, const std::vector<size_t>& start,
                      const std::vector<size_t>& count, const T* data);
  void PutFill(const std::string& var, double value);

  std::filesystem::path path_;
  std::filesystem::path tmp_;
  int ncid_ = -1;
  int vlen_type_ = -1;  // the "vlenu8" type once defined
  State state_ = State::kDefine;
};

// Read access to a NetCDF file (classic or NetCDF-4). Values are returned raw, row-major:
// fill values are not masked and scale_factor/add_offset are not applied.
class NetcdfReader {
 public:
  // Throws whvs::Error "<file>: not a NetCDF file / cannot open (<reason>)". Before opening,
  // the file's size is checked against its header (nc_open accepts a classic file cut short
  // and reads the missing data as garbage): for the classic formats (CDF-1, CDF-2, CDF-5)
  // the header is parsed and the end of the last variable's data computed; for netCDF-4
  // (HDF5) the end of file recorded in the superblock is used. A shorter file throws
  // "<file>: truncated NetCDF file (N bytes, the header needs M)" (or "... the header is cut
  // off in <field> at byte N" when the header itself is incomplete), and a header that
  // cannot be parsed "<file>: malformed NetCDF header (<what>, byte B)".
  explicit NetcdfReader(const std::filesystem::path& path);
  ~NetcdfReader();

  NetcdfReader(const NetcdfReader&) = delete;
  NetcdfReader& operator=(const NetcdfReader&) = delete;
  NetcdfReader(NetcdfReader&&) = delete;
  NetcdfReader& operator=(NetcdfReader&&) = delete;

  const std::filesystem::path& path() const { return path_; }

  bool HasVariable(const std::string& name) const;
  bool HasDimension(const std::string& name) const;
  // Attribute presence on a variable, or a global attribute when var is "".
  bool HasAttribute(const std::string& var, const std::string& name) const;
  // Names of all variables of a group ("" = root), in definition order.
  std::vector<std::string> VariableNames(const std::string& group = "") const;
  // Groups: existence of a group path ("meta", "a/b"), and the subgroups of a group.
  bool HasGroup(const std::string& group) const;
  std::vector<std::string> GroupNames(const std::string& group = "") const;
  // Stored type: "float", "double", "int", "uint", "uint64", "ubyte", ..., or "vlen ubyte".
  std::string VariableType(const std::string& var) const;
  // One element of a 1-D vlen-of-ubyte variable (e.g. an encoded image).
  std::vector<uint8_t> ReadVlenBytes(const std::string& var, size_t index) const;
  // Current length of a dimension (for an unlimited one, the number of records written).
  size_t DimensionLength(const std::string& name) const;

  // Dimension lengths / names of a variable, slowest-varying first ({} for a scalar).
  std::vector<size_t> Shape(const std::string& var) const;
  std::vector<std::string> Dimensions(const std::string& var) const;

  // Whole variable, converted from any numeric stored type.
  std::vector<double> ReadDouble(const std::string& var) const;
  std::vector<float> ReadFloat(const std::string& var) const;
  std::vector<int> ReadInt(const std::string& var) const;
  // A hyperslab (start/count per dimension), e.g. one time step of (time, y, x).
  std::vector<double> ReadSlabDouble(const std::string& var, const std::vector<size_t>& start,
                                     const std::vector<size_t>& count) const;
  std::vector<float> ReadSlabFloat(const std::string& var, const std::vector<size_t>& start,
                                   const std::vector<size_t>& count) const;

  // A text attribute (NC_CHAR or NC_STRING); throws if missing or numeric.
  std::string AttributeString(const std::string& var, const std::string& name) const;
  // A numeric attribute holding exactly one value; throws if missing, text or longer.
  double AttributeDouble(const std::string& var, const std::string& name) const;
  // All values of a numeric attribute.
  std::vector<double> AttributeDoubles(const std::string& var, const std::string& name) const;

 private:
  friend class NetcdfWriter;  // CopyDefinitions / CopyData read through ncid_
  NcRef Var(const std::string& var) const;
  NcRef Att(const std::string& var) const;
  void Check(int status, const std::string& op, const std::string& what) const;
  void CheckSlab(const std::string& var, const std::vector<size_t>& start,
                 const std::vector<size_t>& count) const;
  size_t Size(const std::string& var) const;

  std::filesystem::path path_;
  int ncid_ = -1;
};

}  // namespace whvs
