#include "whvs/hydro/network_solver.h"

#include <fftw3.h>
#include <omp.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <numeric>

#include "whvs/core/error.h"
#include "whvs/core/fftw_planner.h"
#include "whvs/core/logging.h"
#include "whvs/hydro/derivatives.h"
#include "whvs/hydro/direct_solver.h"

namespace whvs {

namespace {

struct Buffer {
  explicit Buffer(size_t n) : p(static_cast<double*>(fftw_malloc(sizeof(double) * std::max<size_t>(n, 1)))) {}
  ~Buffer() { fftw_free(p); }
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  double* p;
};

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// The three bases of grad Phi on the (ny x nx) grid: kind 0 = cos x cos (U_z, Phi), 1 = sin x cos
// (U_x), 2 = cos x sin (U_y). Forward: grid -> projection coefficients F (the field is
// sum F basis); inverse: F -> grid. A sine index q stands for the frequency q + 1.
class Transforms {
 public:
  Transforms(int ny, int nx) : ny_(ny), nx_(nx) {
    Buffer a(size()), b(size());
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    const fftw_r2r_kind fy[3] = {FFTW_REDFT10, FFTW_REDFT10, FFTW_RODFT10};
    const fftw_r2r_kind fx[3] = {FFTW_REDFT10, FFTW_RODFT10, FFTW_REDFT10};
    const fftw_r2r_kind iy[3] = {FFTW_REDFT01, FFTW_REDFT01, FFTW_RODFT01};
    const fftw_r2r_kind ix[3] = {FFTW_REDFT01, FFTW_RODFT01, FFTW_REDFT01};
    for (int k = 0; k < 3; ++k) {
      fwd_[k] = fftw_plan_r2r_2d(ny, nx, a.p, b.p, fy[k], fx[k], FFTW_ESTIMATE);
      inv_[k] = fftw_plan_r2r_2d(ny, nx, a.p, b.p, iy[k], ix[k], FFTW_ESTIMATE);
    }
  }
  ~Transforms() {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    for (int k = 0; k < 3; ++k) fftw_destroy_plan(fwd_[k]), fftw_destroy_plan(inv_[k]);
  }
  size_t size() const { return size_t(ny_) * nx_; }
  // in: grid (ny x nx); out: coefficients. Buffers from fftw_malloc (Buffer).
  void Forward(int kind, double* in, double* out) const {
    fftw_execute_r2r(fwd_[kind], in, out);
    const bool sx = kind == 1, sy = kind == 2;
    for (int j = 0; j < ny_; ++j) {
      const double fy = FwdScale(j, ny_, sy);
      for (int i = 0; i < nx_; ++i) out[size_t(j) * nx_ + i] *= fy * FwdScale(i, nx_, sx);
    }
  }
  // in: coefficients (overwritten); out: grid.
  void Inverse(int kind, double* in, double* out) const {
    const bool sx = kind == 1, sy = kind == 2;
    for (int j = 0; j < ny_; ++j) {
      const double fy = InvScale(j, ny_, sy);
      for (int i = 0; i < nx_; ++i) in[size_t(j) * nx_ + i] *= fy * InvScale(i, nx_, sx);
    }
    fftw_execute_r2r(inv_[kind], in, out);
  }
  // Grid norm sum_i b(i)^2 of the basis function with frequency n (cos: n in [0, N), sin: n in [1, N]).
  static double CosNorm(int n, int N) { return n == 0 ? N : 0.5 * N; }
  static double SinNorm(int n, int N) { return n == N ? N : 0.5 * N; }

