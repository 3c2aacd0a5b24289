#include "whvs/eval/occlusion.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "whvs/core/error.h"

namespace whvs {
namespace {

const float kNaN = std::numeric_limits<float>::quiet_NaN();

TEST(OcclusionMetrics, CompareOverCountsOnlySelectedFiniteSamples) {
  // reference finite except [4]; estimate NaN at [2]; selection drops [5].
  const std::vector<float> ref{0, 0, 0, 0, kNaN, 0};
  const std::vector<float> est{1, -3, kNaN, 2, 5, 100};
  const std::vector<uint8_t> sel{1, 1, 1, 1, 1, 0};
  const AreaError e = CompareOver(est, ref, sel);
  EXPECT_EQ(e.selected, 4);  // [0..3]
  EXPECT_EQ(e.samples, 3);   // [0, 1, 3]
  EXPECT_DOUBLE_EQ(e.mean_abs, 2.0);
  EXPECT_DOUBLE_EQ(e.rmse, std::sqrt(14.0 / 3));
  EXPECT_DOUBLE_EQ(e.bias, 0.0);
  EXPECT_DOUBLE_EQ(e.coverage, 0.75);
  const AreaError none = CompareOver(est, ref, std::vector<uint8_t>(6, 0));
  EXPECT_TRUE(std::isnan(none.mean_abs) && std::isnan(none.coverage));
  EXPECT_THROW(CompareOver(est, ref, std::vector<uint8_t>(5, 1)), Error);
}

TEST(OcclusionMetrics, HarmonicFillReproducesAPlaneInAnEnclosedHole) {
  const int ny = 40, nx = 50;
  std::vector<float> f(size_t(ny) * nx);
  std::vector<uint8_t> domain(f.size(), 1);
  auto plane = [](int i, int j) { return 0.3f + 0.01f * j - 0.02f * i; };
  for (int i = 0; i < ny; ++i)
    for (int j = 0; j < nx; ++j) f[size_t(i) * nx + j] = plane(i, j);
  // An irregular interior hole (a disc and a bar) of 300+ nodes.
  long holes = 0;
  for (int i = 0; i < ny; ++i)
    for (int j = 0; j < nx; ++j)
      if ((i - 20) * (i - 20) + (j - 22) * (j - 22) < 81 || (i > 8 && i < 12 && j > 5 && j < 40)) {
        f[size_t(i) * nx + j] = kNaN;
        ++holes;
      }
  EXPECT_EQ(FillHolesHarmonic(f.data(), ny, nx, domain.data(), 1e-7), holes);
  double worst = 0;
  for (int i = 0; i < ny; ++i)
    for (int j = 0; j < nx; ++j) worst = std::max(worst, double(std::fabs(f[size_t(i) * nx + j] - plane(i, j))));
  EXPECT_LT(worst, 1e-4);  // the plane is harmonic: the interpolant is the plane itself
}

TEST(OcclusionMetrics, HarmonicFillAtTheEdgeStaysWithinTheDataAndLeavesOrphansAlone) {
  const int ny = 30, nx = 30;
  std::vector<float> f(size_t(ny) * nx, kNaN);
  std::vector<uint8_t> domain(f.size(), 1);
  // Data: a sine along j on columns 10..29; columns 0..9 empty (an edge band, like the
  // non-overlapping field of view). Row 29 is cut off from the domain's rest by row 28
  // being outside it, and holds no data: it must stay NaN.
  for (int i = 0; i < ny; ++i)
    for (int j = 10; j < nx; ++j) f[size_t(i) * nx + j] = std::sin(0.3f * j + 0.2f * i);
  for (int j = 0; j < nx; ++j) domain[size_t(28) * nx + j] = 0, f[size_t(29) * nx + j] = kNaN;
  const float outside = f[size_t(28) * nx + 3];  // NaN outside the domain stays as it is
  const long filled = FillHolesHarmonic(f.data(), ny, nx, domain.data());
  EXPECT_EQ(filled, 28 * 10);  // rows 0..27, columns 0..9
  for (int i = 0; i < 28; ++i)
    for (int j = 0; j < 10; ++j) {
      const float v = f[size_t(i) * nx + j];
      EXPECT_TRUE(std::isfinite(v));
      EXPECT_LE(std::fabs(v), 1.0f + 1e-4f);  // maximum principle: within the data's range
    }
  for (int j = 0; j < nx; ++j) EXPECT_TRUE(std::isnan(f[size_t(29) * nx + j]));
  EXPECT_TRUE(std::isnan(outside) && std::isnan(f[size_t(28) * nx + 3]));
}

}  // namespace
}  // namespace whvs
