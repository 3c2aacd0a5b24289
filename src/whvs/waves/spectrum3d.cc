// 3D wavenumber-frequency spectrum and directional spectrum (see spectrum3d.h).
#include "whvs/waves/spectrum3d.h"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>

#include "whvs/core/error.h"
#include "whvs/core/fftw_planner.h"

namespace whvs {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kG = 9.81;

std::vector<double> PeriodicHann(int n) {
  std::vector<double> w(n);
  for (int i = 0; i < n; ++i) w[i] = 0.5 - 0.5 * std::cos(2 * kPi * i / n);
  return w;
}

double WrapAngle(double a) {
  a = std::fmod(a, 2 * kPi);
  return a < 0 ? a + 2 * kPi : a;
}

struct FftwfFree {
  void operator()(float* p) const { fftwf_free(p); }
};

}  // namespace

double WavenumberFromOmega(double omega, double depth) {
  if (!(omega > 0)) return 0;
  const double k_deep = omega * omega / kG;
  if (!(depth > 0)) return k_deep;
  double k = std::max(k_deep, omega / std::sqrt(kG * depth));  // shallow-water start
  for (int it = 0; it < 60; ++it) {
    const double th = std::tanh(k * depth);
    const double f = kG * k * th - omega * omega;
    const double d = kG * th + kG * k * depth * (1 - th * th);
    const double step = f / d;
    k -= step;
    if (std::abs(step) < 1e-14 * k) break;
  }
  return k;
}

double GroupVelocityAt(double k, double depth) {
  if (!(k > 0)) return std::sqrt(kG * std::max(depth, 0.0));
  if (!(depth > 0)) return 0.5 * std::sqrt(kG / k);
  const double th = std::tanh(k * depth);
  const double w = std::sqrt(kG * k * th);
  return (kG * th + kG * k * depth * (1 - th * th)) / (2 * w);
}

double CosineSpreadSigma(double s) { return std::sqrt(2 / (s + 1)); }

void Spectrum3dOptions::Check() const {
  WHVS_CHECK(theta_bins >= 8 && theta_bins <= 3600, "spectrum3d.theta_bins: must be in [8, 3600], got ", theta_bins);
  WHVS_CHECK(std::isfinite(depth), "spectrum3d.depth: must be finite (m; <= 0 = deep water)");
  WHVS_CHECK(shell_halfwidth > 0 && shell_halfwidth < 50, "spectrum3d.shell_halfwidth: must be in (0, 50) bins, got ",
             shell_halfwidth);
  WHVS_CHECK(min_valid_fraction > 0 && min_valid_fraction <= 1,
             "spectrum3d.min_valid_fraction: must be in (0, 1], got ", min_valid_fraction);
}

GridBox LargestValidBox(const EtaVolume& v, double min_valid_fraction) {
  // Per node: inside the mask and data in enough frames.
  std::vector<int> count(size_t(v.ny) * v.nx, 0);
  for (int it = 0; it < v.nt; ++it)
    for (size_t i = 0; i < count.size(); ++i) count[i] += std::isfinite(v.eta[size_t(it) * count.size() + i]);
  std::vector<int> height(v.nx, 0);
  GridBox best;
  long best_area = 0;
  for (int iy = 0; iy < v.ny; ++iy) {
    for (int ix = 0; ix < v.nx; ++ix) {
      const bool ok = v.inside(iy, ix) && count[size_t(iy) * v.nx + ix] >= min_valid_fraction * v.nt;
      height[ix] = ok ? height[ix] + 1 : 0;
    }
    // Largest rectangle under the histogram `height` (stack of increasing heights).
    std::vector<int> stack;
    for (int ix = 0; ix <= v.nx; ++ix) {
      const int h = ix < v.nx ? height[ix] : 0;
      while (!stack.empty() && height[stack.back()] >= h) {
        const int top = stack.back();
        stack.pop_back();
        const int left = stack.empty() ? 0 : stack.back() + 1;
        const long area = long(height[top]) * (ix - left);
        if (area > best_area) {
          best_area = area;
          best = {left, ix, iy - height[top] + 1, iy + 1};
        }
      }
      stack.push_back(ix);
    }
  }
  return best;
}

double ShellEnergyFraction(const Spectrum3d& s) {
  double shell = 0;
  for (double e : s.S_f_shell) shell += e * s.df;
  return s.total > 0 ? shell / s.total : std::numeric_limits<double>::quiet_NaN();
}