 private:
  // FFTW's REDFT10 is 2 sum f cos, so F_n = Y_n / (2 |b_n|^2); REDFT01 is X_0 + 2 sum X_k cos.
  static double FwdScale(int q, int N, bool sine) {
    return sine ? (q == N - 1 ? 0.5 / N : 1.0 / N) : (q == 0 ? 0.5 / N : 1.0 / N);
  }
  static double InvScale(int q, int N, bool sine) { return sine ? (q == N - 1 ? 1.0 : 0.5) : (q == 0 ? 1.0 : 0.5); }
  int ny_, nx_;
  fftw_plan fwd_[3] = {}, inv_[3] = {};
};

double Mean(const std::vector<float>& v) {
  double s = 0;
  for (float x : v) s += x;
  return v.empty() ? 0 : s / double(v.size());
}

// gamma(tau) -> hidden layers (SiLU) -> linear on [gamma, h], times the output scales.
struct CoefficientNetImpl : torch::nn::Module {
  CoefficientNetImpl(int features, int hidden, int layers, int outputs, torch::Tensor scale) {
    int in = features;
    for (int l = 0; l < layers; ++l) {
      body->push_back(torch::nn::Linear(in, hidden));
      body->push_back(torch::nn::SiLU());
      in = hidden;
    }
    register_module("body", body);
    head = register_module("head", torch::nn::Linear(features + (layers > 0 ? hidden : 0), outputs));
    torch::NoGradGuard ng;
    head->weight.zero_();
    head->bias.zero_();
    scale_ = register_buffer("scale", scale);
  }
  torch::Tensor forward(const torch::Tensor& gamma) {
    torch::Tensor x = body->size() > 0 ? torch::cat({gamma, body->forward(gamma)}, 1) : gamma;
    return head->forward(x) * scale_;
  }
  torch::nn::Sequential body;
  torch::nn::Linear head{nullptr};
  torch::Tensor scale_;
};
TORCH_MODULE(CoefficientNet);

class NetworkPotentialSolver : public PotentialSolver {
 public:
  explicit NetworkPotentialSolver(const PotentialSolverOptions& o) : options_(o) { options_.Check(); }
  void Fit(const SurfaceVelocity& surface) override;
  void EvaluateFrame(int t, const std::vector<double>& depths, std::vector<float>* u, std::vector<float>* v,
                     std::vector<float>* w) const override;
  void EvaluatePotential(int t, const std::vector<double>& depths, std::vector<float>* phi) const override;
  bool thread_safe() const override { return true; }
  double lambda() const override { return lambda_; }
  std::string name() const override { return "network"; }
  nlohmann::json Details() const override { return details_; }

 private:
  struct Mode {
    int i, j;
    double kx, ky, kap;
  };
  // The fitted energy of pass 1: per mode (j * nx + i) sum_t A c*^2, and of the uniform
  // current sum_t N (<U_x>^2 + <U_y>^2).
  struct FittedEnergy {
    std::vector<double> modes;
    double mean = 0;
  };
  // The retained modes' share of the energy (kept_ holds them).
  struct KeptModes {
    double wave_energy = 0;  // all modes
    double kept_energy = 0;  // the retained ones
    double kappa_max = 0;    // largest wavenumber retained (rad/m)
  };
  // Least-squares targets of frame t for all modes (c*, size ny*nx) and the means; with
  // `net` (M + 2 values of the current fit) the data are first corrected to z = eta.
  void FrameTargets(int t, const float* net, std::vector<double>* cstar, double* mu, double* mv) const;
  double Train(torch::Tensor targets, int epochs, const char* stage);
  // Stages of Fit.
  void SetGrid(const SurfaceVelocity& s);
  double GcvLambda(const SurfaceVelocity& s) const;
  void SetModeWeights();
  FittedEnergy ModeEnergies() const;
  KeptModes SelectModes(const std::vector<double>& energy);
  torch::Tensor Targets(const std::vector<float>* net) const;
  void SetLossWeights(const FittedEnergy& fitted, const KeptModes& kept);
  int TimeFeatureCount(const torch::Tensor& targets) const;
  torch::Tensor TimeFeatures(int J) const;
  void RecordDetails(int J, int threads, const KeptModes& kept);
  void Predict();
  double RelativeMisfit(const torch::Tensor& targets);

