#include "whvs/hydro/derivatives.h"

#include <fftw3.h>

#include <complex>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>

#include "whvs/core/error.h"
#include "whvs/core/fftw_planner.h"
#include "whvs/waves/psd.h"

namespace whvs {
namespace {

// Mirrored real FFT of n samples (2n periodic), with the i*omega operations of the file comment.
class MirrorFft {
 public:
  explicit MirrorFft(int n) : n_(n), m_(2 * n) {
    buf_ = fftw_alloc_real(m_);
    spec_ = fftw_alloc_complex(n_ + 1);
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    fwd_ = fftw_plan_dft_r2c_1d(m_, buf_, spec_, FFTW_ESTIMATE);
    inv_ = fftw_plan_dft_c2r_1d(m_, spec_, buf_, FFTW_ESTIMATE);
  }
  ~MirrorFft() {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    fftw_destroy_plan(fwd_);
    fftw_destroy_plan(inv_);
    fftw_free(buf_);
    fftw_free(spec_);
  }
  MirrorFft(const MirrorFft&) = delete;
  MirrorFft& operator=(const MirrorFft&) = delete;

  // gain(k) multiplies bin k (complex), then back; h = sample spacing.
  template <typename Gain>
  void Apply(const double* in, size_t stride_in, double* out, size_t stride_out, Gain gain) {
    for (int i = 0; i < n_; ++i) {
      buf_[i] = in[i * stride_in];
      buf_[m_ - 1 - i] = in[i * stride_in];
    }
    fftw_execute(fwd_);
    for (int k = 0; k <= n_; ++k) {
      const std::complex<double> g = gain(k);
      const std::complex<double> c(spec_[k][0], spec_[k][1]);
      const std::complex<double> r = g * c / double(m_);
      spec_[k][0] = r.real();
      spec_[k][1] = r.imag();
    }
    fftw_execute(inv_);
    for (int i = 0; i < n_; ++i) out[i * stride_out] = buf_[i];
  }
  void Derivative(const double* in, size_t si, double* out, size_t so, double h) {
    const double dw = 2 * M_PI / (m_ * h);
    Apply(in, si, out, so, [&](int k) {
      return k == n_ ? std::complex<double>(0, 0) : std::complex<double>(0, dw * k);
    });
  }
  void Integral(const double* in, size_t si, double* out, size_t so, double h, double fc, int order) {
    const double df = 1.0 / (m_ * h);
    Apply(in, si, out, so, [&](int k) {
      if (k == 0 || k == n_) return std::complex<double>(0, 0);
      const double f = df * k;
      const double gain = fc > 0 ? HighPassGain(f, fc, order) : 1.0;
      return std::complex<double>(0, -gain / (2 * M_PI * f));
    });
  }
  void HighPass(const double* in, size_t si, double* out, size_t so, double h, double fc, int order) {
    const double df = 1.0 / (m_ * h);
    Apply(in, si, out, so, [&](int k) { return std::complex<double>(HighPassGain(df * k, fc, order), 0); });
  }

