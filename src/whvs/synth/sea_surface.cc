// The synthetic sea surface (see sea_surface.h).
//
// SYNTHESIS. Each cascade c (period L, n x n, rotation rho, band [k_min, k_max)) holds the
// wavenumbers k_grid = (2 pi / L)(i, j) (i, j signed FFT indices); in the sea frame
// k = R(rho) k_grid, and k . x_sea = k_grid . x_grid with x_grid = R(-rho) x_sea. Every grid
// cell with k_min <= |k| < k_max, |k| <= k_cutoff, k != 0, holds ONE travelling component of
// complex amplitude A_k = sqrt(2 F(k) dk^2) e^{i phi}: deterministic amplitude (its variance
// |A|^2 / 2 is exactly the spectral mass of the cell), random phase. Phases come from
// std::mt19937_64 seeded with a mix of (seed, cascade index), one draw per grid cell in
// row-major FFT order whether or not the cell is in the band, converted to [0, 2 pi) from the
// top 53 bits by hand: reproducible on any machine and independent of the band edges.
//   eta(x, t) = Re sum_k A_k e^{i (k . x - w_k t)},   w_k = sqrt(g k tanh(k h)).
// SetTime builds, per cascade, the Hermitian spectra of eta, eta_X, eta_Y (sea-frame spectral
// derivatives i k_X, i k_Y) and d eta / dt (-i w), packs them in pairs into two complex
// spectra (IFFT(F + i G) = f + i g for Hermitian F, G) and inverse-transforms with FFTW
// (single precision; plans made once under a mutex). The grid stores interleaved floats
// (eta, eta_X, eta_Y, deta_dt) per cell; cell (jx, jy) is at x_grid = (jx, jy) L / n.
//
// SPECTRUM. F(kx, ky) is the JONSWAP directional spectrum (spectrum.h) for the energetic sea,
// blended above k_t = tail_start_kp * k_p into a short-wave saturation range:
//   F = (1 - w(k)) F_jonswap(k, theta) + w(k) B k^-4 D_tail(theta),
// where B = roughness_b is the saturation B(k) = k^3 Phi(k) of the omnidirectional
// wavenumber spectrum Phi(k) = int F k dtheta (m^2 / (rad/m)), i.e. Phi = B k^-3 (omni) and
// F ~ B k^-4 (2D) -- the Phillips equilibrium range, which the JONSWAP f^-5 tail also has,
// with B_jonswap = alpha / 2 in deep water. w rises smoothly (smoothstep in log k) from 0 at
// k_t to 1 at 2 k_t, so F and Phi are continuous. D_tail = (1 + cos(theta - mean)) / (2 pi)
// (cos-2s with s = 1): short waves are spread much more broadly than the peak (half-power
// at +-90 degrees). Everything above k_cutoff is zero.
//
// SECOND ORDER (second_order = true), coarse cascade only: the bound waves of the
// `second_order_waves` most energetic coarse components (bound_waves.h: the full second-order
// solution for any spreading and depth, eta2, d eta2 / dt and the potential phi2), added to
// the coarse cascade's spectra at their lattice cells K = k_m +- k_n before the inverse FFTs,
// so eta, its slopes, d eta / dt and the velocities all include them, with exact spectral
// derivatives. Bound waves beyond the coarse grid's Nyquist are dropped (none while the coarse
// band ends at <= half of it, as the default's does).
//
// BAND LIMIT (band_k_max, band_omega_max > 0): free components with |k| > band_k_max or
// w > band_omega_max are not synthesized, and bound waves with |K| or |Omega| beyond them are
// dropped; the phases of the rest are those of the unlimited sea (drawn per grid cell), so a
// band-limited sea is exactly the resolved part of the unlimited one (the ground truth that
// `whvs synth` writes for gridded records, waves/resolved_band.h).
//
// VELOCITIES: u_h = Re sum A w k^ cosh(k(z+h))/sinh(kh) e^{i psi},
// w = Re sum (-i) A w sinh(k(z+h))/sinh(kh) e^{i psi} (deep: e^{kz}), plus grad phi2 of the
// bound waves, computed on the cascade grids per prepared depth with the same packing trick.
// At the free surface: u(eta) = u(0) + eta du1/dz(0), second order in steepness (du1/dz(0) =
// Re sum A w k k^ e^{i psi} horizontally, Re sum (-i) A w k / tanh(kh) e^{i psi} vertically;
// the z-derivative of the bound waves' velocity would be third order). With bound waves the
// Taylor term eta1 du1/dz is that of the interacting waves only, like the bound waves
// themselves: the second-order velocity of a pair of waves (its Taylor term plus its bound
// waves' velocity, of the same size for a short wave riding a long one) is kept whole or left
// out whole, so the truth is the second-order solution of the interacting waves with the
// others added linearly.
//
// EVALUATION: Catmull-Rom bicubic on cascade 0, bilinear on the others; positions are mapped
// with one rotation, a multiply, an integer floor and power-of-two masks (no fmod), and the
// four interleaved floats of a cell are combined with SSE. Valid for |x|, |y| < ~1e12 m.
#include "whvs/synth/sea_surface.h"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <mutex>
#include <numeric>
#include <random>
#include <string>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "whvs/core/error.h"
#include "whvs/core/fftw_planner.h"
#include "whvs/synth/bound_waves.h"