  PotentialSolverOptions options_;
  const SurfaceVelocity* surface_ = nullptr;
  std::unique_ptr<Transforms> tr_;
  int nx_ = 0, ny_ = 0, nt_ = 0;
  double dx_ = 1, dy_ = 1, lambda_ = 0;
  std::vector<double> A_, bx_, by_, bz_;  // per mode (j * nx + i): c* = (bx X + by Y + bz Z) / A
  std::vector<int> kept_;                 // retained modes (indices j * nx + i)
  std::vector<float> coef_;               // nt x (M + 2): c of the kept modes, then U0, V0
  CoefficientNet net_{nullptr};
  torch::Tensor gamma_, weight_;
  double energy_norm_ = 1;
  nlohmann::json details_;
};

void NetworkPotentialSolver::FrameTargets(int t, const float* net, std::vector<double>* cstar, double* mu,
                                          double* mv) const {
  const size_t n = tr_->size();
  const GridRecord* comp[3] = {&surface_->uz, &surface_->ux, &surface_->uy};  // kinds 0, 1, 2
  std::vector<std::vector<double>> obs(3, std::vector<double>(n));
  for (int k = 0; k < 3; ++k) {
    GridRecord one(1, ny_, nx_, 1, dx_, dy_);
    std::copy(comp[k]->frame(t), comp[k]->frame(t) + n, one.data.begin());
    FillMissing(&one);
    const double mean = k > 0 ? Mean(one.data) : 0.0;
    if (k == 1) *mu = mean;
    if (k == 2) *mv = mean;
    for (size_t q = 0; q < n; ++q) obs[k][q] = one.data[q] - mean;
  }
  Buffer a(n), b(n);
  if (net) {
    const float* eta = surface_->eta_filled.frame(t);
    double emax = 0;
    for (size_t q = 0; q < n; ++q) emax = std::max(emax, double(std::abs(eta[q])));
    const double kap_c = emax > 0 ? 1 / (2 * emax) : 0;
    if (kap_c > 0)
      for (int k = 0; k < 3; ++k) {
        // d/dz of component k of grad Phi at z = 0, modes kappa <= kappa_c
        std::fill(a.p, a.p + n, 0.0);
        for (size_t r = 0; r < kept_.size(); ++r) {
          const int p = kept_[r], i = p % nx_, j = p / nx_;
          const double kap = std::hypot(M_PI * i / (nx_ * dx_), M_PI * j / (ny_ * dy_));
          if (kap > kap_c) continue;
          const double c = net[r];
          if (k == 0) a.p[p] = kap * kap * c;
          if (k == 1 && i > 0) a.p[size_t(j) * nx_ + i - 1] = -kap * M_PI * i / (nx_ * dx_) * c;
          if (k == 2 && j > 0) a.p[size_t(j - 1) * nx_ + i] = -kap * M_PI * j / (ny_ * dy_) * c;
        }
        tr_->Inverse(k, a.p, b.p);
        for (size_t q = 0; q < n; ++q) obs[k][q] -= eta[q] * b.p[q];
      }
  }
  std::vector<std::vector<double>> F(3, std::vector<double>(n));
  for (int k = 0; k < 3; ++k) {
    std::copy(obs[k].begin(), obs[k].end(), a.p);
    tr_->Forward(k, a.p, b.p);
    std::copy(b.p, b.p + n, F[k].begin());
  }
  cstar->assign(n, 0.0);
  for (int j = 0; j < ny_; ++j)
    for (int i = 0; i < nx_; ++i) {
      const size_t p = size_t(j) * nx_ + i;
      if (A_[p] <= 0) continue;
      const double X = i > 0 ? F[1][size_t(j) * nx_ + i - 1] : 0.0, Y = j > 0 ? F[2][size_t(j - 1) * nx_ + i] : 0.0;
      (*cstar)[p] = (bx_[p] * X + by_[p] * Y + bz_[p] * F[0][p]) / A_[p];
    }
}

double NetworkPotentialSolver::Train(torch::Tensor targets, int epochs, const char* stage) {
  const NetworkSolverOptions& no = options_.network;
  torch::optim::Adam opt(net_->parameters(), torch::optim::AdamOptions(no.lr));
  const int B = std::min(no.batch_frames, nt_);
  const int steps_per_epoch = (nt_ + B - 1) / B, total = std::max(1, epochs * steps_per_epoch);
  int step = 0;
  double last = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int e = 0; e < epochs; ++e) {
    const torch::Tensor perm = torch::randperm(nt_, torch::TensorOptions().dtype(torch::kLong));
    double sum = 0;
    for (int s = 0; s < steps_per_epoch; ++s, ++step) {
      const double lr = no.lr * (0.01 + 0.99 * 0.5 * (1 + std::cos(M_PI * step / total)));
      for (auto& g : opt.param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);
      const torch::Tensor idx = perm.slice(0, s * B, std::min(nt_, (s + 1) * B));
      const torch::Tensor pred = net_->forward(gamma_.index_select(0, idx));
      const torch::Tensor loss =
          (pred - targets.index_select(0, idx)).square().mul(weight_).sum() / (double(idx.size(0)) * energy_norm_);
      opt.zero_grad();
      loss.backward();
      opt.step();
      sum += loss.item<double>() * idx.size(0);
    }
    last = sum / nt_;
  }
  details_["stages"].push_back({{"stage", stage}, {"epochs", epochs}, {"final_loss", last}, {"seconds", Seconds(t0)}});
  WHVS_LOG_INFO("network solver: ", stage, ": ", epochs, " epochs, loss ", last, " (", Seconds(t0), " s)");
  return last;
}

// Checks the surface velocity record and takes its grid; the transforms of that grid.
void NetworkPotentialSolver::SetGrid(const SurfaceVelocity& s) {
  surface_ = &s;
  const GridRecord& ux = s.ux;
  WHVS_CHECK(ux.nt >= 2 && ux.nx >= 2 && ux.ny >= 2, "network solver: surface velocity grid too small (", ux.nx,
             " x ", ux.ny, " cells, ", ux.nt, " frames)");
  WHVS_CHECK(s.uy.data.size() == ux.data.size() && s.uz.data.size() == ux.data.size() &&
                 s.eta_filled.data.size() == ux.data.size(),
             "network solver: surface velocity components and eta differ in size");
  WHVS_CHECK(options_.edge_mode == "potential", "--edge-mode ", options_.edge_mode,
             ": only 'potential' is implemented for --solver network (blend: use --solver direct)");
  nx_ = ux.nx, ny_ = ux.ny, nt_ = ux.nt, dx_ = ux.dx, dy_ = ux.dy;
  tr_ = std::make_unique<Transforms>(ny_, nx_);
}

// lambda by the direct solver's GCV rule.
double NetworkPotentialSolver::GcvLambda(const SurfaceVelocity& s) const {
  PotentialSolverOptions d = options_;
  d.solver = "direct";
  DirectPotentialSolver direct(d);
  direct.Fit(s);
  return direct.lambda();
}

// Per-mode weights of the spectral form of Eq. (5): A_, bx_, by_, bz_.
void NetworkPotentialSolver::SetModeWeights() {
  const size_t n = size_t(nx_) * ny_;
  const double wh = options_.horizontal_weight;
  A_.assign(n, 0), bx_.assign(n, 0), by_.assign(n, 0), bz_.assign(n, 0);
  for (int j = 0; j < ny_; ++j)
    for (int i = 0; i < nx_; ++i) {
      const size_t p = size_t(j) * nx_ + i;
      const double kx = M_PI * i / (nx_ * dx_), ky = M_PI * j / (ny_ * dy_), kap = std::hypot(kx, ky);
      if (kap == 0) continue;
      const double wz = Transforms::CosNorm(i, nx_) * Transforms::CosNorm(j, ny_);
      const double wx = i > 0 ? Transforms::SinNorm(i, nx_) * Transforms::CosNorm(j, ny_) : 0.0;
      const double wy = j > 0 ? Transforms::CosNorm(i, nx_) * Transforms::SinNorm(j, ny_) : 0.0;
      A_[p] = wh * (wx * kx * kx + wy * ky * ky) + wz * kap * kap * (1 + lambda_);
      bx_[p] = -wh * wx * kx, by_[p] = -wh * wy * ky, bz_[p] = wz * kap;
    }
}

// Pass 1: the fitted energy of every mode, sum_t A c*^2.
NetworkPotentialSolver::FittedEnergy NetworkPotentialSolver::ModeEnergies() const {
  const size_t n = size_t(nx_) * ny_;
  FittedEnergy fitted;
  fitted.modes.assign(n, 0.0);
#pragma omp parallel
  {
    std::vector<double> local(n, 0.0), c;
    double me = 0;
#pragma omp for schedule(dynamic, 4)
    for (int t = 0; t < nt_; ++t) {
      double mu = 0, mv = 0;
      FrameTargets(t, nullptr, &c, &mu, &mv);
      for (size_t p = 0; p < n; ++p) local[p] += A_[p] * c[p] * c[p];
      me += double(n) * (mu * mu + mv * mv);
    }
#pragma omp critical
    {
      for (size_t p = 0; p < n; ++p) fitted.modes[p] += local[p];
      fitted.mean += me;
    }
  }
  return fitted;
}

// kept_: the modes of most energy, up to max_modes or mode_energy of the total, in index order.
NetworkPotentialSolver::KeptModes NetworkPotentialSolver::SelectModes(const std::vector<double>& energy) {
  const NetworkSolverOptions& no = options_.network;
  const size_t n = energy.size();
  KeptModes kept;
  kept.wave_energy = std::accumulate(energy.begin(), energy.end(), 0.0);
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return energy[a] > energy[b]; });
  kept_.clear();
  for (int p : order) {
    if (energy[p] <= 0 || int(kept_.size()) >= no.max_modes || kept.kept_energy >= no.mode_energy * kept.wave_energy)
      break;
    kept_.push_back(p);
    kept.kept_energy += energy[p];
  }
  std::sort(kept_.begin(), kept_.end());
  for (int p : kept_)
    kept.kappa_max =
        std::max(kept.kappa_max, std::hypot(M_PI * (p % nx_) / (nx_ * dx_), M_PI * (p / nx_) / (ny_ * dy_)));
  return kept;
}