Spectrum3d WavenumberFrequencySpectrum(const EtaVolume& v, const Spectrum3dOptions& o) {
  o.Check();
  Spectrum3d s;
  s.box = o.box.empty() ? LargestValidBox(v, o.min_valid_fraction) : o.box;
  const GridBox& b = s.box;
  WHVS_CHECK(b.ix0 >= 0 && b.iy0 >= 0 && b.ix1 <= v.nx && b.iy1 <= v.ny, v.source,
             ": 3D spectrum box outside the grid");
  WHVS_CHECK(b.nx() >= 8 && b.ny() >= 8, v.source, ": no rectangle of at least 8 x 8 grid nodes with data in ",
             100 * o.min_valid_fraction, "% of the frames (largest: ", b.nx(), " x ", b.ny(),
             "); the 3D spectrum needs one (use --no-3d)");
  WHVS_CHECK(v.nt >= 16, v.source, ": the 3D spectrum needs at least 16 frames, got ", v.nt);
  const int nt = v.nt, ny = b.ny(), nx = b.nx(), nf = nt / 2 + 1, pad = 2 * nf;
  s.nt = nt, s.ny = ny, s.nx = nx;
  const size_t n_total = size_t(nt) * ny * nx;

  // Mean over the samples with data.
  double sum = 0;
  size_t n_data = 0;
  auto data_at = [&](int it, int iy, int ix, float* e) {
    if (!v.inside(b.iy0 + iy, b.ix0 + ix)) return false;
    *e = v.at(it, b.iy0 + iy, b.ix0 + ix);
    return std::isfinite(*e);
  };
  for (int it = 0; it < nt; ++it)
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix) {
        float e;
        if (data_at(it, iy, ix, &e)) sum += e, ++n_data;
      }
  WHVS_CHECK(n_data > 0, v.source, ": variable 'eta' has no data in the 3D spectrum box");
  s.mean = sum / double(n_data);
  s.gap_fraction = 1 - double(n_data) / double(n_total);

  // Tapered, mean-removed record, transposed to (y, x, t) with t fastest and padded for an
  // in-place real-to-complex FFT along t (the halved dimension is the frequency).
  std::unique_ptr<float, FftwfFree> buf(fftwf_alloc_real(size_t(ny) * nx * pad));
  WHVS_CHECK(buf, "3D spectrum: cannot allocate ", double(size_t(ny) * nx * pad) * 4 / (1 << 20), " MiB");
  const std::vector<double> wt = PeriodicHann(nt), wy = PeriodicHann(ny), wx = PeriodicHann(nx);
  double var = 0, w2 = 0;
  float* B = buf.get();
  for (int iy = 0; iy < ny; ++iy) {
    for (int it = 0; it < nt; ++it) {
      const double wty = wt[it] * wy[iy];
      for (int ix = 0; ix < nx; ++ix) {
        float e;
        double val = 0;
        const double w = wty * wx[ix];
        if (data_at(it, iy, ix, &e)) {
          val = e - s.mean;
          var += val * val;
          w2 += w * w;
        }
        B[(size_t(iy) * nx + ix) * pad + it] = float(w * val);
      }
    }
  }
  s.variance = var / double(n_data);
  s.taper_energy = w2 / double(n_total);
  WHVS_CHECK(w2 > 0, v.source, ": the data in the 3D spectrum box lie only where the taper is zero");

  fftwf_plan plan;
  {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    plan = fftwf_plan_dft_r2c_3d(ny, nx, nt, B, reinterpret_cast<fftwf_complex*>(B), FFTW_ESTIMATE);
  }
  WHVS_CHECK(plan, "3D spectrum: FFTW could not plan a ", ny, " x ", nx, " x ", nt, " transform");
  fftwf_execute(plan);
  {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    fftwf_destroy_plan(plan);
  }
  const fftwf_complex* X = reinterpret_cast<const fftwf_complex*>(B);

  s.df = 1.0 / (nt * v.dt);
  s.dkx = 2 * kPi / (nx * v.dx);
  s.dky = 2 * kPi / (ny * v.dy);
  s.dtheta = 2 * kPi / o.theta_bins;
  const int nth = o.theta_bins;
  s.f.resize(nf);
  s.S_f.assign(nf, 0);
  s.S_f_shell.assign(nf, 0);
  s.a1_f.assign(nf, 0);
  s.b1_f.assign(nf, 0);
  s.shell_k.assign(nf, 0);
  s.shell_h.assign(nf, 0);
  s.theta.resize(nth);
  s.S_theta_f.assign(size_t(nth) * nf, 0);
  for (int j = 0; j < nth; ++j) s.theta[j] = j * s.dtheta;
  const double dk = std::max(s.dkx, s.dky);
  for (int jf = 0; jf < nf; ++jf) {
    s.f[jf] = jf * s.df;
    if (jf == 0) continue;
    const double k = WavenumberFromOmega(2 * kPi * s.f[jf], o.depth);
    const double dk_df = 2 * kPi / GroupVelocityAt(k, o.depth);
    s.shell_k[jf] = k;
    s.shell_h[jf] = o.shell_halfwidth * std::max(dk, s.df * dk_df);
  }
  const bool keep = n_total > 0 && size_t(nf) * ny * nx <= o.keep_kf_max_values;
  if (keep) {
    s.kx.resize(nx);
    s.ky.resize(ny);
    for (int p = 0; p < nx; ++p) s.kx[p] = (p - nx / 2) * s.dkx;
    for (int p = 0; p < ny; ++p) s.ky[p] = (p - ny / 2) * s.dky;
    s.S_kf.assign(size_t(nf) * ny * nx, 0.f);
  }
  const double scale = 1.0 / (double(n_total) * w2 * s.dkx * s.dky * s.df);
  const double cell = s.dkx * s.dky;
  double total = 0;
  for (int iy = 0; iy < ny; ++iy) {
    const int my = iy <= ny / 2 ? iy : iy - ny;  // FFT wavenumber index
    for (int ix = 0; ix < nx; ++ix) {
      const int mx = ix <= nx / 2 ? ix : ix - nx;
      const double kx = -mx * s.dkx, ky = -my * s.dky;  // physical (propagation) wave vector
      const double k = std::hypot(kx, ky);
      const double th = WrapAngle(std::atan2(ky, kx));
      const double c = std::cos(th), sn = std::sin(th);
      const int jth = int(std::floor(th / s.dtheta + 0.5)) % nth;
      const int px = ((-mx + nx / 2) % nx + nx) % nx, py = ((-my + ny / 2) % ny + ny) % ny;
      const fftwf_complex* row = X + (size_t(iy) * nx + ix) * nf;
      for (int jf = 0; jf < nf; ++jf) {
        const double fold = (jf == 0 || (nt % 2 == 0 && jf == nt / 2)) ? 1.0 : 2.0;
        const double p = fold * scale * (double(row[jf][0]) * row[jf][0] + double(row[jf][1]) * row[jf][1]);
        const double e = p * cell;  // m^2/Hz in this k cell
        s.S_f[jf] += e;
        total += e * s.df;
        if (keep) s.S_kf[(size_t(jf) * ny + py) * nx + px] += float(p);
        if (jf > 0 && std::abs(k - s.shell_k[jf]) <= s.shell_h[jf]) {
          s.S_f_shell[jf] += e;
          s.a1_f[jf] += e * c;
          s.b1_f[jf] += e * sn;
          s.S_theta_f[size_t(jth) * nf + jf] += e / s.dtheta;
        }
      }
    }
  }
  s.total = total;
  return s;
}

