#include "whvs/io/vtk.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"

namespace whvs {
namespace {

void WriteValues(std::ofstream& os, const std::vector<float>& v, int per_line) {
  char buf[32];
  for (size_t i = 0; i < v.size(); ++i) {
    const float x = std::isfinite(v[i]) ? v[i] : 0.f;
    std::snprintf(buf, sizeof buf, "%.9g", double(x));
    os << buf << ((i + 1) % per_line == 0 || i + 1 == v.size() ? "\n" : " ");
  }
}

// format="binary" (inline): base64 of a UInt32 byte count, then base64 of the little-endian
// Float32 values, encoded as two separate streams (as vtkXMLWriter writes them). Bit-exact,
// NaN included.
void Base64(std::ofstream& os, const unsigned char* p, size_t n) {
  static const char* tab = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((n + 2) / 3 * 4);
  for (size_t i = 0; i < n; i += 3) {
    const unsigned v = unsigned(p[i]) << 16 | (i + 1 < n ? unsigned(p[i + 1]) << 8 : 0u) | (i + 2 < n ? p[i + 2] : 0u);
    out += tab[(v >> 18) & 63];
    out += tab[(v >> 12) & 63];
    out += i + 1 < n ? tab[(v >> 6) & 63] : '=';
    out += i + 2 < n ? tab[v & 63] : '=';
  }
  os << out;
}
void WriteBinary(std::ofstream& os, const std::vector<float>& v) {
  static_assert(sizeof(float) == 4, "Float32");
  const uint32_t bytes = uint32_t(v.size() * sizeof(float));
  unsigned char h[4] = {uint8_t(bytes), uint8_t(bytes >> 8), uint8_t(bytes >> 16), uint8_t(bytes >> 24)};
  os << "          ";
  Base64(os, h, 4);
  Base64(os, reinterpret_cast<const unsigned char*>(v.data()), bytes);  // x86-64: little-endian
  os << "\n";
}

std::string XmlEscape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '&') o += "&amp;";
    else if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '"') o += "&quot;";
    else o += c;
  }
  return o;
}

}  // namespace

void WriteVtsStructuredGrid(const std::filesystem::path& path, int nx, int ny, int nz,
                            const std::vector<float>& points, const std::vector<VtkArray>& point_data) {
  WHVS_CHECK(nx >= 1 && ny >= 1 && nz >= 1, path.string(), ": VTK grid must have at least one point per axis, got ",
             nx, " x ", ny, " x ", nz);
  const size_t n = size_t(nx) * ny * nz;
  WHVS_CHECK(points.size() == 3 * n, path.string(), ": expected ", 3 * n, " point coordinates, got ", points.size());
  for (const VtkArray& a : point_data)
    WHVS_CHECK(a.components >= 1 && a.values.size() == size_t(a.components) * n, path.string(), ": array '", a.name,
               "' has ", a.values.size(), " values, expected ", size_t(a.components) * n);
  WriteAtomically(path, [&](const std::filesystem::path& tmp) {
    std::ofstream os(tmp);
    WHVS_CHECK(os, tmp.string(), ": cannot open for writing");
    const std::string ext = "0 " + std::to_string(nx - 1) + " 0 " + std::to_string(ny - 1) + " 0 " +
                            std::to_string(nz - 1);
    os << "<?xml version=\"1.0\"?>\n"
       << "<VTKFile type=\"StructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
       << "  <StructuredGrid WholeExtent=\"" << ext << "\">\n"
       << "    <Piece Extent=\"" << ext << "\">\n";
    std::string vectors, scalars;
    for (const VtkArray& a : point_data) {
      if (a.components == 3 && vectors.empty()) vectors = a.name;
      if (a.components == 1 && scalars.empty()) scalars = a.name;
    }
    os << "      <PointData";
    if (!scalars.empty()) os << " Scalars=\"" << XmlEscape(scalars) << "\"";
    if (!vectors.empty()) os << " Vectors=\"" << XmlEscape(vectors) << "\"";
    os << ">\n";
    for (const VtkArray& a : point_data) {
      os << "        <DataArray type=\"Float32\" Name=\"" << XmlEscape(a.name) << "\" NumberOfComponents=\""
         << a.components << "\" format=\"binary\">\n";
      WriteBinary(os, a.values);
      os << "        </DataArray>\n";
    }
    os << "      </PointData>\n"
       << "      <CellData>\n      </CellData>\n"
       << "      <Points>\n"
       << "        <DataArray type=\"Float32\" Name=\"Points\" NumberOfComponents=\"3\" format=\"ascii\">\n";
    WriteValues(os, points, 9);
    os << "        </DataArray>\n"
       << "      </Points>\n"
       << "    </Piece>\n"
       << "  </StructuredGrid>\n"
       << "</VTKFile>\n";
    os.close();
    WHVS_CHECK(os, tmp.string(), ": write failed");
  });
}

void WritePvd(const std::filesystem::path& path, const std::vector<PvdEntry>& entries) {
  WriteAtomically(path, [&](const std::filesystem::path& tmp) {
    std::ofstream os(tmp);
    WHVS_CHECK(os, tmp.string(), ": cannot open for writing");
    os << "<?xml version=\"1.0\"?>\n"
       << "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
       << "  <Collection>\n";
    char buf[64];
    for (const PvdEntry& e : entries) {
      std::snprintf(buf, sizeof buf, "%.9g", e.time);
      os << "    <DataSet timestep=\"" << buf << "\" group=\"\" part=\"0\" file=\"" << XmlEscape(e.file) << "\"/>\n";
    }
    os << "  </Collection>\n"
       << "</VTKFile>\n";
    os.close();
    WHVS_CHECK(os, tmp.string(), ": write failed");
  });
}

}  // namespace whvs
