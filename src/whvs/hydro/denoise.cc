#include "whvs/hydro/denoise.h"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <vector>

#include "whvs/core/error.h"
#include "whvs/core/fftw_planner.h"
#include "whvs/hydro/derivatives.h"

namespace whvs {
namespace {

// The 3D DCT-II (forward) and DCT-III (inverse) of a record's shape, in place on one buffer;
// Inverse(Forward(x)) = norm() * x.
class Dct3d {
 public:
  Dct3d(const GridRecord& e, const char* what) : n_(e.data.size()) {
    buf_ = static_cast<double*>(fftw_malloc(sizeof(double) * n_));
    WHVS_CHECK(buf_, what, ": out of memory for a ", n_, "-sample transform");
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    fwd_ = fftw_plan_r2r_3d(e.nt, e.ny, e.nx, buf_, buf_, FFTW_REDFT10, FFTW_REDFT10, FFTW_REDFT10, FFTW_ESTIMATE);
    inv_ = fftw_plan_r2r_3d(e.nt, e.ny, e.nx, buf_, buf_, FFTW_REDFT01, FFTW_REDFT01, FFTW_REDFT01, FFTW_ESTIMATE);
  }
  ~Dct3d() {
    {
      std::lock_guard<std::mutex> lock(FftwPlannerMutex());
      fftw_destroy_plan(fwd_);
      fftw_destroy_plan(inv_);
    }
    fftw_free(buf_);
  }
  Dct3d(const Dct3d&) = delete;
  Dct3d& operator=(const Dct3d&) = delete;

  double* data() { return buf_; }
  const double* data() const { return buf_; }
  void Forward() { fftw_execute(fwd_); }
  void Inverse() { fftw_execute(inv_); }
  double norm() const { return 8.0 * double(n_); }