// Pass 2: the targets of the kept modes, then U0, V0, per frame (nt x (M + 2)); with `net`
// (the current coefficients, nt x (M + 2)) the data corrected to z = eta.
torch::Tensor NetworkPotentialSolver::Targets(const std::vector<float>* net) const {
  const int M = int(kept_.size()), O = M + 2;
  torch::Tensor T = torch::zeros({nt_, O}, torch::kFloat);
  float* tp = T.data_ptr<float>();
#pragma omp parallel
  {
    std::vector<double> c;
#pragma omp for schedule(dynamic, 4)
    for (int t = 0; t < nt_; ++t) {
      double mu = 0, mv = 0;
      FrameTargets(t, net ? net->data() + size_t(t) * O : nullptr, &c, &mu, &mv);
      for (int r = 0; r < M; ++r) tp[size_t(t) * O + r] = float(c[kept_[r]]);
      tp[size_t(t) * O + M] = float(mu), tp[size_t(t) * O + M + 1] = float(mv);
    }
  }
  return T;
}

// The weights of the targets in the loss (A of each kept mode, N for U0 and V0) and the
// loss's normalization (the fitted energy per frame).
void NetworkPotentialSolver::SetLossWeights(const FittedEnergy& fitted, const KeptModes& kept) {
  const size_t n = size_t(nx_) * ny_;
  const int M = int(kept_.size()), O = M + 2;
  weight_ = torch::empty({O}, torch::kFloat);
  for (int r = 0; r < M; ++r) weight_[r] = float(A_[kept_[r]]);
  weight_[M] = float(n), weight_[M + 1] = float(n);
  energy_norm_ = std::max((kept.kept_energy + fitted.mean) / nt_, 1e-30);
}

