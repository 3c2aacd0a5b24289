#include "whvs/hydro/direct_solver.h"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <mutex>

#include "whvs/core/error.h"
#include "whvs/core/fftw_planner.h"

namespace whvs {

using cd = std::complex<double>;

namespace {
// fftw_malloc'd buffer (the new-array execute functions need FFTW's alignment).
template <typename T>
struct FftwBuffer {
  explicit FftwBuffer(size_t n) : p(static_cast<T*>(fftw_malloc(sizeof(T) * std::max<size_t>(n, 1)))), n(n) {}
  ~FftwBuffer() { fftw_free(p); }
  FftwBuffer(const FftwBuffer&) = delete;
  FftwBuffer& operator=(const FftwBuffer&) = delete;
  T* p;
  size_t n;
};
}  // namespace

struct DirectPotentialSolver::Plans {
  fftw_plan fwd = nullptr, inv = nullptr;
  int my = 0, mx = 0;  // mirrored sizes 2ny, 2nx
  size_t nreal() const { return size_t(my) * mx; }
  size_t ncomplex() const { return size_t(my) * (mx / 2 + 1); }
  ~Plans() {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    if (fwd) fftw_destroy_plan(fwd);
    if (inv) fftw_destroy_plan(inv);
  }
};

void NetworkSolverOptions::Check() const {
  WHVS_CHECK(epochs >= 1, "--net-epochs: must be >= 1, got ", epochs);
  WHVS_CHECK(eta_epochs >= 0, "--net-eta-epochs: must be >= 0, got ", eta_epochs);
  WHVS_CHECK(lr > 0 && std::isfinite(lr), "--net-lr: must be > 0, got ", lr);
  WHVS_CHECK(batch_frames >= 1, "--net-batch: must be >= 1 frame, got ", batch_frames);
  WHVS_CHECK(hidden >= 1 && hidden_layers >= 0 && hidden_layers <= 8, "--net-hidden / hidden_layers: need hidden >= 1 and "
             "0 <= hidden_layers <= 8, got ", hidden, " / ", hidden_layers);
  WHVS_CHECK(mode_energy > 0 && mode_energy <= 1, "--net-mode-energy: must be in (0, 1], got ", mode_energy);
  WHVS_CHECK(max_modes >= 1, "--net-max-modes: must be >= 1, got ", max_modes);
  WHVS_CHECK(time_energy > 0 && time_energy <= 1, "network time_energy: must be in (0, 1], got ", time_energy);
  WHVS_CHECK(max_time_features >= 1, "network max_time_features: must be >= 1, got ", max_time_features);
  WHVS_CHECK(threads >= 0, "--net-threads: must be >= 0, got ", threads);
}

void PotentialSolverOptions::Check() const {
  WHVS_CHECK(solver == "direct" || solver == "network", "--solver: unknown solver '", solver,
             "' (expected direct or network)");
  network.Check();
  WHVS_CHECK(fit_level == "eta" || fit_level == "mean", "--fit-level: expected eta or mean, got '", fit_level, "'");
  WHVS_CHECK(eta_iterations >= 0 && eta_iterations <= 20, "--eta-iterations: must be in [0, 20], got ",
             eta_iterations);
  WHVS_CHECK(gcv_frames >= 1, "gcv_frames: must be >= 1, got ", gcv_frames);
  WHVS_CHECK(edge_mode == "potential" || edge_mode == "blend", "--edge-mode: expected potential or blend, got '",
             edge_mode, "'");
  WHVS_CHECK(edge_band > 0, "--edge-band: must be > 0 m, got ", edge_band);
  WHVS_CHECK(horizontal_weight >= 0, "horizontal_weight: must be >= 0, got ", horizontal_weight);
  WHVS_CHECK(std::isfinite(lambda), "--lambda: must be a finite number, got ", lambda);
}

namespace {

// The registered solvers, in registration order ("direct" first).
std::vector<std::pair<std::string, PotentialSolver::Factory>>& Registry() {
  static std::vector<std::pair<std::string, PotentialSolver::Factory>> registry{
      {"direct", [](const PotentialSolverOptions& o) { return std::make_unique<DirectPotentialSolver>(o); }}};
  return registry;
}

std::mutex& RegistryMutex() {
  static std::mutex m;
  return m;
}

}  // namespace

void PotentialSolver::Register(const std::string& name, Factory factory) {
  std::lock_guard<std::mutex> lock(RegistryMutex());
  for (auto& [n, f] : Registry())
    if (n == name) {
      f = std::move(factory);
      return;
    }
  Registry().emplace_back(name, std::move(factory));
}

std::unique_ptr<PotentialSolver> PotentialSolver::Create(const PotentialSolverOptions& options) {
  options.Check();
  Factory factory;
  {
    std::lock_guard<std::mutex> lock(RegistryMutex());
    for (const auto& [n, f] : Registry())
      if (n == options.solver) factory = f;
  }
  WHVS_CHECK(factory, "--solver ", options.solver,
             ": the network solver (WHVS-Net's t -> a_nm(t) network) needs libtorch, and this build has none "
             "(configure with -DWHVS_BUILD_MODEL=ON and libtorch-dev installed); use --solver direct");
  return factory(options);
}

std::vector<std::string> PotentialSolver::Names() {
  std::lock_guard<std::mutex> lock(RegistryMutex());
  std::vector<std::string> names;
  for (const auto& entry : Registry()) names.push_back(entry.first);
  return names;
}

DirectPotentialSolver::DirectPotentialSolver(const PotentialSolverOptions& options) : options_(options) {
  options_.Check();
}

DirectPotentialSolver::~DirectPotentialSolver() { delete plans_; }

namespace {
// out (2ny x 2nx) = mirror extension of (f - offset) (ny x nx), with the parity of the
// component: sx / sy = +1 even, -1 odd reflection across the X / Y edges.
void Mirror(const float* f, int ny, int nx, double* out, int sx = 1, int sy = 1, double offset = 0) {
  const int mx = 2 * nx;
  for (int j = 0; j < 2 * ny; ++j) {
    const int sj = j < ny ? j : 2 * ny - 1 - j;
    const double s = j < ny ? 1.0 : double(sy);
    const float* row = f + size_t(sj) * nx;
    double* o = out + size_t(j) * mx;
    for (int i = 0; i < nx; ++i) o[i] = s * (row[i] - offset), o[mx - 1 - i] = s * sx * (row[i] - offset);
  }
}
// Parity of component k (0: U_x, odd in X; 1: U_y, odd in Y; 2: U_z, even) for an even Phi.
int ParityX(int k) { return k == 0 ? -1 : 1; }
int ParityY(int k) { return k == 1 ? -1 : 1; }
double Mean(const std::vector<float>& v) {
  double s = 0;
  for (float x : v) s += x;
  return v.empty() ? 0 : s / double(v.size());
}
}  // namespace

void DirectPotentialSolver::Fit(const SurfaceVelocity& s) {
  surface_ = &s;
  const GridRecord& ux = s.ux;
  WHVS_CHECK(ux.nt >= 1 && ux.nx >= 2 && ux.ny >= 2, "direct solver: surface velocity grid too small (", ux.nx,
             " x ", ux.ny, " cells, ", ux.nt, " frames)");
  WHVS_CHECK(s.uy.data.size() == ux.data.size() && s.uz.data.size() == ux.data.size() &&
                 s.eta_filled.data.size() == ux.data.size(),
             "direct solver: surface velocity components and eta differ in size");
  nx_ = ux.nx, ny_ = ux.ny, dx_ = ux.dx, dy_ = ux.dy;
  delete plans_;
  plans_ = new Plans;
  plans_->my = 2 * ny_, plans_->mx = 2 * nx_;
  {
    FftwBuffer<double> r(plans_->nreal());
    FftwBuffer<fftw_complex> c(plans_->ncomplex());
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    plans_->fwd = fftw_plan_dft_r2c_2d(plans_->my, plans_->mx, r.p, c.p, FFTW_ESTIMATE);
    plans_->inv = fftw_plan_dft_c2r_2d(plans_->my, plans_->mx, c.p, r.p, FFTW_ESTIMATE);
  }
  kx_.resize(nx_ + 1);
  ky_.resize(2 * ny_);
  for (int i = 0; i <= nx_; ++i) kx_[i] = M_PI * i / (nx_ * dx_);
  for (int j = 0; j < 2 * ny_; ++j) ky_[j] = M_PI * (j <= ny_ ? j : j - 2 * ny_) / (ny_ * dy_);

  gcv_p_ = gcv_r_ = 0;
  if (options_.lambda >= 0) {
    lambda_ = options_.lambda;
    return;
  }
  // GCV over frames spread through the record (z = 0 misfit; see header).
  const int nf = std::min(options_.gcv_frames, ux.nt);
  // Per frame, then summed in frame order: the same bits with any number of threads.
  std::vector<double> frame_p(size_t(nf), 0.0), frame_d2(size_t(nf), 0.0);
  const int mxc = nx_ + 1;
#pragma omp parallel for schedule(dynamic)
  for (int q = 0; q < nf; ++q) {
    double& P = frame_p[size_t(q)];
    double& D2 = frame_d2[size_t(q)];
    const int t = nf == 1 ? 0 : int(std::lround(double(q) * (ux.nt - 1) / (nf - 1)));
    FftwBuffer<double> r(plans_->nreal());
    FftwBuffer<fftw_complex> c[3] = {FftwBuffer<fftw_complex>(plans_->ncomplex()),
                                     FftwBuffer<fftw_complex>(plans_->ncomplex()),
                                     FftwBuffer<fftw_complex>(plans_->ncomplex())};
    const GridRecord* comp[3] = {&s.ux, &s.uy, &s.uz};
    for (int k = 0; k < 3; ++k) {
      GridRecord one(1, ny_, nx_, 1, dx_, dy_);
      std::copy(comp[k]->frame(t), comp[k]->frame(t) + one.data.size(), one.data.begin());
      FillMissing(&one);
      Mirror(one.data.data(), ny_, nx_, r.p, ParityX(k), ParityY(k), k < 2 ? Mean(one.data) : 0.0);
      fftw_execute_dft_r2c(plans_->fwd, r.p, c[k].p);
    }
    for (int j = 0; j < 2 * ny_; ++j) {
      if (j == ny_) continue;
      for (int i = 0; i < nx_; ++i) {
        const size_t p = size_t(j) * mxc + i;
        const double kap = std::hypot(kx_[i], ky_[j]);
        if (kap == 0) continue;
        const double wgt = i == 0 ? 1 : 2;
        const cd d[3] = {cd(c[0].p[p][0], c[0].p[p][1]), cd(c[1].p[p][0], c[1].p[p][1]),
                         cd(c[2].p[p][0], c[2].p[p][1])};
        const cd gd = cd(0, -kx_[i]) * d[0] + cd(0, -ky_[j]) * d[1] + kap * d[2];
        P += wgt * std::norm(gd) / (2 * kap * kap);
        D2 += wgt * (std::norm(d[0]) + std::norm(d[1]) + std::norm(d[2]));
      }
    }
  }
  double P = 0, D2 = 0;
  for (int q = 0; q < nf; ++q) P += frame_p[size_t(q)], D2 += frame_d2[size_t(q)];
  gcv_p_ = P, gcv_r_ = std::max(0.0, D2 - P);
  double sh = P > 0 ? 1 - gcv_r_ / (2 * P) : 1;
  sh = std::clamp(sh, 0.05, 1.0);
  lambda_ = 2 / sh - 2;
}

DirectPotentialSolver::Modes DirectPotentialSolver::FitFrame(int t) const {
  WHVS_CHECK(surface_ && plans_, "direct solver: Fit() must be called before evaluating a frame");
  WHVS_CHECK(t >= 0 && t < surface_->ux.nt, "direct solver: frame ", t, " out of range [0, ", surface_->ux.nt, ")");
  const int mxc = nx_ + 1;
  const size_t nr = plans_->nreal(), nc = plans_->ncomplex();
  const double norm = double(nr);
  FftwBuffer<double> r(nr);
  std::vector<std::vector<double>> obs(3, std::vector<double>(nr));
  std::vector<std::vector<cd>> d(3, std::vector<cd>(nc));
  FftwBuffer<fftw_complex> c(nc);
  const GridRecord* comp[3] = {&surface_->ux, &surface_->uy, &surface_->uz};
  Modes m;
  for (int k = 0; k < 3; ++k) {
    GridRecord one(1, ny_, nx_, 1, dx_, dy_);
    std::copy(comp[k]->frame(t), comp[k]->frame(t) + one.data.size(), one.data.begin());
    FillMissing(&one);
    // the uniform current is taken out before the (odd) reflection of U_x, U_y
    const double mean = k < 2 ? Mean(one.data) : 0.0;
    if (k == 0) m.mean_u = mean;
    if (k == 1) m.mean_v = mean;
    Mirror(one.data.data(), ny_, nx_, obs[k].data(), ParityX(k), ParityY(k), mean);
  }
  auto forward = [&](const std::vector<double>& in, std::vector<cd>* out) {
    std::copy(in.begin(), in.end(), r.p);
    fftw_execute_dft_r2c(plans_->fwd, r.p, c.p);
    for (size_t p = 0; p < nc; ++p) (*out)[p] = cd(c.p[p][0], c.p[p][1]);
  };
  m.a.assign(nc, cd(0, 0));
  auto solve = [&]() {
    const double wh = options_.horizontal_weight;
    const double denom = wh + 1 + lambda_;
    for (int j = 0; j < 2 * ny_; ++j)
      for (int i = 0; i <= nx_; ++i) {
        const size_t p = size_t(j) * mxc + i;
        const double kap = std::hypot(kx_[i], ky_[j]);
        if (kap == 0 || i == nx_ || j == ny_) {
          m.a[p] = 0;
          continue;
        }
        m.a[p] = (wh * (cd(0, -kx_[i]) * d[0][p] + cd(0, -ky_[j]) * d[1][p]) + kap * d[2][p]) / (denom * kap * kap);
      }
  };
  for (int k = 0; k < 3; ++k) forward(obs[k], &d[k]);
  solve();
  if (options_.fit_level == "eta" && options_.eta_iterations > 0) {
    std::vector<double> eta(nr);
    Mirror(surface_->eta_filled.frame(t), ny_, nx_, eta.data());
    double emax = 0;
    for (double e : eta) emax = std::max(emax, std::abs(e));
    const double kap_c = emax > 0 ? 1 / (2 * emax) : 0;
    std::vector<double> dz(nr);
    for (int it = 0; it < options_.eta_iterations && kap_c > 0; ++it) {
      std::vector<std::vector<cd>> dnew(3, std::vector<cd>(nc));
      for (int k = 0; k < 3; ++k) {
        // d/dz of component k of grad Phi at z = 0, modes kappa <= kappa_c only.
        for (int j = 0; j < 2 * ny_; ++j)
          for (int i = 0; i <= nx_; ++i) {
            const size_t p = size_t(j) * mxc + i;
            const double kap = std::hypot(kx_[i], ky_[j]);
            cd g = k == 0 ? cd(0, kx_[i]) : k == 1 ? cd(0, ky_[j]) : cd(kap, 0);
            const cd v = kap <= kap_c ? kap * g * m.a[p] : cd(0, 0);
            c.p[p][0] = v.real(), c.p[p][1] = v.imag();
          }
        fftw_execute_dft_c2r(plans_->inv, c.p, r.p);
        std::vector<double> corrected(nr);
        for (size_t q = 0; q < nr; ++q) corrected[q] = obs[k][q] - eta[q] * r.p[q] / norm;
        forward(corrected, &dnew[k]);
      }
      d = std::move(dnew);
      solve();
    }
  }
  return m;
}

void DirectPotentialSolver::EvaluateFrame(int t, const std::vector<double>& depths, std::vector<float>* u,
                                          std::vector<float>* v, std::vector<float>* w) const {
  const Modes m = FitFrame(t);
  const size_t cells = size_t(nx_) * ny_, nr = plans_->nreal(), nc = plans_->ncomplex();
  const int mxc = nx_ + 1;
  const double norm = double(nr);
  std::vector<float>* out[3] = {u, v, w};
  for (auto* o : out) o->assign(depths.size() * cells, 0.f);
  FftwBuffer<double> r(nr);
  FftwBuffer<fftw_complex> c(nc);
  const uint8_t* miss = surface_->missing.data() + size_t(t) * cells;
  std::vector<double> cont_[2];
  if (options_.edge_mode == "blend") {
    const GridRecord* comp[2] = {&surface_->ux, &surface_->uy};
    for (int k = 0; k < 2; ++k) {
      GridRecord one(1, ny_, nx_, 1, dx_, dy_);
      std::copy(comp[k]->frame(t), comp[k]->frame(t) + one.data.size(), one.data.begin());
      FillMissing(&one);
      Mirror(one.data.data(), ny_, nx_, r.p, 1, 1, k == 0 ? m.mean_u : m.mean_v);
      fftw_execute_dft_r2c(plans_->fwd, r.p, c.p);
      cont_[k].resize(2 * nc);
      for (size_t p = 0; p < nc; ++p) cont_[k][2 * p] = c.p[p][0], cont_[k][2 * p + 1] = c.p[p][1];
    }
  }
  for (size_t zi = 0; zi < depths.size(); ++zi) {
    const double z = depths[zi];
    WHVS_CHECK(z <= 0, "direct solver: depth levels must be <= 0 m (below mean sea level), got ", z);
    for (int k = 0; k < 3; ++k) {
      for (int j = 0; j < 2 * ny_; ++j)
        for (int i = 0; i <= nx_; ++i) {
          const size_t p = size_t(j) * mxc + i;
          const double kap = std::hypot(kx_[i], ky_[j]);
          const cd g = k == 0 ? cd(0, kx_[i]) : k == 1 ? cd(0, ky_[j]) : cd(kap, 0);
          const cd val = g * m.a[p] * std::exp(kap * z);
          c.p[p][0] = val.real(), c.p[p][1] = val.imag();
        }
      fftw_execute_dft_c2r(plans_->inv, c.p, r.p);
      const double mean = k == 0 ? m.mean_u : k == 1 ? m.mean_v : 0.0;
      float* dst = out[k]->data() + zi * cells;
      for (int j = 0; j < ny_; ++j)
        for (int i = 0; i < nx_; ++i) {
          const size_t q = size_t(j) * nx_ + i;
          dst[q] = miss[q] ? NAN : float(r.p[size_t(j) * 2 * nx_ + i] / norm + mean);
        }
      if (options_.edge_mode == "blend" && k < 2) {
        // per-component continuation of the even extension of U_k, blended in near the edges
        std::vector<double>& spec = cont_[k];
        for (int j = 0; j < 2 * ny_; ++j)
          for (int i = 0; i <= nx_; ++i) {
            const size_t p = size_t(j) * mxc + i;
            const double e = std::exp(std::hypot(kx_[i], ky_[j]) * z);
            c.p[p][0] = spec[2 * p] * e, c.p[p][1] = spec[2 * p + 1] * e;
          }
        fftw_execute_dft_c2r(plans_->inv, c.p, r.p);
        for (int j = 0; j < ny_; ++j)
          for (int i = 0; i < nx_; ++i) {
            const size_t q = size_t(j) * nx_ + i;
            if (miss[q]) continue;
            const double d = std::min({i * dx_, (nx_ - 1 - i) * dx_, j * dy_, (ny_ - 1 - j) * dy_});
            const double wgt = d >= options_.edge_band ? 1.0 : 0.5 - 0.5 * std::cos(M_PI * d / options_.edge_band);
            dst[q] = float(wgt * dst[q] + (1 - wgt) * (r.p[size_t(j) * 2 * nx_ + i] / norm + mean));
          }
      }
    }
  }
}

void DirectPotentialSolver::EvaluatePotential(int t, const std::vector<double>& depths,
                                              std::vector<float>* phi) const {
  const Modes m = FitFrame(t);
  const size_t cells = size_t(nx_) * ny_, nr = plans_->nreal(), nc = plans_->ncomplex();
  const int mxc = nx_ + 1;
  phi->assign(depths.size() * cells, 0.f);
  FftwBuffer<double> r(nr);
  FftwBuffer<fftw_complex> c(nc);
  const uint8_t* miss = surface_->missing.data() + size_t(t) * cells;
  for (size_t zi = 0; zi < depths.size(); ++zi) {
    for (int j = 0; j < 2 * ny_; ++j)
      for (int i = 0; i <= nx_; ++i) {
        const size_t p = size_t(j) * mxc + i;
        const cd val = m.a[p] * std::exp(std::hypot(kx_[i], ky_[j]) * depths[zi]);
        c.p[p][0] = val.real(), c.p[p][1] = val.imag();
      }
    fftw_execute_dft_c2r(plans_->inv, c.p, r.p);
    float* dst = phi->data() + zi * cells;
    for (int j = 0; j < ny_; ++j)
      for (int i = 0; i < nx_; ++i) {
        const size_t q = size_t(j) * nx_ + i;
        dst[q] = miss[q] ? NAN
                         : float(r.p[size_t(j) * 2 * nx_ + i] / double(nr) + m.mean_u * i * dx_ + m.mean_v * j * dy_);
      }
  }
}

}  // namespace whvs