namespace whvs {
namespace {

constexpr double kPi = 3.14159265358979323846;

using cfloat = std::complex<float>;

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// sin and cos of x to ~1e-13 + 1e-16 |x|: Cody-Waite reduction by pi/2 (exact products for
// |x| < 1.6e6) and Taylor polynomials on [-pi/4, pi/4]; deterministic and several times
// faster than libm's sin and cos.
inline void FastSinCos(double x, double* s, double* c) {
  const double q = std::floor(x * 0.63661977236758134308 + 0.5);
  const double r = (x - q * 1.57079632673412561417) - q * 6.07710050650619224932e-11;
  const double r2 = r * r;
  const double sn =
      r * (1 + r2 * (-1.0 / 6 + r2 * (1.0 / 120 + r2 * (-1.0 / 5040 + r2 * (1.0 / 362880 +
                                                                            r2 * (-1.0 / 39916800))))));
  const double cs =
      1 + r2 * (-0.5 + r2 * (1.0 / 24 + r2 * (-1.0 / 720 + r2 * (1.0 / 40320 +
                                                                 r2 * (-1.0 / 3628800 + r2 / 479001600)))));
  const int64_t qi = static_cast<int64_t>(q) & 3;
  switch (qi) {
    case 0: *s = sn; *c = cs; break;
    case 1: *s = cs; *c = -sn; break;
    case 2: *s = -sn; *c = -cs; break;
    default: *s = -cs; *c = sn; break;
  }
}

bool IsPowerOfTwo(int n) { return n > 0 && (n & (n - 1)) == 0; }

// ---- 4-float vectors ----------------------------------------------------------------------
#if defined(__SSE2__)
struct V4 {
  __m128 v;
};
inline V4 Zero4() { return {_mm_setzero_ps()}; }
inline V4 Load4(const float* p) { return {_mm_loadu_ps(p)}; }
inline V4 Madd4(V4 acc, V4 x, float w) { return {_mm_add_ps(acc.v, _mm_mul_ps(x.v, _mm_set1_ps(w)))}; }
inline V4 Add4(V4 a, V4 b) { return {_mm_add_ps(a.v, b.v)}; }
inline V4 MaddV4(V4 acc, V4 x, V4 w) { return {_mm_add_ps(acc.v, _mm_mul_ps(x.v, w.v))}; }
inline V4 Set4(float a, float b, float c, float d) { return {_mm_setr_ps(a, b, c, d)}; }
inline void Store4(float* p, V4 a) { _mm_storeu_ps(p, a.v); }
#else
struct V4 {
  float v[4];
};
inline V4 Zero4() { return {{0, 0, 0, 0}}; }
inline V4 Load4(const float* p) { return {{p[0], p[1], p[2], p[3]}}; }
inline V4 Madd4(V4 acc, V4 x, float w) {
  for (int i = 0; i < 4; ++i) acc.v[i] += w * x.v[i];
  return acc;
}
inline V4 Add4(V4 a, V4 b) {
  for (int i = 0; i < 4; ++i) a.v[i] += b.v[i];
  return a;
}
inline void Store4(float* p, V4 a) {
  for (int i = 0; i < 4; ++i) p[i] = a.v[i];
}
inline V4 MaddV4(V4 acc, V4 x, V4 w) {
  for (int i = 0; i < 4; ++i) acc.v[i] += w.v[i] * x.v[i];
  return acc;
}
inline V4 Set4(float a, float b, float c, float d) { return {{a, b, c, d}}; }
#endif

// Maps sea-frame (x, y) to grid cells: u = (c x + s y) / dx, v = (-s x + c y) / dx.
struct GridMap {
  int n = 0;
  int64_t mask = 0;
  double a = 0, b = 0;  // cos(rho) / dx, sin(rho) / dx
};

struct CellPos {
  int64_t ix, iy;  // unwrapped lower-left cell
  float tx, ty;    // fractions in [0, 1)
};

inline int64_t FloorToInt(double u) {
  int64_t i = static_cast<int64_t>(u);
  return i - (u < static_cast<double>(i));
}

inline CellPos Locate(const GridMap& m, double x, double y) {
  const double u = m.a * x + m.b * y;
  const double v = m.a * y - m.b * x;
  CellPos p;
  p.ix = FloorToInt(u);
  p.iy = FloorToInt(v);
  p.tx = static_cast<float>(u - static_cast<double>(p.ix));
  p.ty = static_cast<float>(v - static_cast<double>(p.iy));
  return p;
}

inline void CatmullRomWeights(float t, float w[4]) {
  const float t2 = t * t, t3 = t2 * t;
  w[0] = 0.5f * (-t3 + 2 * t2 - t);
  w[1] = 0.5f * (3 * t3 - 5 * t2 + 2);
  w[2] = 0.5f * (-3 * t3 + 4 * t2 + t);
  w[3] = 0.5f * (t3 - t2);
}

#if defined(__SSE2__)
// The four Catmull-Rom weights of CatmullRomWeights in one vector, each lane computed with
// the same operations in the same order (the same floats).
inline __m128 CatmullRomWeights4(float t) {
  const float t2 = t * t, t3 = t2 * t;
  const __m128 a = _mm_mul_ps(_mm_set1_ps(t3), _mm_setr_ps(-1, 3, -3, 1));
  const __m128 b = _mm_mul_ps(_mm_set1_ps(t2), _mm_setr_ps(2, -5, 4, -1));
  const __m128 c = _mm_setr_ps(-t, 0, t, 0);
  const __m128 d = _mm_setr_ps(0, 2, 0, 0);
  return _mm_mul_ps(_mm_set1_ps(0.5f), _mm_add_ps(_mm_add_ps(_mm_add_ps(a, b), c), d));
}

// Interpolated 4-float cell value (grid of 4 n^2 floats): the weights broadcast once and the
// 16 taps unrolled, the same sums in the same order as the generic version below.
inline V4 Bicubic4(const float* g, const GridMap& m, const CellPos& p) {
  const __m128 wx = CatmullRomWeights4(p.tx), wy = CatmullRomWeights4(p.ty);
  const __m128 x0 = _mm_shuffle_ps(wx, wx, 0x00), x1 = _mm_shuffle_ps(wx, wx, 0x55);
  const __m128 x2 = _mm_shuffle_ps(wx, wx, 0xAA), x3 = _mm_shuffle_ps(wx, wx, 0xFF);
  const __m128 y[4] = {_mm_shuffle_ps(wy, wy, 0x00), _mm_shuffle_ps(wy, wy, 0x55), _mm_shuffle_ps(wy, wy, 0xAA),
                       _mm_shuffle_ps(wy, wy, 0xFF)};
  const int64_t c0 = ((p.ix - 1) & m.mask) * 4, c1 = (p.ix & m.mask) * 4;
  const int64_t c2 = ((p.ix + 1) & m.mask) * 4, c3 = ((p.ix + 2) & m.mask) * 4;
  const int64_t stride = int64_t(m.n) * 4;
  __m128 acc = _mm_setzero_ps();
  for (int j = 0; j < 4; ++j) {
    const float* row = g + ((p.iy + j - 1) & m.mask) * stride;
    __m128 r = _mm_mul_ps(_mm_loadu_ps(row + c0), x0);
    r = _mm_add_ps(r, _mm_mul_ps(_mm_loadu_ps(row + c1), x1));
    r = _mm_add_ps(r, _mm_mul_ps(_mm_loadu_ps(row + c2), x2));
    r = _mm_add_ps(r, _mm_mul_ps(_mm_loadu_ps(row + c3), x3));
    acc = _mm_add_ps(acc, _mm_mul_ps(r, y[j]));
  }
  return {acc};
}
#else
// Interpolated 4-float cell value (grid of 4 n^2 floats).
inline V4 Bicubic4(const float* g, const GridMap& m, const CellPos& p) {
  float wx[4], wy[4];
  CatmullRomWeights(p.tx, wx);
  CatmullRomWeights(p.ty, wy);
  int64_t col[4];
  for (int k = 0; k < 4; ++k) col[k] = ((p.ix + k - 1) & m.mask) * 4;
  V4 acc = Zero4();
  for (int j = 0; j < 4; ++j) {
    const float* row = g + ((p.iy + j - 1) & m.mask) * m.n * 4;
    V4 r = Zero4();
    for (int k = 0; k < 4; ++k) r = Madd4(r, Load4(row + col[k]), wx[k]);
    acc = Madd4(acc, r, wy[j]);
  }
  return acc;
}
#endif

inline V4 Bilinear4(const float* g, const GridMap& m, const CellPos& p) {
  const int64_t x0 = (p.ix & m.mask) * 4, x1 = ((p.ix + 1) & m.mask) * 4;
  const float* r0 = g + (p.iy & m.mask) * m.n * 4;
  const float* r1 = g + ((p.iy + 1) & m.mask) * m.n * 4;
  const float ux = 1 - p.tx, uy = 1 - p.ty;
  V4 acc = Zero4();
  acc = Madd4(acc, Load4(r0 + x0), ux * uy);
  acc = Madd4(acc, Load4(r0 + x1), p.tx * uy);
  acc = Madd4(acc, Load4(r1 + x0), ux * p.ty);
  acc = Madd4(acc, Load4(r1 + x1), p.tx * p.ty);
  return acc;
}

// Scalar versions for one slot of the 4-float cells.
inline float Bicubic1(const float* g, const GridMap& m, const CellPos& p) {
  float wx[4], wy[4];
  CatmullRomWeights(p.tx, wx);
  CatmullRomWeights(p.ty, wy);
  int64_t col[4];
  for (int k = 0; k < 4; ++k) col[k] = ((p.ix + k - 1) & m.mask) * 4;
  float acc = 0;
  for (int j = 0; j < 4; ++j) {
    const float* row = g + ((p.iy + j - 1) & m.mask) * m.n * 4;
    acc += wy[j] * (wx[0] * row[col[0]] + wx[1] * row[col[1]] + wx[2] * row[col[2]] +
                    wx[3] * row[col[3]]);
  }
  return acc;
}

inline float Bilinear1(const float* g, const GridMap& m, const CellPos& p) {
  const int64_t x0 = (p.ix & m.mask) * 4, x1 = ((p.ix + 1) & m.mask) * 4;
  const float* r0 = g + (p.iy & m.mask) * m.n * 4;
  const float* r1 = g + ((p.iy + 1) & m.mask) * m.n * 4;
  const float ux = 1 - p.tx, uy = 1 - p.ty;
  return uy * (ux * r0[x0] + p.tx * r0[x1]) + p.ty * (ux * r1[x0] + p.tx * r1[x1]);
}

// ---- spectrum -----------------------------------------------------------------------------
class SeaSpectrumModel {
 public:
  explicit SeaSpectrumModel(const SeaOptions& o)
      : jonswap_(o.spectrum), depth_(o.depth), b_(o.roughness_b), k_cut_(o.k_cutoff),
        mean_(o.spectrum.mean_direction) {
    kp_ = DispersionWavenumber(2 * kPi / o.spectrum.tp, o.depth);
    k_tail_ = o.tail_start_kp > 0 ? o.tail_start_kp * kp_ : 0.0;
  }
  double F(double kx, double ky) const {
    const double k = std::sqrt(kx * kx + ky * ky);
    if (!(k > 0) || k > k_cut_) return 0;
    if (k_tail_ <= 0 || k <= k_tail_) return jonswap_.F(kx, ky, depth_);
    const double s = std::min(1.0, std::log(k / k_tail_) / std::log(2.0));
    const double w = s * s * (3 - 2 * s);
    const double k2 = k * k;
    const double tail = b_ / (k2 * k2) * (1 + std::cos(std::atan2(ky, kx) - mean_)) / (2 * kPi);
    if (w >= 1) return tail;
    return (1 - w) * jonswap_.F(kx, ky, depth_) + w * tail;
  }
  double kp() const { return kp_; }