// The number J of temporal features: the cosine frequencies holding time_energy of the
// energy of the targets along time (DCT-I of each), at least 1.
int NetworkPotentialSolver::TimeFeatureCount(const torch::Tensor& targets) const {
  const NetworkSolverOptions& no = options_.network;
  const size_t n = size_t(nx_) * ny_;
  const int M = int(kept_.size()), O = M + 2;
  std::vector<double> tspec(nt_, 0.0);
  const float* tp = targets.data_ptr<float>();
  Buffer a(nt_), b(nt_);
  fftw_plan plan;
  {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    plan = nt_ >= 2 ? fftw_plan_r2r_1d(nt_, a.p, b.p, FFTW_REDFT00, FFTW_ESTIMATE) : nullptr;
  }
  for (int r = 0; r < O; ++r) {
    const double wr = r < M ? A_[kept_[r]] : double(n);
    for (int t = 0; t < nt_; ++t) a.p[t] = tp[size_t(t) * O + r];
    fftw_execute_r2r(plan, a.p, b.p);
    for (int q = 0; q < nt_; ++q) tspec[q] += wr * b.p[q] * b.p[q];
  }
  {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    fftw_destroy_plan(plan);
  }
  const double total = std::accumulate(tspec.begin(), tspec.end(), 0.0);
  double acc = 0;
  int J = 0;
  while (J < nt_ && J < no.max_time_features && (total <= 0 || acc < no.time_energy * total)) acc += tspec[J++];
  return std::max(J, 1);
}

// The temporal features gamma_q(t) = cos(pi q tau), tau = t / (nt - 1), q < J: (nt x J).
torch::Tensor NetworkPotentialSolver::TimeFeatures(int J) const {
  torch::Tensor gamma = torch::empty({nt_, J}, torch::kFloat);
  float* g = gamma.data_ptr<float>();
  for (int t = 0; t < nt_; ++t)
    for (int q = 0; q < J; ++q)
      g[size_t(t) * J + q] = float(std::cos(M_PI * q * (nt_ > 1 ? double(t) / (nt_ - 1) : 0.0)));
  return gamma;
}

