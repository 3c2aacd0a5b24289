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
}  // namespace

void DenoiseOptions::Check() const {
  WHVS_CHECK(plateau_fraction > 0 && plateau_fraction < 1, "denoise plateau_fraction: must be in (0, 1), got ",
             plateau_fraction);
  WHVS_CHECK(min_relative_noise >= 0, "denoise min_relative_noise: must be >= 0, got ", min_relative_noise);
  WHVS_CHECK(shell_bins >= 0 && shell_fraction >= 0 && g > 0, "denoise: shell_bins, shell_fraction >= 0 and g > 0 needed");
}

DenoiseReport DenoiseEta(GridRecord* eta, const DenoiseOptions& o) {
  o.Check();
  GridRecord& e = *eta;
  WHVS_CHECK(e.nt >= 2 && e.ny >= 2 && e.nx >= 2, "--denoise: the record needs >= 2 frames and >= 2 x 2 cells, got ",
             e.nt, " frames of ", e.nx, " x ", e.ny);
  const size_t n = e.data.size(), cells = e.frame_size();
  std::vector<uint8_t> missing(n);
  for (size_t q = 0; q < n; ++q) missing[q] = std::isnan(e.data[q]);
  const std::vector<float> original = e.data;  // restored when the filter is not applied
  {
    std::vector<uint8_t> m = FillMissing(&e);  // fills in place (frame by frame, empty frames in time)
    (void)m;
  }
  double mean = 0;
  for (float v : e.data) mean += v;
  mean /= double(n);
  double* buf = static_cast<double*>(fftw_malloc(sizeof(double) * n));
  WHVS_CHECK(buf, "--denoise: out of memory for a ", n, "-sample transform");
  double var_in = 0;
  for (size_t q = 0; q < n; ++q) buf[q] = e.data[q] - mean, var_in += buf[q] * buf[q];
  fftw_plan fwd, inv;
  {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    fwd = fftw_plan_r2r_3d(e.nt, e.ny, e.nx, buf, buf, FFTW_REDFT10, FFTW_REDFT10, FFTW_REDFT10, FFTW_ESTIMATE);
    inv = fftw_plan_r2r_3d(e.nt, e.ny, e.nx, buf, buf, FFTW_REDFT01, FFTW_REDFT01, FFTW_REDFT01, FFTW_ESTIMATE);
  }
  fftw_execute(fwd);
  // bins of (|k|, omega index)
  const double dk = M_PI / std::max(e.nx * e.dx, e.ny * e.dy);
  const double kny = std::min(M_PI / e.dx, M_PI / e.dy);
  std::vector<int> kbin(cells);
  std::vector<double> kval(cells);
  int nkb = 0;
  for (int j = 0; j < e.ny; ++j)
    for (int i = 0; i < e.nx; ++i) {
      const double k = std::hypot(M_PI * i / (e.nx * e.dx), M_PI * j / (e.ny * e.dy));
      const size_t c = size_t(j) * e.nx + i;
      kval[c] = k, kbin[c] = int(std::lround(k / dk));
      nkb = std::max(nkb, kbin[c] + 1);
    }
  std::vector<double> S(size_t(nkb) * e.nt, 0.0), cnt(size_t(nkb) * e.nt, 0.0);
  std::vector<double> plateau;
  for (int q = 0; q < e.nt; ++q)
    for (size_t c = 0; c < cells; ++c) {
      const double p = buf[size_t(q) * cells + c] * buf[size_t(q) * cells + c];
      const size_t b = size_t(kbin[c]) * e.nt + q;
      S[b] += p, cnt[b] += 1;
      if (kval[c] >= o.plateau_fraction * kny) plateau.push_back(p);
    }
  for (size_t b = 0; b < S.size(); ++b) S[b] = cnt[b] > 0 ? S[b] / cnt[b] : 0.0;
  double N = 0;
  if (!plateau.empty()) {
    std::nth_element(plateau.begin(), plateau.begin() + plateau.size() / 2, plateau.end());
    N = plateau[plateau.size() / 2] / 0.4549;
  }
  DenoiseReport r;
  r.noise_sigma_m = std::sqrt(N / (8.0 * double(n)));
  r.eta_std_m = std::sqrt(var_in / double(n));
  r.applied = r.noise_sigma_m >= o.min_relative_noise * r.eta_std_m;
  if (!r.applied) {
    e.data = original;
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    fftw_destroy_plan(fwd);
    fftw_destroy_plan(inv);
    fftw_free(buf);
    return r;
  }
  // Per-wavenumber floor from the cells off the linear dispersion shell (see header); the
  // plateau value where a |k| bin has too few such cells.
  std::vector<double> Nk(nkb, N);
  std::vector<int> nk_source(nkb, 0);  // 1 = off-shell estimate
  if (o.dispersion) {
    const double dw = M_PI / (e.nt * e.dt);
    std::vector<std::vector<double>> off(nkb);
    for (int q = 0; q < e.nt; ++q)
      for (size_t c = 0; c < cells; ++c) {
        const double w = q * dw, w0 = std::sqrt(o.g * kval[c]);
        if (std::abs(w - w0) > std::max(o.shell_bins * dw, o.shell_fraction * w0)) {
          const double v = buf[size_t(q) * cells + c];
          off[kbin[c]].push_back(v * v);
        }
      }
    for (int kb = 0; kb < nkb; ++kb) {
      std::vector<double>& v = off[kb];
      if (v.size() < 32) continue;
      // lower quartile: chi-square(1) has Q1 = 0.1015 times its mean; a quantile below the
      // median keeps the wave energy that leaks off the shell (finite record) out of the floor
      std::nth_element(v.begin(), v.begin() + v.size() / 4, v.end());
      Nk[kb] = v[v.size() / 4] / 0.1015, nk_source[kb] = 1;
    }
  }
  std::vector<double> G(S.size(), 1.0);
  for (int kb = 0; kb < nkb; ++kb)
    for (int q = 0; q < e.nt; ++q) {
      const size_t b = size_t(kb) * e.nt + q;
      G[b] = S[b] > 0 ? std::max(0.0, 1 - Nk[kb] / S[b]) : 0.0;
    }
  for (int kb = 0; kb < nkb && r.k_half_gain_rad_m == 0; ++kb) {
    double gs = 0, ss = 0;
    for (int q = 0; q < e.nt; ++q) gs += G[size_t(kb) * e.nt + q] * S[size_t(kb) * e.nt + q], ss += S[size_t(kb) * e.nt + q];
    if (ss > 0 && gs < 0.5 * ss) r.k_half_gain_rad_m = kb * dk;
  }
  for (int q = 0; q < e.nt; ++q)
    for (size_t c = 0; c < cells; ++c) buf[size_t(q) * cells + c] *= G[size_t(kbin[c]) * e.nt + q];
  fftw_execute(inv);
  const double norm = 8.0 * double(n);
  double var_removed = 0;
  for (size_t q = 0; q < n; ++q) {
    const double v = buf[q] / norm + mean;
    var_removed += std::pow(v - e.data[q], 2);
    e.data[q] = missing[q] ? NAN : float(v);
  }
  r.variance_removed = var_in > 0 ? var_removed / var_in : 0.0;
  {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    fftw_destroy_plan(fwd);
    fftw_destroy_plan(inv);
  }
  fftw_free(buf);
  return r;
}

}  // namespace whvs