 private:
  Jonswap jonswap_;
  double depth_, b_, k_cut_, mean_;
  double kp_ = 0, k_tail_ = 0;
};

// Finds the cascade and grid cell of a plane wave; returns "" or why it does not fit.
std::string LocatePlaneWave(const std::vector<CascadeOptions>& cascades, const PlaneWave& w,
                            int* cascade, int64_t* ix, int64_t* iy) {
  const double k = std::hypot(w.kx, w.ky);
  for (size_t c = 0; c < cascades.size(); ++c) {
    const CascadeOptions& co = cascades[c];
    if (k < co.k_min || k >= co.k_max) continue;
    const double dk = 2 * kPi / co.length;
    const double cr = std::cos(co.rotation), sr = std::sin(co.rotation);
    const double gx = (cr * w.kx + sr * w.ky) / dk, gy = (-sr * w.kx + cr * w.ky) / dk;
    const double rx = std::round(gx), ry = std::round(gy);
    if (std::abs(gx - rx) > 0.01 || std::abs(gy - ry) > 0.01)
      return detail::Concat("is not on the grid of cascade ", c, " (2 pi / ", co.length,
                            " rad/m spacing, rotated ", co.rotation, " rad): grid coordinates (",
                            gx, ", ", gy, ")");
    *cascade = static_cast<int>(c);
    *ix = static_cast<int64_t>(rx);
    *iy = static_cast<int64_t>(ry);
    return "";
  }
  return detail::Concat("|k| = ", k, " rad/m is in no cascade band");
}

struct Component {
  int32_t idx, midx;  // FFT-buffer cells of k and of -k (transposed: jx * n + jy, see FftBuffer)
  float kx, ky, k;    // sea frame, rad/m
  double omega;       // rad/s
  std::complex<double> a;  // complex amplitude at t = 0, m
};

// Complex product without libgcc's NaN-careful __mulsc3 (finite data only).
inline cfloat Mul(cfloat a, cfloat b) {
  return cfloat(a.real() * b.real() - a.imag() * b.imag(), a.real() * b.imag() + a.imag() * b.real());
}

// In-place transpose of an n x n matrix (n a power of two) by B x B tiles copied through
// local buffers (rows of a tile are n * 8 bytes apart, a power of two: reading a tile's
// columns directly would thrash the cache sets).
void TransposeInPlace(cfloat* a, int n) {
  constexpr int kB = 32;
  const int B = std::min(kB, n);
  cfloat t1[kB * kB], t2[kB * kB];
  for (int bi = 0; bi < n; bi += B)
    for (int bj = bi; bj < n; bj += B) {
      for (int r = 0; r < B; ++r)
        for (int c = 0; c < B; ++c) {
          t1[c * B + r] = a[static_cast<size_t>(bi + r) * n + bj + c];
          t2[c * B + r] = a[static_cast<size_t>(bj + r) * n + bi + c];
        }
      for (int r = 0; r < B; ++r)
        for (int c = 0; c < B; ++c) {
          a[static_cast<size_t>(bj + r) * n + bi + c] = t1[r * B + c];
          a[static_cast<size_t>(bi + r) * n + bj + c] = t2[r * B + c];
        }
    }
}

// An n x n complex buffer with its in-place inverse 2D FFT, done as batched row transforms,
// a blocked transpose, and row transforms again: FFTW_ESTIMATE's strided column transforms
// (and its rank-2 plans) are ~10x slower at 1024^2 here, and FFTW_MEASURE is slow to plan
// and not deterministic. Because of the transpose the spectrum is filled TRANSPOSED: the
// coefficient of (kx index jx, ky index jy) goes to data[jx * n + jy]; the result is then
// in normal row-major order, eta(x = jx dx, y = jy dx) at data[jy * n + jx].
struct FftBuffer {
  fftwf_complex* data = nullptr;
  fftwf_plan rows = nullptr;
  int n = 0;
  void Allocate(int size) {
    n = size;
    data = fftwf_alloc_complex(static_cast<size_t>(n) * n);
    std::memset(static_cast<void*>(data), 0, sizeof(fftwf_complex) * n * n);
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    rows = fftwf_plan_many_dft(1, &n, n, data, nullptr, 1, n, data, nullptr, 1, n, FFTW_BACKWARD,
                               FFTW_ESTIMATE);
    WHVS_CHECK(rows, "SeaSurface: FFTW could not plan a ", n, " x ", n, " transform");
  }
  void Execute() {
    fftwf_execute(rows);
    TransposeInPlace(c(), n);
    fftwf_execute(rows);
  }
  void Free() {
    if (rows) {
      std::lock_guard<std::mutex> lock(FftwPlannerMutex());
      fftwf_destroy_plan(rows);
    }
    if (data) fftwf_free(data);
    rows = nullptr;
    data = nullptr;
  }
  cfloat* c() { return reinterpret_cast<cfloat*>(data); }
};

struct Cascade {
  CascadeOptions opt;
  int n = 0;
  double dx = 0, dk = 0, cr = 1, sr = 0;
  GridMap map;
  std::vector<Component> comps;
  std::vector<cfloat> half;  // A e^{-i w t} / 2 at the current time
  FftBuffer buf[2];
  std::vector<float> grid;   // 4 n^2: eta, eta_X, eta_Y, deta_dt
  double max_abs_eta = 0;
};

struct VelocityLevel {
  double z = 0;
  bool dz = false;                        // the z-derivative of the linear velocities (at z = 0)
  std::vector<std::vector<float>> grids;  // per cascade: 4 n^2 (u, v, w, 0); empty = skipped
};

}  // namespace

// ---- options ------------------------------------------------------------------------------
std::vector<CascadeOptions> SeaOptions::DefaultCascades(double k_cutoff) {
  const CascadeOptions all[3] = {{400.0, 1024, 0.0, 4.0, 0.0},
                                 {29.2, 1024, 4.0, 54.0, 0.61},
                                 {2.3, 512, 54.0, 1e300, 1.13}};
  std::vector<CascadeOptions> out;
  for (const CascadeOptions& c : all) {
    if (c.k_min >= k_cutoff) break;
    out.push_back(c);
    out.back().k_max = std::min(c.k_max, k_cutoff);
  }
  return out;
}

std::vector<CascadeOptions> SeaOptions::EffectiveCascades() const {
  return cascades.empty() ? DefaultCascades(k_cutoff) : cascades;
}

void SeaOptions::Check() const {
  spectrum.Check("sea");
  WHVS_CHECK(!std::isnan(depth), "sea.depth: must be a number of m (<= 0 for deep water), got ", depth);
  WHVS_CHECK(std::isfinite(tail_start_kp) && (tail_start_kp == 0 || tail_start_kp >= 1),
             "sea.tail_start_kp: must be 0 (no tail) or >= 1 (multiple of the peak wavenumber), got ",
             tail_start_kp);
  WHVS_CHECK(std::isfinite(roughness_b) && roughness_b >= 0 && roughness_b <= 0.1,
             "sea.roughness_b: must be in [0, 0.1], got ", roughness_b);
  WHVS_CHECK(std::isfinite(k_cutoff) && k_cutoff > 0, "sea.k_cutoff: must be > 0 rad/m, got ", k_cutoff);
  WHVS_CHECK(second_order_waves >= 1 && second_order_waves <= 65535,
             "sea.second_order_waves: must be in [1, 65535], got ", second_order_waves);
  WHVS_CHECK(std::isfinite(band_k_max) && band_k_max >= 0, "sea band_k_max: must be >= 0 rad/m (0 = no limit), got ",
             band_k_max);
  WHVS_CHECK(std::isfinite(band_omega_max) && band_omega_max >= 0,
             "sea band_omega_max: must be >= 0 rad/s (0 = no limit), got ", band_omega_max);
  const std::vector<CascadeOptions> cs = EffectiveCascades();
  WHVS_CHECK(!cs.empty() && cs.size() <= 8, "sea.cascades: must hold 1 to 8 cascades, got ", cs.size(),
             cascades.empty() ? " (default set with sea.k_cutoff = " : "",
             cascades.empty() ? std::to_string(k_cutoff) + ")" : "");
  const char* dflt = cascades.empty() ? " (default cascades; the last one ends at sea.k_cutoff)" : "";
  for (size_t i = 0; i < cs.size(); ++i) {
    const CascadeOptions& c = cs[i];
    const std::string p = detail::Concat("sea.cascades[", i, "].");
    WHVS_CHECK(std::isfinite(c.length) && c.length > 0, p, "length: must be > 0 m, got ", c.length);
    WHVS_CHECK(IsPowerOfTwo(c.n) && c.n >= 8 && c.n <= 8192, p,
               "n: must be a power of two in [8, 8192], got ", c.n);
    WHVS_CHECK(std::isfinite(c.k_min) && c.k_min >= 0, p, "k_min: must be >= 0 rad/m, got ", c.k_min);
    WHVS_CHECK(std::isfinite(c.k_max) && c.k_max > c.k_min, p, "k_max: must be > k_min = ", c.k_min,
               " rad/m, got ", c.k_max, dflt);
    WHVS_CHECK(std::isfinite(c.rotation), p, "rotation: must be finite (rad), got ", c.rotation);
    const double nyquist = kPi * c.n / c.length;
    WHVS_CHECK(c.k_max <= 0.55 * nyquist, p, "k_max: must be <= 0.55 * the grid Nyquist pi n / length = ",
               0.55 * nyquist, " rad/m (>= ~4 samples per wavelength for the interpolation), got ",
               c.k_max, dflt);
    if (i > 0)
      WHVS_CHECK(c.k_min >= cs[i - 1].k_max * (1 - 1e-12), p, "k_min: bands must be ascending and disjoint: ",
                 c.k_min, " rad/m < k_max of cascade ", i - 1, " = ", cs[i - 1].k_max);
  }
  for (size_t i = 0; i < plane_waves.size(); ++i) {
    const PlaneWave& w = plane_waves[i];
    const std::string p = detail::Concat("sea.plane_waves[", i, "].");
    WHVS_CHECK(std::isfinite(w.amplitude), p, "amplitude: must be finite (m), got ", w.amplitude);
    WHVS_CHECK(std::isfinite(w.phase), p, "phase: must be finite (rad), got ", w.phase);
    WHVS_CHECK(std::isfinite(w.kx) && std::isfinite(w.ky) && std::hypot(w.kx, w.ky) > 0, p,
               "k: must be a finite non-zero wavenumber vector (rad/m), got (", w.kx, ", ", w.ky, ")");
    int c;
    int64_t ix, iy;
    const std::string why = LocatePlaneWave(cs, w, &c, &ix, &iy);
    WHVS_CHECK(why.empty(), p, "k: (", w.kx, ", ", w.ky, ") rad/m ", why);
  }
}

// ---- implementation -----------------------------------------------------------------------
namespace {

// Whether a free wave of wavenumber k lies in the sea's band (band_k_max, band_omega_max).
bool InBand(const SeaOptions& o, double k) {
  if (o.band_k_max > 0 && k > o.band_k_max) return false;
  return !(o.band_omega_max > 0) || DispersionOmega(k, o.depth) <= o.band_omega_max;
}

}  // namespace

struct SeaSurface::Impl {
  SeaOptions options;
  SeaSpectrumModel model;
  double t = 0;
  double variance = 0;
  std::vector<Cascade> cascades;
  std::vector<int> active;  // cascades with components
  std::vector<int> fine;    // active cascades other than 0
  bool coarse_active = false;
  double fine_bound = 0, max_abs = 0, max_slope = 0;
  std::vector<VelocityLevel> velocities;
  // Second order (cascade 0): the bound waves, their FFT cells (of K and -K) and their
  // one-sided spectra at the current time.
  std::unique_ptr<BoundWaves> bound;
  std::vector<std::pair<double, int32_t>> coarse_all;  // amplitude and cell of every coarse wave, band or not
  double bound_retained = 0;
  std::vector<int32_t> bound_idx, bound_midx;
  std::vector<uint8_t> strong;     // per component of cascade 0: 1 if it is one of the interacting waves
  BoundSpectra bound_now;