// details_: the training setup, the network's shape and the retained modes (stages: empty).
void NetworkPotentialSolver::RecordDetails(int J, int threads, const KeptModes& kept) {
  const NetworkSolverOptions& no = options_.network;
  const size_t n = size_t(nx_) * ny_;
  const int M = int(kept_.size()), O = M + 2;
  details_ = nlohmann::json::object();
  details_["seed"] = no.seed;
  details_["optimizer"] = "Adam";
  details_["lr"] = no.lr;
  details_["lr_schedule"] = "cosine decay to lr/100 per stage";
  details_["epochs"] = no.epochs;
  details_["eta_epochs"] = no.eta_epochs;
  details_["batch_frames"] = no.batch_frames;
  details_["threads"] = threads;
  std::vector<int> layers = {J};
  for (int l = 0; l < no.hidden_layers; ++l) layers.push_back(no.hidden);
  layers.push_back(O);
  details_["layer_sizes"] = layers;
  details_["architecture"] =
      "cos(pi j tau) features (j < time_features) -> hidden_layers x Linear(hidden) + SiLU -> Linear on [features, "
      "hidden] -> retained c_nm, U0, V0 (x rms scale)";
  details_["time_features"] = J;
  details_["hidden"] = no.hidden;
  details_["hidden_layers"] = no.hidden_layers;
  int64_t params = 0;
  for (const auto& p : net_->parameters()) params += p.numel();
  details_["parameters"] = params;
  details_["modes_total"] = int(n) - 1;
  details_["modes_kept"] = M;
  details_["mode_energy_kept"] = kept.wave_energy > 0 ? kept.kept_energy / kept.wave_energy : 1.0;
  details_["kappa_max_kept_rad_m"] = kept.kappa_max;
  details_["stages"] = nlohmann::json::array();
}

// coef_: the network evaluated at every frame.
void NetworkPotentialSolver::Predict() {
  const int O = int(kept_.size()) + 2;
  torch::NoGradGuard ng;
  torch::Tensor c = net_->forward(gamma_).contiguous();
  coef_.assign(c.data_ptr<float>(), c.data_ptr<float>() + size_t(nt_) * O);
}

// Misfit of coef_ against `targets`, relative to the fitted energy.
double NetworkPotentialSolver::RelativeMisfit(const torch::Tensor& targets) {
  const int O = int(kept_.size()) + 2;
  const torch::Tensor c = torch::from_blob(coef_.data(), {nt_, O}, torch::kFloat);
  return (c - targets).square().mul(weight_).sum().item<double>() / (double(nt_) * energy_norm_);
}

void NetworkPotentialSolver::Fit(const SurfaceVelocity& s) {
  const auto t_start = std::chrono::steady_clock::now();
  const NetworkSolverOptions& no = options_.network;
  SetGrid(s);
  torch::manual_seed(no.seed);
  // torch's intra-op pool: `threads` (default 1; see NetworkSolverOptions::threads). It shares
  // OpenMP with the rest of the program (at::set_num_threads sets OpenMP's count), so the
  // caller's count is restored when Fit returns.
  const int omp_threads = omp_get_max_threads();
  const int threads = no.threads > 0 ? no.threads : omp_threads;
  struct RestoreThreads {
    int n;
    ~RestoreThreads() { omp_set_num_threads(n); }
  } restore{omp_threads};

  // lambda: the direct solver's GCV rule unless given
  lambda_ = options_.lambda >= 0 ? options_.lambda : GcvLambda(s);
  SetModeWeights();
  const FittedEnergy fitted = ModeEnergies();
  const KeptModes kept = SelectModes(fitted.modes);
  torch::Tensor targets = Targets(nullptr);
  SetLossWeights(fitted, kept);

  // temporal features: cosine basis on tau = t / (nt - 1); J from the energy of c* along time
  const int J = TimeFeatureCount(targets);
  gamma_ = TimeFeatures(J);
  // output scales: rms of each target over the record
  const torch::Tensor scale = targets.square().mean(0).sqrt();
  net_ = CoefficientNet(J, no.hidden, no.hidden_layers, int(kept_.size()) + 2, scale);
  RecordDetails(J, threads, kept);

  at::set_num_threads(threads);
  Train(targets, no.epochs, "z=0");
  Predict();
  if (options_.fit_level == "eta") {
    for (int it = 0; it < options_.eta_iterations; ++it) {
      omp_set_num_threads(omp_threads);  // the correction passes run on OpenMP
      targets = Targets(&coef_);
      at::set_num_threads(threads);
      Train(targets, no.eta_epochs, "z=eta correction");
      Predict();
    }
  }
  // misfit of the final coefficients against the final targets (relative to the fitted energy)
  details_["final_relative_misfit"] = RelativeMisfit(targets);
  details_["fit_seconds"] = Seconds(t_start);
  gamma_ = torch::Tensor();
}