 private:
  int n_, m_;
  double* buf_;
  fftw_complex* spec_;
  fftw_plan fwd_, inv_;
};

// Subtracts the least-squares polynomial of degree 2 in t from x[0..n).
void RemoveQuadratic(double* x, int n) {
  if (n < 3) return;
  // normal equations in s = 2t/(n-1) - 1 (well conditioned)
  double A[3][3] = {}, r[3] = {};
  for (int t = 0; t < n; ++t) {
    const double s = 2.0 * t / (n - 1) - 1, p[3] = {1, s, s * s};
    for (int i = 0; i < 3; ++i) {
      r[i] += p[i] * x[t];
      for (int j = 0; j < 3; ++j) A[i][j] += p[i] * p[j];
    }
  }
  // Gaussian elimination (3x3, symmetric positive definite)
  for (int i = 0; i < 3; ++i)
    for (int k = i + 1; k < 3; ++k) {
      const double m = A[k][i] / A[i][i];
      for (int j = i; j < 3; ++j) A[k][j] -= m * A[i][j];
      r[k] -= m * r[i];
    }
  double c[3];
  for (int i = 2; i >= 0; --i) {
    c[i] = r[i];
    for (int j = i + 1; j < 3; ++j) c[i] -= A[i][j] * c[j];
    c[i] /= A[i][i];
  }
  for (int t = 0; t < n; ++t) {
    const double s = 2.0 * t / (n - 1) - 1;
    x[t] -= c[0] + c[1] * s + c[2] * s * s;
  }
}

// One MirrorFft per thread and length.
MirrorFft& ThreadFft(int n) {
  thread_local std::map<int, std::unique_ptr<MirrorFft>> cache;
  auto& p = cache[n];
  if (!p) p = std::make_unique<MirrorFft>(n);
  return *p;
}

// Spectral derivative of n >= 3 samples: the straight line through the end values is removed,
// the rest g (zero at both ends) extended oddly about the end samples (period 2(n-1)), which
// keeps g and g' continuous (only g'' jumps), differentiated by i*omega, and the line's slope
// added back. Accurate up to the record ends, unlike the even (mirror) extension whose
// derivative vanishes there.
class OddDerivative {
 public:
  explicit OddDerivative(int n) : n_(n), m_(2 * (n - 1)) {
    buf_ = fftw_alloc_real(m_);
    spec_ = fftw_alloc_complex(m_ / 2 + 1);
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    fwd_ = fftw_plan_dft_r2c_1d(m_, buf_, spec_, FFTW_ESTIMATE);
    inv_ = fftw_plan_dft_c2r_1d(m_, spec_, buf_, FFTW_ESTIMATE);
  }
  ~OddDerivative() {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    fftw_destroy_plan(fwd_);
    fftw_destroy_plan(inv_);
    fftw_free(buf_);
    fftw_free(spec_);
  }
  OddDerivative(const OddDerivative&) = delete;
  OddDerivative& operator=(const OddDerivative&) = delete;
  void Derivative(const double* in, size_t si, double* out, size_t so, double h) {
    const double f0 = in[0], f1 = in[(n_ - 1) * si];
    for (int i = 0; i < n_; ++i) {
      const double g = in[i * si] - (f0 + (f1 - f0) * i / (n_ - 1));
      buf_[i] = g;
      if (i > 0 && i < n_ - 1) buf_[m_ - i] = -g;
    }
    fftw_execute(fwd_);
    const int nb = m_ / 2;
    const double dw = 2 * M_PI / (m_ * h);
    for (int k = 0; k <= nb; ++k) {
      const std::complex<double> c(spec_[k][0], spec_[k][1]);
      const std::complex<double> r = k == nb ? 0.0 : std::complex<double>(0, dw * k) * c / double(m_);
      spec_[k][0] = r.real();
      spec_[k][1] = r.imag();
    }
    fftw_execute(inv_);
    const double slope = (f1 - f0) / ((n_ - 1) * h);
    for (int i = 0; i < n_; ++i) out[i * so] = buf_[i] + slope;
  }