 private:
  size_t n_ = 0;
  double* buf_ = nullptr;
  fftw_plan fwd_ = nullptr, inv_ = nullptr;
};

// A record prepared for a DCT filter: gap-filled in place, its mean removed into the buffer.
struct FilledRecord {
  std::vector<uint8_t> missing;  // 1 where the input was NaN
  std::vector<float> original;   // the input, restored when a filter is not applied
  double mean = 0;
  double var_in = 0;             // sum of squares about the mean
};

FilledRecord FillIntoBuffer(GridRecord* eta, Dct3d* dct) {
  GridRecord& e = *eta;
  const size_t n = e.data.size();
  FilledRecord f;
  f.missing.resize(n);
  for (size_t q = 0; q < n; ++q) f.missing[q] = std::isnan(e.data[q]);
  f.original = e.data;
  FillMissing(&e);  // in place (frame by frame, empty frames in time)
  for (float v : e.data) f.mean += v;
  f.mean /= double(n);
  double* buf = dct->data();
  for (size_t q = 0; q < n; ++q) buf[q] = e.data[q] - f.mean, f.var_in += buf[q] * buf[q];
  return f;
}

// Writes the inverse-transformed buffer back into `eta` (NaN where the input was missing);
// returns the fraction of the variance the filter removed.
double StoreFiltered(const Dct3d& dct, const FilledRecord& f, GridRecord* eta) {
  const double norm = dct.norm();
  double var_removed = 0;
  for (size_t q = 0; q < eta->data.size(); ++q) {
    const double v = dct.data()[q] / norm + f.mean;
    var_removed += std::pow(v - eta->data[q], 2);
    eta->data[q] = f.missing[q] ? NAN : float(v);
  }
  return f.var_in > 0 ? var_removed / f.var_in : 0.0;
}

// |k| of every (y, x) coefficient, and its bin of width dk (DenoiseEta's smoothing bins).
struct WavenumberBins {
  std::vector<double> k;  // rad/m, (j, i)
  std::vector<int> bin;
  int count = 0;
  double dk = 0;
};

WavenumberBins BinWavenumbers(const GridRecord& e) {
  WavenumberBins w;
  w.dk = M_PI / std::max(e.nx * e.dx, e.ny * e.dy);
  w.k.resize(e.frame_size());
  w.bin.resize(e.frame_size());
  for (int j = 0; j < e.ny; ++j)
    for (int i = 0; i < e.nx; ++i) {
      const size_t c = size_t(j) * e.nx + i;
      w.k[c] = std::hypot(M_PI * i / (e.nx * e.dx), M_PI * j / (e.ny * e.dy));
      w.bin[c] = int(std::lround(w.k[c] / w.dk));
      w.count = std::max(w.count, w.bin[c] + 1);
    }
  return w;
}

// Whether the coefficient of (|k|, omega) is inside the band of options.k_max, omega_max.
bool InBand(double k, double omega, const DenoiseOptions& o) {
  return (o.k_max <= 0 || k <= o.k_max) && (o.omega_max <= 0 || omega <= o.omega_max);
}

// The smoothed power S(|k| bin, omega index) of the coefficients, and the plateau floor N.
struct PowerSpectrum {
  std::vector<double> S;  // (|k| bin, q), q fastest
  double N = 0;
};

PowerSpectrum MeasurePower(const GridRecord& e, const double* buf, const WavenumberBins& w,
                           const DenoiseOptions& o) {
  const size_t cells = e.frame_size();
  const double kny = std::min(M_PI / e.dx, M_PI / e.dy), dw = M_PI / (e.nt * e.dt);
  const double k_top = o.k_max > 0 ? std::min(kny, o.k_max) : kny;
  PowerSpectrum p;
  p.S.assign(size_t(w.count) * e.nt, 0.0);
  std::vector<double> cnt(p.S.size(), 0.0), plateau;
  for (int q = 0; q < e.nt; ++q)
    for (size_t c = 0; c < cells; ++c) {
      const double v = buf[size_t(q) * cells + c] * buf[size_t(q) * cells + c];
      const size_t b = size_t(w.bin[c]) * e.nt + q;
      p.S[b] += v, cnt[b] += 1;
      if (w.k[c] >= o.plateau_fraction * k_top && InBand(w.k[c], q * dw, o)) plateau.push_back(v);
    }
  for (size_t b = 0; b < p.S.size(); ++b) p.S[b] = cnt[b] > 0 ? p.S[b] / cnt[b] : 0.0;
  if (!plateau.empty()) {
    std::nth_element(plateau.begin(), plateau.begin() + plateau.size() / 2, plateau.end());
    p.N = plateau[plateau.size() / 2] / 0.4549;
  }
  return p;
}

// Per-wavenumber floor from the cells off the linear dispersion shell (see the header); the
// plateau value N where a |k| bin has too few such cells.
std::vector<double> FloorPerWavenumber(const GridRecord& e, const double* buf, const WavenumberBins& w, double N,
                                       const DenoiseOptions& o) {
  std::vector<double> Nk(w.count, N);
  if (!o.dispersion) return Nk;
  const size_t cells = e.frame_size();
  const double dw = M_PI / (e.nt * e.dt);
  std::vector<std::vector<double>> off(w.count);
  for (int q = 0; q < e.nt; ++q)
    for (size_t c = 0; c < cells; ++c) {
      const double om = q * dw, w0 = std::sqrt(o.g * w.k[c]);
      if (std::abs(om - w0) > std::max(o.shell_bins * dw, o.shell_fraction * w0) && InBand(w.k[c], om, o)) {
        const double v = buf[size_t(q) * cells + c];
        off[w.bin[c]].push_back(v * v);
      }
    }
  for (int kb = 0; kb < w.count; ++kb) {
    std::vector<double>& v = off[kb];
    if (v.size() < 32) continue;
    // lower quartile: chi-square(1) has Q1 = 0.1015 times its mean; a quantile below the
    // median keeps the wave energy that leaks off the shell (finite record) out of the floor
    std::nth_element(v.begin(), v.begin() + v.size() / 4, v.end());
    Nk[kb] = v[v.size() / 4] / 0.1015;
  }
  return Nk;
}

// Applies the Wiener gain max(0, 1 - N(|k|) / S) to every coefficient; returns the smallest
// |k| whose power-weighted mean gain is < 0.5 (0: none).
double ApplyWienerGain(const GridRecord& e, double* buf, const WavenumberBins& w, const PowerSpectrum& p,
                       const std::vector<double>& Nk) {
  std::vector<double> G(p.S.size(), 1.0);
  for (int kb = 0; kb < w.count; ++kb)
    for (int q = 0; q < e.nt; ++q) {
      const size_t b = size_t(kb) * e.nt + q;
      G[b] = p.S[b] > 0 ? std::max(0.0, 1 - Nk[kb] / p.S[b]) : 0.0;
    }
  double k_half = 0;
  for (int kb = 0; kb < w.count && k_half == 0; ++kb) {
    double gs = 0, ss = 0;
    for (int q = 0; q < e.nt; ++q) gs += G[size_t(kb) * e.nt + q] * p.S[size_t(kb) * e.nt + q], ss += p.S[size_t(kb) * e.nt + q];
    if (ss > 0 && gs < 0.5 * ss) k_half = kb * w.dk;
  }
  const size_t cells = e.frame_size();
  for (int q = 0; q < e.nt; ++q)
    for (size_t c = 0; c < cells; ++c) buf[size_t(q) * cells + c] *= G[size_t(w.bin[c]) * e.nt + q];
  return k_half;
}

// The dispersion shell of options.shell_filter (header): 1 for the coefficients within W(|k|) of
// omega = sqrt(g |k|), per (q, j, i).
std::vector<uint8_t> ShellMask(const GridRecord& e, const WavenumberBins& w, const DenoiseOptions& o) {
  const size_t cells = e.frame_size();
  const double dw = M_PI / (e.nt * e.dt), dk = M_PI / std::min(e.nx * e.dx, e.ny * e.dy);
  std::vector<double> lo(cells), hi(cells);
  for (size_t c = 0; c < cells; ++c) {
    const double k = w.k[c], w0 = std::sqrt(o.g * k);
    const double cg = k > 0 ? 0.5 * std::sqrt(o.g / k) : 1e300;
    const double W = std::sqrt(std::pow(o.shell_width_bins * dw, 2) + std::pow(std::min(cg * o.shell_width_bins * dk, 1e150), 2) +
                               std::pow(o.current_max * k, 2));
    lo[c] = w0 - W, hi[c] = w0 + W;
  }
  std::vector<uint8_t> mask(e.data.size());
  for (int q = 0; q < e.nt; ++q)
    for (size_t c = 0; c < cells; ++c) {
      const double om = q * dw;
      mask[size_t(q) * cells + c] = om >= lo[c] && om <= hi[c];
    }
  return mask;
}

// The Wiener gain and, with the shell filter, the shell mask, on the transformed buffer.
double ApplyGains(const GridRecord& e, double* buf, const WavenumberBins& w, const PowerSpectrum& p,
                  const std::vector<double>& Nk, const std::vector<uint8_t>& shell) {
  const double k_half = ApplyWienerGain(e, buf, w, p, Nk);
  for (size_t q = 0; q < shell.size(); ++q)
    if (!shell[q]) buf[q] = 0;
  return k_half;
}

}  // namespace

void DenoiseOptions::Check() const {
  WHVS_CHECK(plateau_fraction > 0 && plateau_fraction < 1, "denoise plateau_fraction: must be in (0, 1), got ",
             plateau_fraction);
  WHVS_CHECK(min_relative_noise >= 0, "denoise min_relative_noise: must be >= 0, got ", min_relative_noise);
  WHVS_CHECK(shell_bins >= 0 && shell_fraction >= 0 && g > 0, "denoise: shell_bins, shell_fraction >= 0 and g > 0 needed");
  WHVS_CHECK(k_max >= 0 && omega_max >= 0, "denoise k_max, omega_max: must be >= 0 (0 = no band), got ", k_max, ", ",
             omega_max);
  WHVS_CHECK(std::isfinite(shell_width_bins) && shell_width_bins > 0, "denoise shell_width_bins: must be > 0, got ",
             shell_width_bins);
  WHVS_CHECK(std::isfinite(current_max) && current_max >= 0, "--current-max: must be >= 0 m/s, got ", current_max);

}

DenoiseReport DenoiseEta(GridRecord* eta, const DenoiseOptions& o) {
  o.Check();
  GridRecord& e = *eta;
  WHVS_CHECK(e.nt >= 2 && e.ny >= 2 && e.nx >= 2, "--denoise: the record needs >= 2 frames and >= 2 x 2 cells, got ",
             e.nt, " frames of ", e.nx, " x ", e.ny);
  const double n = double(e.data.size());
  Dct3d dct(e, "--denoise");
  const FilledRecord filled = FillIntoBuffer(&e, &dct);
  dct.Forward();
  const WavenumberBins bins = BinWavenumbers(e);
  const PowerSpectrum power = MeasurePower(e, dct.data(), bins, o);
  DenoiseReport r;
  r.noise_sigma_m = std::sqrt(power.N / (8.0 * n));
  r.eta_std_m = std::sqrt(filled.var_in / n);
  r.applied = r.noise_sigma_m >= o.min_relative_noise * r.eta_std_m;
  if (!r.applied) {
    e.data = filled.original;
    return r;
  }
  const std::vector<double> Nk = FloorPerWavenumber(e, dct.data(), bins, power.N, o);
  const std::vector<uint8_t> shell = o.shell_filter ? ShellMask(e, bins, o) : std::vector<uint8_t>();
  r.k_half_gain_rad_m = ApplyGains(e, dct.data(), bins, power, Nk, shell);
  r.shell_fraction_kept = 1;
  if (o.shell_filter) {
    size_t kept = 0;
    for (uint8_t m : shell) kept += m;
    r.shell_fraction_kept = double(kept) / n;
  }
  dct.Inverse();
  r.variance_removed = StoreFiltered(dct, filled, &e);
  return r;
}

BandLimitReport BandLimitEta(GridRecord* eta, double k_max, double omega_max) {
  GridRecord& e = *eta;
  WHVS_CHECK(std::isfinite(k_max) && k_max > 0, "band limit: k_max must be > 0 rad/m, got ", k_max);
  WHVS_CHECK(std::isfinite(omega_max) && omega_max > 0, "band limit: omega_max must be > 0 rad/s, got ", omega_max);
  WHVS_CHECK(e.nt >= 2 && e.ny >= 2 && e.nx >= 2,
             "--anti-alias: the record needs >= 2 frames and >= 2 x 2 cells, got ", e.nt, " frames of ", e.nx, " x ",
             e.ny);
  // The coefficients outside the band: |k| > k_max (per (j, i)) or omega > omega_max (per q).
  const size_t cells = e.frame_size();
  std::vector<uint8_t> k_out(cells);
  size_t n_k_out = 0;
  for (int j = 0; j < e.ny; ++j)
    for (int i = 0; i < e.nx; ++i) {
      const double k = std::hypot(M_PI * i / (e.nx * e.dx), M_PI * j / (e.ny * e.dy));
      n_k_out += k_out[size_t(j) * e.nx + i] = k > k_max;
    }
  const double q_last = std::floor(omega_max * e.nt * e.dt / M_PI);  // the last q with omega_q <= omega_max
  const int q_keep = q_last >= e.nt - 1 ? e.nt : int(q_last) + 1;
  BandLimitReport r;
  const size_t removed = size_t(e.nt - q_keep) * cells + size_t(q_keep) * n_k_out;
  r.coefficients_removed = double(removed) / double(e.data.size());
  Dct3d dct(e, "--anti-alias");
  const FilledRecord filled = FillIntoBuffer(&e, &dct);
  r.eta_std_m = std::sqrt(filled.var_in / double(e.data.size()));
  r.applied = removed > 0;
  if (!r.applied) {
    e.data = filled.original;
    return r;
  }
  dct.Forward();
  double* buf = dct.data();
  for (int q = 0; q < e.nt; ++q)
    for (size_t c = 0; c < cells; ++c)
      if (q >= q_keep || k_out[c]) buf[size_t(q) * cells + c] = 0;
  dct.Inverse();
  r.variance_removed = StoreFiltered(dct, filled, &e);
  return r;
}

}  // namespace whvs