DirectionalStats ComputeDirectionalStats(const Spectrum3d& s, double f_lo, double f_hi) {
  DirectionalStats d;
  d.f_lo = f_lo, d.f_hi = f_hi;
  const int nf = int(s.f.size()), nth = int(s.theta.size());
  double e = 0, a = 0, b = 0;
  std::vector<double> dist(nth, 0);
  for (int jf = 1; jf < nf; ++jf) {
    if (s.f[jf] < f_lo || s.f[jf] > f_hi) continue;
    e += s.S_f_shell[jf] * s.df;
    a += s.a1_f[jf] * s.df;
    b += s.b1_f[jf] * s.df;
    for (int j = 0; j < nth; ++j) dist[j] += s.S_theta_f[size_t(j) * nf + jf];
  }
  d.energy = e;
  if (!(e > 0)) {
    d.mean_direction = d.peak_direction = d.m1 = d.spread = NAN;
    return d;
  }
  d.mean_direction = WrapAngle(std::atan2(b, a));
  d.m1 = std::hypot(a, b) / e;
  d.spread = std::sqrt(2 * std::max(0.0, 1 - d.m1));
  const int jmax = int(std::max_element(dist.begin(), dist.end()) - dist.begin());
  const double ya = dist[(jmax + nth - 1) % nth], yb = dist[jmax], yc = dist[(jmax + 1) % nth];
  const double den = ya - 2 * yb + yc;
  const double off = den < 0 ? std::clamp(0.5 * (ya - yc) / den, -0.5, 0.5) : 0.0;
  d.peak_direction = WrapAngle(s.theta[jmax] + off * s.dtheta);
  return d;
}

}  // namespace whvs