 private:
  int n_, m_;
  double* buf_;
  fftw_complex* spec_;
  fftw_plan fwd_, inv_;
};

OddDerivative& ThreadDerivative(int n) {
  thread_local std::map<int, std::unique_ptr<OddDerivative>> cache;
  auto& p = cache[n];
  if (!p) p = std::make_unique<OddDerivative>(n);
  return *p;
}

// Applies op(series_in, series_out) to every cell's time series, in blocks of consecutive
// cells so that the gathers read contiguous memory.
template <typename Op>
void ForEachSeries(const GridRecord& in, GridRecord* out, Op op) {
  const size_t cells = in.frame_size();
  const int nt = in.nt;
  constexpr int kBlock = 16;
  const long blocks = long((cells + kBlock - 1) / kBlock);
#pragma omp parallel
  {
    std::vector<double> a(size_t(nt) * kBlock), b(size_t(nt) * kBlock);
#pragma omp for schedule(dynamic, 16)
    for (long blk = 0; blk < blocks; ++blk) {
      const size_t c0 = size_t(blk) * kBlock, c1 = std::min(cells, c0 + kBlock);
      const int w = int(c1 - c0);
      for (int t = 0; t < nt; ++t) {
        const float* src = in.data.data() + size_t(t) * cells + c0;
        for (int c = 0; c < w; ++c) a[size_t(c) * nt + t] = src[c];
      }
      for (int c = 0; c < w; ++c) op(a.data() + size_t(c) * nt, b.data() + size_t(c) * nt);
      for (int t = 0; t < nt; ++t) {
        float* dst = out->data.data() + size_t(t) * cells + c0;
        for (int c = 0; c < w; ++c) dst[c] = float(b[size_t(c) * nt + t]);
      }
    }
  }
}

// Finite-difference derivative of n samples with spacing h (strided).
template <typename T>
void FdDerivative(const T* f, size_t s, int n, double h, bool fourth, T* out, size_t so) {
  if (n == 1) {
    out[0] = 0;
    return;
  }
  if (n == 2) {
    out[0] = out[so] = T((f[s] - f[0]) / h);
    return;
  }
  for (int i = 1; i < n - 1; ++i) {
    if (fourth && i >= 2 && i < n - 2)
      out[i * so] = T((-f[(i + 2) * s] + 8.0 * f[(i + 1) * s] - 8.0 * f[(i - 1) * s] + f[(i - 2) * s]) / (12 * h));
    else
      out[i * so] = T((f[(i + 1) * s] - f[(i - 1) * s]) / (2 * h));
  }
  out[0] = T((-3.0 * f[0] + 4.0 * f[s] - f[2 * s]) / (2 * h));
  out[(n - 1) * so] = T((3.0 * f[(n - 1) * s] - 4.0 * f[(n - 2) * s] + f[(n - 3) * s]) / (2 * h));
}

}  // namespace

std::string ToString(TimeDerivative d) {
  switch (d) {
    case TimeDerivative::kBackward3: return "backward3";
    case TimeDerivative::kCentral2: return "central2";
    case TimeDerivative::kSpectral: return "spectral";
  }
  return "?";
}
std::string ToString(SpaceDerivative d) {
  switch (d) {
    case SpaceDerivative::kCentral2: return "central2";
    case SpaceDerivative::kCentral4: return "central4";
    case SpaceDerivative::kSpectral: return "spectral";
  }
  return "?";
}
TimeDerivative ParseTimeDerivative(const std::string& name, const std::string& what) {
  if (name == "backward3") return TimeDerivative::kBackward3;
  if (name == "central2") return TimeDerivative::kCentral2;
  if (name == "spectral") return TimeDerivative::kSpectral;
  WHVS_THROW(what, ": unknown time derivative '", name, "' (expected backward3, central2 or spectral)");
}
SpaceDerivative ParseSpaceDerivative(const std::string& name, const std::string& what) {
  if (name == "central2") return SpaceDerivative::kCentral2;
  if (name == "central4") return SpaceDerivative::kCentral4;
  if (name == "spectral") return SpaceDerivative::kSpectral;
  WHVS_THROW(what, ": unknown space derivative '", name, "' (expected central2, central4 or spectral)");
}

double HighPassGain(double f_hz, double cutoff_hz, int order) {
  if (cutoff_hz <= 0) return f_hz == 0 ? 0.0 : 1.0;
  const double r2p = std::pow(std::abs(f_hz) / cutoff_hz, 2 * order);
  return r2p / (1 + r2p);
}

GridRecord TimeDerivativeOf(const GridRecord& f, TimeDerivative scheme) {
  GridRecord out = f.SameShape();
  const int nt = f.nt;
  const size_t cells = f.frame_size();
  if (nt < 3) {
    WHVS_CHECK(nt >= 2 || cells == 0, "time derivative: need at least 2 frames, got ", nt);
  }
  if (scheme == TimeDerivative::kSpectral) {
    ForEachSeries(f, &out, [&](const double* a, double* b) { ThreadDerivative(nt).Derivative(a, 1, b, 1, f.dt); });
    return out;
  }
  const double h = f.dt;
#pragma omp parallel for schedule(static)
  for (int t = 0; t < nt; ++t) {
    float* o = out.frame(t);
    auto F = [&](int tt, size_t c) { return double(f.data[size_t(tt) * cells + c]); };
    for (size_t c = 0; c < cells; ++c) {
      double d;
      if (nt == 2) d = (F(1, c) - F(0, c)) / h;
      else if (scheme == TimeDerivative::kBackward3) {
        if (t >= 2) d = (3 * F(t, c) - 4 * F(t - 1, c) + F(t - 2, c)) / (2 * h);
        else if (t == 1) d = (F(2, c) - F(0, c)) / (2 * h);
        else d = (-3 * F(0, c) + 4 * F(1, c) - F(2, c)) / (2 * h);
      } else {
        if (t > 0 && t < nt - 1) d = (F(t + 1, c) - F(t - 1, c)) / (2 * h);
        else if (t == 0) d = (-3 * F(0, c) + 4 * F(1, c) - F(2, c)) / (2 * h);
        else d = (3 * F(t, c) - 4 * F(t - 1, c) + F(t - 2, c)) / (2 * h);
      }
      o[c] = float(d);
    }
  }
  return out;
}

void SpatialGradient(const float* f, int ny, int nx, double dx, double dy, SpaceDerivative scheme, float* fx,
                     float* fy) {
  if (scheme != SpaceDerivative::kSpectral) {
    const bool fourth = scheme == SpaceDerivative::kCentral4;
    for (int j = 0; j < ny; ++j) FdDerivative(f + size_t(j) * nx, 1, nx, dx, fourth, fx + size_t(j) * nx, 1);
    for (int i = 0; i < nx; ++i) FdDerivative(f + i, size_t(nx), ny, dy, fourth, fy + i, size_t(nx));
    return;
  }
  std::vector<double> a(std::max(nx, ny)), b(std::max(nx, ny));
  if (nx >= 3) {
    OddDerivative& fft = ThreadDerivative(nx);
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) a[i] = f[size_t(j) * nx + i];
      fft.Derivative(a.data(), 1, b.data(), 1, dx);
      for (int i = 0; i < nx; ++i) fx[size_t(j) * nx + i] = float(b[i]);
    }
  } else {
    for (int j = 0; j < ny; ++j) FdDerivative(f + size_t(j) * nx, 1, nx, dx, false, fx + size_t(j) * nx, 1);
  }
  if (ny >= 3) {
    OddDerivative& fft = ThreadDerivative(ny);
    for (int i = 0; i < nx; ++i) {
      for (int j = 0; j < ny; ++j) a[j] = f[size_t(j) * nx + i];
      fft.Derivative(a.data(), 1, b.data(), 1, dy);
      for (int j = 0; j < ny; ++j) fy[size_t(j) * nx + i] = float(b[j]);
    }
  } else {
    for (int i = 0; i < nx; ++i) FdDerivative(f + i, size_t(nx), ny, dy, false, fy + i, size_t(nx));
  }
}