  // Whether the per-cascade jobs run in parallel: only when there is enough work (at least
  // two 512^2 grids); otherwise the OpenMP fork/join costs more than it saves, and much more
  // on a loaded machine where a descheduled team thread stalls the whole region.
  bool parallel = false;

  explicit Impl(const SeaOptions& o) : options(o), model(o) {}
  ~Impl() {
    for (Cascade& c : cascades)
      for (FftBuffer& b : c.buf) b.Free();
  }

  void Build();
  void BuildCascade(int c);
  void RunJob(int c, int b);
  void BuildBoundWaves();
  void AddBoundWaves(int b, cfloat* P) const;
  void AddBoundVelocities(const VelocityLevel& level, int b, cfloat* P) const;
  void Bounds();
  void PrepareLevel(VelocityLevel* level);
  Velocity EvaluateLevel(const VelocityLevel& level, double x, double y) const;
  void EvaluateLevel4(const VelocityLevel& level, double x, double y, float* out) const;  // u, v, w, 4th slot
};

void SeaSurface::Impl::BuildCascade(int ci) {
  Cascade& cs = cascades[ci];
  const int n = cs.n;
  if (!options.plane_waves.empty()) return;  // plane waves replace the spectrum
  std::mt19937_64 rng(SplitMix64(options.seed) ^ SplitMix64(0xC0FFEEull + static_cast<uint64_t>(ci)));
  const int64_t mask = n - 1;
  for (int jy = 0; jy < n; ++jy) {
    for (int jx = 0; jx < n; ++jx) {
      const uint64_t bits = rng();
      const int ix = jx < n / 2 ? jx : jx - n, iy = jy < n / 2 ? jy : jy - n;
      if (ix == -n / 2 || iy == -n / 2) continue;  // Nyquist row/column (never in the band)
      const double k = cs.dk * std::sqrt(static_cast<double>(ix * ix + iy * iy));
      if (!(k > 0) || k < cs.opt.k_min || k >= cs.opt.k_max || k > options.k_cutoff) continue;
      const double gx = cs.dk * ix, gy = cs.dk * iy;
      const double kx = cs.cr * gx - cs.sr * gy, ky = cs.sr * gx + cs.cr * gy;
      const double f = model.F(kx, ky);
      if (!(f > 0)) continue;
      const double amp = std::sqrt(2 * f) * cs.dk;
      if (ci == 0 && options.second_order) coarse_all.push_back({amp, jx * n + jy});
      if (!InBand(options, k)) continue;
      const double phase = static_cast<double>(bits >> 11) * 0x1.0p-53 * 2 * kPi;
      Component comp;
      comp.idx = jx * n + jy;
      comp.midx = static_cast<int32_t>(((-ix) & mask) * n + ((-iy) & mask));
      comp.kx = static_cast<float>(kx);
      comp.ky = static_cast<float>(ky);
      comp.k = static_cast<float>(k);
      comp.omega = DispersionOmega(k, options.depth);
      comp.a = std::complex<double>(amp * std::cos(phase), amp * std::sin(phase));
      cs.comps.push_back(comp);
    }
  }
  // Buffer order, for cache-friendly spectrum fills (the phases are already drawn).
  std::sort(cs.comps.begin(), cs.comps.end(), [](const Component& a, const Component& b) { return a.idx < b.idx; });
}

void SeaSurface::Impl::Build() {
  const std::vector<CascadeOptions> co = options.EffectiveCascades();
  cascades.resize(co.size());
  for (size_t c = 0; c < co.size(); ++c) {
    Cascade& cs = cascades[c];
    cs.opt = co[c];
    cs.n = co[c].n;
    cs.dx = co[c].length / co[c].n;
    cs.dk = 2 * kPi / co[c].length;
    cs.cr = std::cos(co[c].rotation);
    cs.sr = std::sin(co[c].rotation);
    cs.map.n = cs.n;
    cs.map.mask = cs.n - 1;
    cs.map.a = cs.cr / cs.dx;
    cs.map.b = cs.sr / cs.dx;
  }
  {
    double cells = 0;
    for (const CascadeOptions& c : co) cells += static_cast<double>(c.n) * c.n;
    parallel = cells >= 2.0 * 512 * 512;
  }
#pragma omp parallel for schedule(dynamic, 1) if (parallel)
  for (int c = 0; c < static_cast<int>(cascades.size()); ++c) BuildCascade(c);

  // Plane waves: one component each (amplitudes of waves in the same cell add).
  for (const PlaneWave& w : options.plane_waves) {
    int c;
    int64_t ix, iy;
    LocatePlaneWave(co, w, &c, &ix, &iy);  // validated by Check
    Cascade& cs = cascades[c];
    const int64_t mask = cs.n - 1;
    const int32_t idx = static_cast<int32_t>((ix & mask) * cs.n + (iy & mask));
    if (c == 0 && options.second_order) coarse_all.push_back({std::abs(w.amplitude), idx});
    if (!InBand(options, std::hypot(w.kx, w.ky))) continue;
    const std::complex<double> a(w.amplitude * std::cos(w.phase), w.amplitude * std::sin(w.phase));
    auto it = std::find_if(cs.comps.begin(), cs.comps.end(), [&](const Component& x) { return x.idx == idx; });
    if (it != cs.comps.end()) {
      it->a += a;
      continue;
    }
    const double gx = cs.dk * ix, gy = cs.dk * iy;
    Component comp;
    comp.idx = idx;
    comp.midx = static_cast<int32_t>(((-ix) & mask) * cs.n + ((-iy) & mask));
    comp.kx = static_cast<float>(cs.cr * gx - cs.sr * gy);
    comp.ky = static_cast<float>(cs.sr * gx + cs.cr * gy);
    comp.k = static_cast<float>(cs.dk * std::hypot(static_cast<double>(ix), static_cast<double>(iy)));
    comp.omega = DispersionOmega(comp.k, options.depth);
    comp.a = a;
    cs.comps.push_back(comp);
  }

  variance = 0;
  for (size_t c = 0; c < cascades.size(); ++c) {
    Cascade& cs = cascades[c];
    for (const Component& comp : cs.comps) variance += 0.5 * std::norm(comp.a);
    if (cs.comps.empty()) continue;
    active.push_back(static_cast<int>(c));
    if (c > 0) fine.push_back(static_cast<int>(c));
    cs.half.resize(cs.comps.size());
    cs.grid.assign(static_cast<size_t>(cs.n) * cs.n * 4, 0.0f);
    for (FftBuffer& b : cs.buf) b.Allocate(cs.n);
  }
  coarse_active = !cascades.empty() && !cascades[0].comps.empty();
  double cells = 0;
  for (int c : active) cells += static_cast<double>(cascades[c].n) * cascades[c].n;
  parallel = cells >= 2.0 * 512 * 512;

  if (options.second_order && coarse_active) BuildBoundWaves();
}

void SeaSurface::Impl::RunJob(int ci, int b) {
  Cascade& cs = cascades[ci];
  const size_t nn = static_cast<size_t>(cs.n) * cs.n;
  cfloat* P = cs.buf[b].c();
  std::memset(static_cast<void*>(P), 0, nn * sizeof(cfloat));
  const size_t m = cs.comps.size();
  if (b == 0) {  // eta + i eta_X
    for (size_t i = 0; i < m; ++i) {
      const Component& c = cs.comps[i];
      const cfloat g = cs.half[i];
      P[c.idx] += g * (1.0f - c.kx);
      P[c.midx] += std::conj(g) * (1.0f + c.kx);
    }
  } else {  // eta_Y + i deta_dt
    for (size_t i = 0; i < m; ++i) {
      const Component& c = cs.comps[i];
      const cfloat g = cs.half[i];
      const cfloat f(static_cast<float>(c.omega), c.ky);
      P[c.idx] += Mul(g, f);
      P[c.midx] -= Mul(std::conj(g), f);
    }
  }
  if (ci == 0 && bound) AddBoundWaves(b, P);
  cs.buf[b].Execute();
  float* G = cs.grid.data() + 2 * b;
  for (size_t p = 0; p < nn; ++p) {
    G[4 * p] = P[p].real();
    G[4 * p + 1] = P[p].imag();
  }
}

void SeaSurface::Impl::BuildBoundWaves() {
  const Cascade& cs = cascades[0];
  const int n = cs.n;
  // The interacting waves: the strongest of the unlimited sea (ties by cell), so that a
  // band-limited sea binds the same waves as the unlimited one within its band.
  std::sort(coarse_all.begin(), coarse_all.end(),
            [](const auto& a, const auto& b) { return a.first != b.first ? a.first > b.first : a.second < b.second; });
  std::vector<int32_t> strongest;
  for (size_t i = 0; i < coarse_all.size() && i < static_cast<size_t>(options.second_order_waves); ++i)
    strongest.push_back(coarse_all[i].second);
  std::sort(strongest.begin(), strongest.end());
  std::vector<FreeWave> waves;
  double kept = 0, all = 0;
  strong.assign(cs.comps.size(), 0);
  for (size_t i = 0; i < cs.comps.size(); ++i) {
    const Component& c = cs.comps[i];
    all += std::norm(c.a);
    if (!std::binary_search(strongest.begin(), strongest.end(), c.idx)) continue;
    strong[i] = 1;
    kept += std::norm(c.a);
    const int jx = c.idx / n, jy = c.idx % n;  // the buffer is transposed: idx = jx n + jy
    FreeWave w;
    w.ix = jx < n / 2 ? jx : jx - n;
    w.iy = jy < n / 2 ? jy : jy - n;
    w.kx = c.kx, w.ky = c.ky, w.omega = c.omega, w.a = c.a;
    waves.push_back(w);
  }
  BoundWaveOptions bo;
  bo.max_waves = options.second_order_waves;
  bo.depth = options.depth;
  bo.g = kGravity;
  if (options.band_k_max > 0) bo.k_max = options.band_k_max;
  if (options.band_omega_max > 0) bo.omega_max = options.band_omega_max;
  bound = std::make_unique<BoundWaves>(waves, n / 2, bo);
  bound_retained = all > 0 ? kept / all : 0.0;
  coarse_all.clear();
  coarse_all.shrink_to_fit();
  const int64_t mask = n - 1;
  for (const BoundCell& c : bound->cells()) {
    bound_idx.push_back(static_cast<int32_t>((c.ix & mask) * n + (c.iy & mask)));
    bound_midx.push_back(static_cast<int32_t>(((-c.ix) & mask) * n + ((-c.iy) & mask)));
  }
}

// The bound waves into the packed spectrum P of job b (as RunJob's linear part: b = 0 holds
// eta + i eta_X, b = 1 eta_Y + i deta_dt). A real field Re sum f e^{iK.x} has the half
// coefficient f / 2 at K and its conjugate at -K.
void SeaSurface::Impl::AddBoundWaves(int b, cfloat* P) const {
  const std::vector<BoundCell>& cells = bound->cells();
  for (size_t c = 0; c < cells.size(); ++c) {
    const cfloat h = 0.5f * bound_now.eta[c];
    const float kx = static_cast<float>(cells[c].kx), ky = static_cast<float>(cells[c].ky);
    if (b == 0) {
      P[bound_idx[c]] += Mul(h, cfloat(1.0f - kx, 0.0f));
      P[bound_midx[c]] += Mul(std::conj(h), cfloat(1.0f + kx, 0.0f));
    } else {
      const cfloat ht = 0.5f * bound_now.eta_t[c];
      P[bound_idx[c]] += Mul(h, cfloat(0.0f, ky)) + Mul(ht, cfloat(0.0f, 1.0f));
      P[bound_midx[c]] += Mul(std::conj(h), cfloat(0.0f, -ky)) + Mul(std::conj(ht), cfloat(0.0f, 1.0f));
    }
  }
}

// grad phi2 at level z into the packed spectrum P (b = 0: u + i v, b = 1: w), with the
// profiles cosh(|K|(z+h))/cosh(|K|h) (horizontal) and sinh(|K|(z+h))/cosh(|K|h) (vertical).
void SeaSurface::Impl::AddBoundVelocities(const VelocityLevel& level, int b, cfloat* P) const {
  const bool deep = !(options.depth > 0) || !std::isfinite(options.depth);
  const double h = options.depth, z = level.z;
  const std::vector<BoundCell>& cells = bound->cells();
  for (size_t c = 0; c < cells.size(); ++c) {
    const double K = std::hypot(cells[c].kx, cells[c].ky);
    double fc, fs;
    if (deep) {
      fc = fs = std::exp(K * z);
    } else {
      const double e1 = std::exp(K * z), e2 = std::exp(-K * (z + 2 * h)), d = 1 + std::exp(-2 * K * h);
      fc = (e1 + e2) / d;
      fs = (e1 - e2) / d;
    }
    const cfloat hp = 0.5f * bound_now.phi[c];
    if (b == 0) {  // u + i v = (i K_x + i (i K_y)) f_c phi
      const float ux = static_cast<float>(cells[c].kx * fc), uy = static_cast<float>(cells[c].ky * fc);
      P[bound_idx[c]] += Mul(hp, cfloat(-uy, ux));
      P[bound_midx[c]] += Mul(std::conj(hp), cfloat(uy, -ux));
    } else {  // w = |K| f_s phi
      const float fw = static_cast<float>(K * fs);
      P[bound_idx[c]] += fw * hp;
      P[bound_midx[c]] += fw * std::conj(hp);
    }
  }
}

void SeaSurface::Impl::Bounds() {
  fine_bound = 0;
  for (int c : fine) {
    const Cascade& cs = cascades[c];
    const int64_t nn = static_cast<int64_t>(cs.n) * cs.n;
    const float* G = cs.grid.data();
    float mx = 0;
#pragma omp parallel for reduction(max : mx) schedule(static) if (nn >= 512 * 512)
    for (int64_t p = 0; p < nn; ++p) mx = std::max(mx, std::abs(G[4 * p]));
    cascades[c].max_abs_eta = mx;
    fine_bound += mx;
  }
  max_abs = fine_bound;
  max_slope = 0;
  if (!coarse_active) return;
  const Cascade& cs = cascades[0];
  const int n = cs.n;
  const int64_t mask = n - 1;
  const float* G = cs.grid.data();
  // Maxima of |eta|, |D_xx eta|, |D_yy eta| and of the squared norms of the slope vector and
  // of its second differences.
  float h = 0, hxx = 0, hyy = 0, s2 = 0, sxx2 = 0, syy2 = 0;
#pragma omp parallel for reduction(max : h, hxx, hyy, s2, sxx2, syy2) schedule(static) if (n >= 512)
  for (int jy = 0; jy < n; ++jy) {
    const float* rm = G + 4 * (((jy - 1) & mask) * n);
    const float* r0 = G + 4 * (static_cast<int64_t>(jy) * n);
    const float* rp = G + 4 * (((jy + 1) & mask) * n);
    for (int jx = 0; jx < n; ++jx) {
      const int64_t xm = 4 * ((jx - 1) & mask), x0 = 4 * jx, xp = 4 * ((jx + 1) & mask);
      h = std::max(h, std::abs(r0[x0]));
      hxx = std::max(hxx, std::abs(r0[xp] - 2 * r0[x0] + r0[xm]));
      hyy = std::max(hyy, std::abs(rp[x0] - 2 * r0[x0] + rm[x0]));
      s2 = std::max(s2, r0[x0 + 1] * r0[x0 + 1] + r0[x0 + 2] * r0[x0 + 2]);
      const float ax = r0[xp + 1] - 2 * r0[x0 + 1] + r0[xm + 1], ay = r0[xp + 2] - 2 * r0[x0 + 2] + r0[xm + 2];
      const float bx = rp[x0 + 1] - 2 * r0[x0 + 1] + rm[x0 + 1], by = rp[x0 + 2] - 2 * r0[x0 + 2] + rm[x0 + 2];
      sxx2 = std::max(sxx2, ax * ax + ay * ay);
      syy2 = std::max(syy2, bx * bx + by * by);
    }
  }
  const double s = std::sqrt(s2), sxx = std::sqrt(sxx2), syy = std::sqrt(syy2);
  // Catmull-Rom overshoot over the convex part: x pass <= D_xx / 8, y pass <= 1.25 D_yy / 8
  // (or the other order); 1e-6 relative slack for float rounding.
  const double oh = std::min(hxx + 1.25 * hyy, 1.25 * hxx + hyy) / 8;
  const double os = std::min(sxx + 1.25 * syy, 1.25 * sxx + syy) / 8;
  cascades[0].max_abs_eta = h;
  max_abs = (h + oh) * (1 + 1e-6) + fine_bound;
  max_slope = (s + os) * (1 + 1e-6);
}

void SeaSurface::Impl::PrepareLevel(VelocityLevel* level) {
  const double z = level->z;
  const bool deep = !(options.depth > 0) || !std::isfinite(options.depth);
  const double h = options.depth;
  level->grids.assign(cascades.size(), {});
  std::vector<std::pair<int, int>> jobs;
  for (int b = 0; b < 2; ++b)
    for (int c : active) {
      if (z < 0 && std::exp(cascades[c].opt.k_min * z) < 1e-6) continue;
      if (level->dz && bound && c != 0) continue;  // the Taylor term of the interacting waves only (see .h)
      jobs.push_back({c, b});
      if (b == 0) level->grids[c].assign(static_cast<size_t>(cascades[c].n) * cascades[c].n * 4, 0.0f);
    }
#pragma omp parallel for schedule(dynamic, 1) if (parallel)
  for (int j = 0; j < static_cast<int>(jobs.size()); ++j) {
    const int ci = jobs[j].first, b = jobs[j].second;
    Cascade& cs = cascades[ci];
    const size_t nn = static_cast<size_t>(cs.n) * cs.n;
    cfloat* P = cs.buf[b].c();
    std::memset(static_cast<void*>(P), 0, nn * sizeof(cfloat));
    const bool strong_only = level->dz && bound && ci == 0;
    for (size_t i = 0; i < cs.comps.size(); ++i) {
      if (strong_only && !strong[i]) continue;
      const Component& c = cs.comps[i];
      const double k = c.k;
      double ch, sh;  // cosh(k(z+h))/sinh(kh), sinh(k(z+h))/sinh(kh), overflow-free
      if (deep) {
        ch = sh = std::exp(k * z);
      } else {
        const double e1 = std::exp(k * z), e2 = std::exp(-k * (z + 2 * h)), d = 1 - std::exp(-2 * k * h);
        ch = (e1 + e2) / d;
        sh = (e1 - e2) / d;
      }
      if (level->dz) {  // d/dz of the profiles: k sinh(.)/sinh(kh) and k cosh(.)/sinh(kh)
        std::swap(ch, sh);
        ch *= k;
        sh *= k;
      }
      const cfloat g = cs.half[i];
      if (b == 0) {  // u + i v
        const float fu = static_cast<float>(c.omega * ch / k);
        const cfloat dir(c.kx * fu, c.ky * fu);
        P[c.idx] += Mul(g, dir);
        P[c.midx] += Mul(std::conj(g), dir);
      } else {  // w
        const float fw = static_cast<float>(c.omega * sh);
        P[c.idx] += cfloat(g.imag() * fw, -g.real() * fw);   // -i fw g
        P[c.midx] += cfloat(g.imag() * fw, g.real() * fw);   // i fw conj(g)
        if (strong_only) {  // the interacting waves' eta in the free imaginary part: i eta
          P[c.idx] += cfloat(-g.imag(), g.real());
          P[c.midx] += cfloat(g.imag(), g.real());
        }
      }
    }
    if (ci == 0 && bound && !level->dz) AddBoundVelocities(*level, b, P);
    cs.buf[b].Execute();
    float* G = level->grids[ci].data() + 2 * b;
    for (size_t p = 0; p < nn; ++p) {
      G[4 * p] = P[p].real();
      G[4 * p + 1] = P[p].imag();
    }
  }
}

// ---- public -------------------------------------------------------------------------------
SeaSurface::SeaSurface(const SeaOptions& options) {
  options.Check();
  impl_ = std::make_unique<Impl>(options);
  impl_->Build();
  SetTime(0);
}

SeaSurface::~SeaSurface() = default;

void SeaSurface::SetTime(double t) {
  WHVS_CHECK(std::isfinite(t), "SeaSurface::SetTime: time must be finite (s), got ", t);
  Impl& m = *impl_;
  m.t = t;
  m.velocities.clear();
  for (int c : m.active) {
    Cascade& cs = m.cascades[c];
    const int64_t nc = static_cast<int64_t>(cs.comps.size());
#pragma omp parallel for schedule(static) if (nc > 50000)
    for (int64_t i = 0; i < nc; ++i) {
      double s, co;
      FastSinCos(cs.comps[i].omega * t, &s, &co);
      const std::complex<double> a = cs.comps[i].a;  // times e^{-i w t} / 2
      cs.half[i] = cfloat(static_cast<float>(0.5 * (a.real() * co + a.imag() * s)),
                          static_cast<float>(0.5 * (a.imag() * co - a.real() * s)));
    }
  }
  if (m.bound) m.bound->Evaluate(t, &m.bound_now);
  // Jobs ordered so that the two halves of one cascade's grid are not written concurrently.
  std::vector<std::pair<int, int>> jobs;
  for (int b = 0; b < 2; ++b)
    for (int c : m.active) jobs.push_back({c, b});
#pragma omp parallel for schedule(dynamic, 1) if (m.parallel)
  for (int j = 0; j < static_cast<int>(jobs.size()); ++j) m.RunJob(jobs[j].first, jobs[j].second);
  m.Bounds();
}

double SeaSurface::time() const { return impl_->t; }

SurfaceSample SeaSurface::Evaluate(double x, double y) const {
  const Impl& m = *impl_;
  V4 acc = Zero4();
  if (m.coarse_active) {
    const Cascade& c0 = m.cascades[0];
    acc = Bicubic4(c0.grid.data(), c0.map, Locate(c0.map, x, y));
  }
  for (int c : m.fine) {
    const Cascade& cs = m.cascades[c];
    acc = Add4(acc, Bilinear4(cs.grid.data(), cs.map, Locate(cs.map, x, y)));
  }
  alignas(16) float out[4];
  Store4(out, acc);
  return {out[0], out[1], out[2]};
}

SurfaceSample SeaSurface::EvaluateFiltered(double x, double y, const float* slope_weight) const {
  const Impl& m = *impl_;
  V4 acc = Zero4();
  if (m.coarse_active) {
    const Cascade& c0 = m.cascades[0];
    acc = MaddV4(acc, Bicubic4(c0.grid.data(), c0.map, Locate(c0.map, x, y)),
                 Set4(1.f, slope_weight[0], slope_weight[0], 1.f));
  }
  for (int c : m.fine) {
    const Cascade& cs = m.cascades[c];
    acc = MaddV4(acc, Bilinear4(cs.grid.data(), cs.map, Locate(cs.map, x, y)),
                 Set4(1.f, slope_weight[c], slope_weight[c], 1.f));
  }
  alignas(16) float out[4];
  Store4(out, acc);
  return {out[0], out[1], out[2]};
}

void SeaSurface::Prefetch(double x, double y) const {
#if defined(__SSE2__)
  const Impl& m = *impl_;
  for (int c : m.fine) {
    const Cascade& cs = m.cascades[c];
    const CellPos p = Locate(cs.map, x, y);
    const float* g = cs.grid.data();
    const int64_t x0 = (p.ix & cs.map.mask) * 4, x1 = ((p.ix + 1) & cs.map.mask) * 4;
    const int64_t r0 = (p.iy & cs.map.mask) * cs.map.n * 4, r1 = ((p.iy + 1) & cs.map.mask) * cs.map.n * 4;
    _mm_prefetch(reinterpret_cast<const char*>(g + r0 + x0), _MM_HINT_T0);
    _mm_prefetch(reinterpret_cast<const char*>(g + r1 + x0), _MM_HINT_T0);
    // The cell to the right is in the same 64-byte line three times in four (rows are a
    // multiple of 64 bytes apart, so both rows split alike).
    const auto line = [](const float* q) { return reinterpret_cast<uintptr_t>(q) >> 6; };
    if (line(g + r0 + x0) != line(g + r0 + x1)) {
      _mm_prefetch(reinterpret_cast<const char*>(g + r0 + x1), _MM_HINT_T0);
      _mm_prefetch(reinterpret_cast<const char*>(g + r1 + x1), _MM_HINT_T0);
    }
  }
#else
  (void)x, (void)y;
#endif
}

double SeaSurface::Height(double x, double y) const {
  const Impl& m = *impl_;
  float h = 0;
  if (m.coarse_active) {
    const Cascade& c0 = m.cascades[0];
    h = Bicubic1(c0.grid.data(), c0.map, Locate(c0.map, x, y));
  }
  for (int c : m.fine) {
    const Cascade& cs = m.cascades[c];
    h += Bilinear1(cs.grid.data(), cs.map, Locate(cs.map, x, y));
  }
  return h;
}

SurfaceSample SeaSurface::EvaluateCoarse(double x, double y) const { return EvaluateCascade(0, x, y); }

double SeaSurface::HeightCoarse(double x, double y) const {
  const Impl& m = *impl_;
  if (!m.coarse_active) return 0.0;
  const Cascade& c0 = m.cascades[0];
  return Bicubic1(c0.grid.data(), c0.map, Locate(c0.map, x, y));
}

SurfaceSample SeaSurface::EvaluateCascade(int c, double x, double y) const {
  const Impl& m = *impl_;
  WHVS_CHECK(c >= 0 && c < static_cast<int>(m.cascades.size()), "SeaSurface::EvaluateCascade: cascade ", c,
             " out of range [0, ", m.cascades.size(), ")");
  const Cascade& cs = m.cascades[c];
  if (cs.grid.empty()) return {};
  const CellPos p = Locate(cs.map, x, y);
  alignas(16) float out[4];
  Store4(out, c == 0 ? Bicubic4(cs.grid.data(), cs.map, p) : Bilinear4(cs.grid.data(), cs.map, p));
  return {out[0], out[1], out[2]};
}

double SeaSurface::EvaluateDetaDt(double x, double y) const {
  const Impl& m = *impl_;
  float h = 0;
  if (m.coarse_active) {
    const Cascade& c0 = m.cascades[0];
    h = Bicubic1(c0.grid.data() + 3, c0.map, Locate(c0.map, x, y));
  }
  for (int c : m.fine) {
    const Cascade& cs = m.cascades[c];
    h += Bilinear1(cs.grid.data() + 3, cs.map, Locate(cs.map, x, y));
  }
  return h;
}

double SeaSurface::FineHeightBound() const { return impl_->fine_bound; }
double SeaSurface::MaxAbsHeight() const { return impl_->max_abs; }
double SeaSurface::MaxCoarseSlope() const { return impl_->max_slope; }

void SeaSurface::PrepareVelocities(const std::vector<double>& depths) {
  Impl& m = *impl_;
  const bool finite = m.options.depth > 0 && std::isfinite(m.options.depth);
  for (double z : depths) {
    WHVS_CHECK(std::isfinite(z) && z <= 0, "SeaSurface::PrepareVelocities: depth z must be <= 0 m, got ", z);
    WHVS_CHECK(!finite || z >= -m.options.depth, "SeaSurface::PrepareVelocities: z = ", z,
               " m is below the sea bed at -", m.options.depth, " m");
  }
  for (double z : depths) {
    bool have = false;
    for (const VelocityLevel& l : m.velocities) have = have || (l.z == z && !l.dz);
    if (have) continue;
    VelocityLevel level;
    level.z = z;
    m.PrepareLevel(&level);
    m.velocities.push_back(std::move(level));
  }
}

Velocity SeaSurface::EvaluateVelocity(double x, double y, double z) const {
  const Impl& m = *impl_;
  const VelocityLevel* level = nullptr;
  for (const VelocityLevel& l : m.velocities)
    if (!l.dz && std::abs(l.z - z) <= 1e-9 * (1 + std::abs(z))) level = &l;
  WHVS_CHECK(level != nullptr, "SeaSurface::EvaluateVelocity: z = ", z,
             " m was not prepared at t = ", m.t, " s (call PrepareVelocities after SetTime)");
  return m.EvaluateLevel(*level, x, y);
}

void SeaSurface::PrepareSurfaceVelocities() {
  Impl& m = *impl_;
  PrepareVelocities({0.0});
  for (const VelocityLevel& l : m.velocities)
    if (l.dz) return;
  VelocityLevel level;
  level.z = 0;
  level.dz = true;
  m.PrepareLevel(&level);
  m.velocities.push_back(std::move(level));
}

Velocity SeaSurface::EvaluateSurfaceVelocity(double x, double y) const {
  const Impl& m = *impl_;
  const VelocityLevel *at0 = nullptr, *dz = nullptr;
  for (const VelocityLevel& l : m.velocities) {
    if (l.dz) dz = &l;
    else if (l.z == 0) at0 = &l;
  }
  WHVS_CHECK(at0 && dz, "SeaSurface::EvaluateSurfaceVelocity: not prepared at t = ", m.t,
             " s (call PrepareSurfaceVelocities after SetTime)");
  const Velocity v0 = m.EvaluateLevel(*at0, x, y);
  float d[4];
  m.EvaluateLevel4(*dz, x, y, d);
  const double eta = m.bound ? d[3] : Height(x, y);  // with bound waves: the interacting waves' eta
  return {v0.u + eta * d[0], v0.v + eta * d[1], v0.w + eta * d[2]};
}

void SeaSurface::Impl::EvaluateLevel4(const VelocityLevel& level, double x, double y, float* out) const {
  V4 acc = Zero4();
  for (int c : active) {
    const std::vector<float>& g = level.grids[c];
    if (g.empty()) continue;
    const Cascade& cs = cascades[c];
    const CellPos p = Locate(cs.map, x, y);
    acc = Add4(acc, c == 0 ? Bicubic4(g.data(), cs.map, p) : Bilinear4(g.data(), cs.map, p));
  }
  alignas(16) float o[4];
  Store4(o, acc);
  std::copy(o, o + 4, out);
}

Velocity SeaSurface::Impl::EvaluateLevel(const VelocityLevel& level, double x, double y) const {
  float out[4];
  EvaluateLevel4(level, x, y, out);
  return {out[0], out[1], out[2]};
}

double SeaSurface::DiscreteVariance() const { return impl_->variance; }
const SeaOptions& SeaSurface::options() const { return impl_->options; }
double SeaSurface::PeakWavenumber() const { return impl_->model.kp(); }

double SeaSurface::SpectralDensity(double kx, double ky) const {
  return impl_->options.plane_waves.empty() ? impl_->model.F(kx, ky) : 0.0;
}

int SeaSurface::CascadeCount() const { return static_cast<int>(impl_->cascades.size()); }

double SeaSurface::CascadeVariance(int c) const {
  WHVS_CHECK(c >= 0 && c < CascadeCount(), "SeaSurface::CascadeVariance: cascade ", c, " out of range [0, ",
             CascadeCount(), ")");
  double v = 0;
  for (const Component& comp : impl_->cascades[c].comps) v += 0.5 * std::norm(comp.a);
  return v;
}

double SeaSurface::SurfaceVelocityVariance() const {
  const Impl& m = *impl_;
  const bool deep = !(m.options.depth > 0) || !std::isfinite(m.options.depth);
  double v = 0;
  for (const Cascade& cs : m.cascades)
    for (const Component& c : cs.comps) {
      const double t = deep ? 1.0 : std::tanh(c.k * m.options.depth);
      v += 0.5 * std::norm(c.a) * c.omega * c.omega * (1 / (t * t) + 1);
    }
  return v;
}

double SeaSurface::BoundWaveRetainedFraction() const {
  return impl_->bound ? impl_->bound_retained : 0.0;
}

size_t SeaSurface::BoundPairCount() const { return impl_->bound ? impl_->bound->pair_count() : 0; }

size_t SeaSurface::ComponentCount() const {
  size_t n = 0;
  for (const Cascade& c : impl_->cascades) n += c.comps.size();
  return n;
}

}  // namespace whvs