void NetworkPotentialSolver::EvaluateFrame(int t, const std::vector<double>& depths, std::vector<float>* u,
                                           std::vector<float>* v, std::vector<float>* w) const {
  WHVS_CHECK(surface_ && tr_, "network solver: Fit() must be called before evaluating a frame");
  WHVS_CHECK(t >= 0 && t < nt_, "network solver: frame ", t, " out of range [0, ", nt_, ")");
  const size_t n = tr_->size();
  const int M = int(kept_.size()), O = M + 2;
  const float* c = coef_.data() + size_t(t) * O;
  const uint8_t* miss = surface_->missing.data() + size_t(t) * n;
  std::vector<float>* out[3] = {w, u, v};  // kinds 0, 1, 2
  for (auto* o : out) o->assign(depths.size() * n, 0.f);
  Buffer a(n), b(n);
  for (size_t zi = 0; zi < depths.size(); ++zi) {
    const double z = depths[zi];
    WHVS_CHECK(z <= 0, "network solver: depth levels must be <= 0 m (below mean sea level), got ", z);
    for (int k = 0; k < 3; ++k) {
      std::fill(a.p, a.p + n, 0.0);
      for (int r = 0; r < M; ++r) {
        const int p = kept_[r], i = p % nx_, j = p / nx_;
        const double kx = M_PI * i / (nx_ * dx_), ky = M_PI * j / (ny_ * dy_), kap = std::hypot(kx, ky);
        const double e = c[r] * std::exp(kap * z);
        if (k == 0) a.p[p] = kap * e;
        if (k == 1 && i > 0) a.p[size_t(j) * nx_ + i - 1] = -kx * e;
        if (k == 2 && j > 0) a.p[size_t(j - 1) * nx_ + i] = -ky * e;
      }
      tr_->Inverse(k, a.p, b.p);
      const double mean = k == 1 ? c[M] : k == 2 ? c[M + 1] : 0.0;
      float* dst = out[k]->data() + zi * n;
      for (size_t q = 0; q < n; ++q) dst[q] = miss[q] ? NAN : float(b.p[q] + mean);
    }
  }
}

void NetworkPotentialSolver::EvaluatePotential(int t, const std::vector<double>& depths,
                                               std::vector<float>* phi) const {
  WHVS_CHECK(surface_ && tr_, "network solver: Fit() must be called before evaluating a frame");
  WHVS_CHECK(t >= 0 && t < nt_, "network solver: frame ", t, " out of range [0, ", nt_, ")");
  const size_t n = tr_->size();
  const int M = int(kept_.size()), O = M + 2;
  const float* c = coef_.data() + size_t(t) * O;
  const uint8_t* miss = surface_->missing.data() + size_t(t) * n;
  phi->assign(depths.size() * n, 0.f);
  Buffer a(n), b(n);
  for (size_t zi = 0; zi < depths.size(); ++zi) {
    std::fill(a.p, a.p + n, 0.0);
    for (int r = 0; r < M; ++r) {
      const int p = kept_[r], i = p % nx_, j = p / nx_;
      a.p[p] = c[r] * std::exp(std::hypot(M_PI * i / (nx_ * dx_), M_PI * j / (ny_ * dy_)) * depths[zi]);
    }
    tr_->Inverse(0, a.p, b.p);
    float* dst = phi->data() + zi * n;
    for (int j = 0; j < ny_; ++j)
      for (int i = 0; i < nx_; ++i) {
        const size_t q = size_t(j) * nx_ + i;
        dst[q] = miss[q] ? NAN : float(b.p[q] + c[M] * i * dx_ + c[M + 1] * j * dy_);
      }
  }
}

}  // namespace

void RegisterNetworkPotentialSolver() {
  PotentialSolver::Register(
      "network", [](const PotentialSolverOptions& o) { return std::make_unique<NetworkPotentialSolver>(o); });
}

}  // namespace whvs