GridRecord IntegrateInTime(const GridRecord& f, double cutoff_hz, int order) {
  WHVS_CHECK(order >= 1, "time integral: filter order must be >= 1, got ", order);
  WHVS_CHECK(cutoff_hz > 0, "time integral: cut-off frequency must be > 0 Hz, got ", cutoff_hz);
  GridRecord out = f.SameShape();
  const int nt = f.nt;
  // 1. The running integral F(t) = ∫ f from half a step before the first sample, spectrally:
  //    the mirrored spectrum of f - mean(f) divided by i omega (the integral of an even extension
  //    is odd about the mirror points, so it vanishes there), plus mean(f) (t + dt/2).
  // 2. The least-squares quadratic in t is removed: an offset of eta makes F a ramp, a linear
  //    trend of eta a parabola; both are removed exactly. (A wave projects onto a quadratic by
  //    O(1 / (omega T_record)) of its amplitude, mostly near the record ends.)
  // 3. H(f) on the evenly mirrored result removes the integration constant and what is left below
  //    f_c (the regularization of the 1/omega singularity).
  ForEachSeries(f, &out, [&](const double* a, double* b) {
    MirrorFft& fft = ThreadFft(nt);
    double mean = 0;
    for (int t = 0; t < nt; ++t) mean += a[t];
    mean /= nt;
    fft.Integral(a, 1, b, 1, f.dt, 0, order);
    for (int t = 0; t < nt; ++t) b[t] += mean * (t + 0.5) * f.dt;
    RemoveQuadratic(b, nt);
    fft.HighPass(b, 1, b, 1, f.dt, cutoff_hz, order);
  });
  return out;
}

