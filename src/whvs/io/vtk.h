// VTK XML output for ParaView: structured grids (.vts) and a time-series collection (.pvd).
//
// Format: VTK XML "StructuredGrid" version 0.1 (the VTK file-format specification, section
// "XML File Formats"), readable by ParaView >= 3. Points are ASCII (always finite: non-finite
// coordinates are written as 0); point-data arrays are inline binary (format="binary": base64 of
// a UInt32 byte count, then base64 of the little-endian Float32 values), so that NaN reaches
// ParaView bit-exactly (ASCII readers differ on "nan": older VTK parsers stop at it). NaN marks
// gaps; ParaView leaves NaN out of contours and colours it with the NaN colour. Points are
// listed with i (x) fastest, then j (y), then k (z); the extent is "0 nx-1 0 ny-1 0 nz-1". A .pvd file is a "Collection" of
// <DataSet timestep="t" file="relative/path.vts"/> entries; ParaView opens it as a time series.
// Every file is written to a temporary name and renamed when complete (core/fs.h).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace whvs {

// One point-data array: `components` values per point (1 scalar, 3 vector), point-major.
struct VtkArray {
  std::string name;
  int components = 1;
  std::vector<float> values;
};

// Writes a .vts file. points: 3 * nx * ny * nz coordinates (x, y, z per point, order as above);
// every array must hold components * nx * ny * nz values. Throws whvs::Error naming the file
// or the array on a size mismatch.
void WriteVtsStructuredGrid(const std::filesystem::path& path, int nx, int ny, int nz,
                            const std::vector<float>& points, const std::vector<VtkArray>& point_data);

struct PvdEntry {
  double time = 0;   // s
  std::string file;  // path relative to the .pvd file's folder
};
void WritePvd(const std::filesystem::path& path, const std::vector<PvdEntry>& entries);

}  // namespace whvs
