// A gridded space-time record f(t, y, x) (eta, or one velocity component), the in-memory
// form of a NetCDF variable (time, y, x): float storage, row-major, x fastest.
// Missing cells are NaN. Grid spacings are uniform (dx, dy in m, dt in s).
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

namespace whvs {

struct GridRecord {
  int nt = 0, ny = 0, nx = 0;
  double dt = 1, dx = 1, dy = 1;   // s, m, m
  std::vector<float> data;         // nt * ny * nx values, (t, y, x)

  GridRecord() = default;
  GridRecord(int nt_, int ny_, int nx_, double dt_, double dx_, double dy_, float value = 0.f)
      : nt(nt_), ny(ny_), nx(nx_), dt(dt_), dx(dx_), dy(dy_), data(size_t(nt_) * ny_ * nx_, value) {}
  size_t frame_size() const { return size_t(ny) * nx; }
  size_t index(int t, int j, int i) const { return (size_t(t) * ny + j) * nx + i; }
  float& at(int t, int j, int i) { return data[index(t, j, i)]; }
  float at(int t, int j, int i) const { return data[index(t, j, i)]; }
  float* frame(int t) { return data.data() + size_t(t) * frame_size(); }
  const float* frame(int t) const { return data.data() + size_t(t) * frame_size(); }
  // Same shape and spacings, filled with `value`.
  GridRecord SameShape(float value = 0.f) const { return GridRecord(nt, ny, nx, dt, dx, dy, value); }
};

}  // namespace whvs