std::vector<uint8_t> FillMissing(GridRecord* rec) {
  std::vector<uint8_t> missing(rec->data.size(), 0);
  const int ny = rec->ny, nx = rec->nx;
#pragma omp parallel for schedule(dynamic)
  for (int t = 0; t < rec->nt; ++t) {
    float* f = rec->frame(t);
    uint8_t* m = missing.data() + size_t(t) * rec->frame_size();
    size_t nmiss = 0;
    for (size_t c = 0; c < rec->frame_size(); ++c)
      if (!std::isfinite(f[c])) m[c] = 1, ++nmiss;
    if (nmiss == 0) continue;
    if (nmiss == rec->frame_size()) continue;  // filled in time below
    // Push: pyramid of weighted sums.
    struct Level {
      int ny, nx;
      std::vector<double> v, w;
    };
    std::vector<Level> levels;
    levels.push_back({ny, nx, std::vector<double>(rec->frame_size()), std::vector<double>(rec->frame_size())});
    for (size_t c = 0; c < rec->frame_size(); ++c) {
      levels[0].w[c] = m[c] ? 0 : 1;
      levels[0].v[c] = m[c] ? 0 : f[c];
    }
    auto has_gap = [](const Level& L) {
      return std::any_of(L.w.begin(), L.w.end(), [](double w) { return w <= 0; });
    };
    while (has_gap(levels.back()) && (levels.back().nx > 1 || levels.back().ny > 1)) {
      const Level& L = levels.back();
      Level C{(L.ny + 1) / 2, (L.nx + 1) / 2, {}, {}};
      C.v.assign(size_t(C.ny) * C.nx, 0);
      C.w.assign(size_t(C.ny) * C.nx, 0);
      for (int j = 0; j < L.ny; ++j)
        for (int i = 0; i < L.nx; ++i) {
          const size_t p = size_t(j) * L.nx + i, q = size_t(j / 2) * C.nx + i / 2;
          C.v[q] += L.w[p] * L.v[p];
          C.w[q] += L.w[p];
        }
      for (size_t q = 0; q < C.v.size(); ++q)
        if (C.w[q] > 0) C.v[q] /= C.w[q], C.w[q] = 1;
      levels.push_back(std::move(C));
    }
    // Pull: fill each level's gaps from the (filled) coarser level, bilinearly.
    for (int l = int(levels.size()) - 2; l >= 0; --l) {
      Level& L = levels[l];
      const Level& C = levels[l + 1];
      for (int j = 0; j < L.ny; ++j)
        for (int i = 0; i < L.nx; ++i) {
          const size_t p = size_t(j) * L.nx + i;
          if (L.w[p] > 0) continue;
          const double y = std::clamp((j + 0.5) / 2 - 0.5, 0.0, double(C.ny - 1));
          const double x = std::clamp((i + 0.5) / 2 - 0.5, 0.0, double(C.nx - 1));
          const int j0 = std::min(int(y), C.ny - 1), i0 = std::min(int(x), C.nx - 1);
          const int j1 = std::min(j0 + 1, C.ny - 1), i1 = std::min(i0 + 1, C.nx - 1);
          const double fy = y - j0, fx = x - i0;
          auto V = [&](int jj, int ii) { return C.v[size_t(jj) * C.nx + ii]; };
          L.v[p] = (1 - fy) * ((1 - fx) * V(j0, i0) + fx * V(j0, i1)) + fy * ((1 - fx) * V(j1, i0) + fx * V(j1, i1));
        }
    }
    std::vector<double>& v = levels[0].v;
    // Laplace smoothing of the filled cells only.
    for (int sweep = 0; sweep < 30; ++sweep)
      for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
          const size_t p = size_t(j) * nx + i;
          if (!m[p]) continue;
          double s = 0;
          int n = 0;
          if (i > 0) s += v[p - 1], ++n;
          if (i < nx - 1) s += v[p + 1], ++n;
          if (j > 0) s += v[p - nx], ++n;
          if (j < ny - 1) s += v[p + nx], ++n;
          if (n) v[p] = s / n;
        }
    for (size_t c = 0; c < rec->frame_size(); ++c)
      if (m[c]) f[c] = float(v[c]);
  }
  // Frames with no valid cell: linear interpolation in time between the nearest frames that
  // have data (held constant before the first / after the last); all zero if none has.
  std::vector<int> has(rec->nt, 0);
  for (int t = 0; t < rec->nt; ++t)
    for (size_t c = 0; c < rec->frame_size() && !has[t]; ++c) has[t] = !missing[size_t(t) * rec->frame_size() + c];
  int prev = -1;
  for (int t = 0; t < rec->nt; ++t) {
    if (has[t]) {
      prev = t;
      continue;
    }
    int next = t + 1;
    while (next < rec->nt && !has[next]) ++next;
    float* f = rec->frame(t);
    for (size_t c = 0; c < rec->frame_size(); ++c) {
      if (prev < 0 && next >= rec->nt) f[c] = 0.f;
      else if (prev < 0) f[c] = rec->frame(next)[c];
      else if (next >= rec->nt) f[c] = rec->frame(prev)[c];
      else {
        const double w = double(t - prev) / (next - prev);
        f[c] = float((1 - w) * rec->frame(prev)[c] + w * rec->frame(next)[c]);
      }
    }
  }
  return missing;
}

double RecordPeakFrequency(const GridRecord& f) {
  if (f.nt < 16 || f.frame_size() == 0) return 0;
  WelchOptions wo;
  wo.segment_length = std::min(256, f.nt - f.nt % 2);
  const size_t cells = f.frame_size();
  const size_t step = std::max<size_t>(1, cells / 400);
  Psd mean;
  int used = 0;
  std::vector<double> x(f.nt);
  for (size_t c = 0; c < cells; c += step) {
    bool ok = true;
    for (int t = 0; t < f.nt; ++t) {
      x[t] = f.data[size_t(t) * cells + c];
      ok = ok && std::isfinite(x[t]);
    }
    if (!ok) continue;
    Psd p = WelchPsd(x, 1.0 / f.dt, wo);
    if (used == 0) mean = p;
    else
      for (size_t k = 0; k < p.S.size(); ++k) mean.S[k] += p.S[k];
    ++used;
  }
  if (used == 0) return 0;
  return PeakFrequency(mean);
}

}  // namespace whvs
