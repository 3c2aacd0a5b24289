// The subsurface field: the velocity potential of WHVS-Net Eq. (4),
//
//   Phi(X, Y, Z, t) = sum_nm a_nm(t) e^{kappa_nm Z} e^{i (k_n X + k_m Y)},  kappa = |k|  (deep water)
//
// fitted so that grad Phi at z = eta matches the surface velocity U of Eqs. (1)-(2), with the
// Tikhonov term of Eq. (5):  L = 1/2 || grad Phi|_{z=eta} - U ||^2 + lambda/2 sum ||kappa a||^2.
// Every mode is harmonic, so the fitted Phi satisfies Laplace's equation exactly and decays
// as e^{kappa Z} with depth (the bottom condition of deep water).
//
// PotentialSolver is the interface callers use; Create() picks the method by name:
//   "direct"   per-time-step regularized least squares, FFT-based (hydro/direct_solver.h)
//   "network"  the paper's fully connected network t -> a_nm(t) trained on L over the whole
//              record (libtorch; hydro/network_solver.h). Built only with libtorch
//              (WHVS_BUILD_MODEL=ON): without it Create("network") throws saying so.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "whvs/hydro/record.h"
#include "whvs/hydro/surface_velocity.h"

namespace whvs {

// Training of the network solver (hydro/network_solver.h; ignored by "direct").
struct NetworkSolverOptions {
  int epochs = 150;                  // passes over the record's frames (first fit, z = 0)
  int eta_epochs = 40;               // fine-tuning epochs after each z = eta correction
  double lr = 1e-2;                  // Adam learning rate (cosine decay to lr / 100 per stage)
  int batch_frames = 64;             // frames per minibatch
  int hidden = 64;                   // width of the hidden layers
  int hidden_layers = 2;             // number of hidden layers (SiLU)
  double mode_energy = 0.9999;       // retained modes hold this fraction of the fitted energy
  int max_modes = 6000;              // and are at most this many
  double time_energy = 0.9999;       // retained temporal features hold this fraction
  int max_time_features = 1024;      // and are at most this many
  unsigned long long seed = 1;       // torch::manual_seed
  // torch intra-op threads for training; 0 = OpenMP's count. Default 1: the minibatch
  // products are small, and on a loaded 2-core machine the pool's spin-waits cost far more than
  // they save (network_solver_test's plane wave: 0.45 s with 1 thread, 64 s with 2 at load 10).
  int threads = 1;
  void Check() const;                // throws whvs::Error naming the field
};

struct PotentialSolverOptions {
  std::string solver = "direct";  // direct | network (network: only in builds with libtorch)
  // Tikhonov weight of Eq. (5); < 0: chosen by generalized cross-validation (GCV, see
  // direct_solver.h), otherwise used as given (dimensionless: the penalty and the misfit are
  // both velocity energies).
  double lambda = -1;
  // Where the surface velocity is imposed: "eta" (z = eta, the paper: the linearized fit at
  // z = 0 corrected by fixed-point iterations on the Taylor term eta d/dz) or "mean" (z = 0,
  // linear theory).
  std::string fit_level = "eta";
  int eta_iterations = 3;         // fixed-point iterations of the z = eta correction
  int gcv_frames = 32;            // frames (evenly spread) whose misfits GCV sums
  // Weight of the horizontal components (U_x, U_y) in the misfit of Eq. (5), relative to U_z
  // (1 = Eq. (5) as written; 0 = fit to U_z alone).
  double horizontal_weight = 1.0;
  // "potential": the velocity at depth is grad Phi of the fitted Eq. (4) everywhere.
  // "blend": grad Phi in the interior; within `edge_band` of the grid edges it is blended
  // (cosine ramp) into the per-component continuation, each of U_x, U_y, U_z continued downward
  // on its own even mirror extension (each component of a potential flow is harmonic, and its
  // even extension has no jump, whereas the parity-consistent extension that Phi needs makes
  // U_x jump at the X edges and U_y at the Y edges). See direct_solver.h.
  std::string edge_mode = "potential";
  double edge_band = 4.0;  // m
  NetworkSolverOptions network;
  void Check() const;             // throws whvs::Error naming the field
};

class PotentialSolver {
 public:
  virtual ~PotentialSolver() = default;
  using Factory = std::function<std::unique_ptr<PotentialSolver>(const PotentialSolverOptions&)>;
  // Throws whvs::Error for an unknown solver, or for "network" when it is not registered (a
  // build without libtorch, or a program that does not link whvs_hydro_net).
  static std::unique_ptr<PotentialSolver> Create(const PotentialSolverOptions& options);
  static std::vector<std::string> Names();  // solvers registered in this program, "direct" first
  // Makes a solver known to Create() and Names() under `name`. "direct" is built in; the
  // network solver is registered by RegisterNetworkPotentialSolver() (hydro/network_solver.h,
  // library whvs_hydro_net), called by the layers above that link it (pipeline, tests, bench).
  static void Register(const std::string& name, Factory factory);

  // Prepares the fit over the whole record (chooses lambda; a network would train here).
  // `surface` must outlive the solver (it is read again by EvaluateFrame).
  virtual void Fit(const SurfaceVelocity& surface) = 0;
  // Velocity (m/s) at the levels `depths` (m, z <= 0, Z up from mean sea level) of frame t:
  // u, v, w resized to depths.size() * ny * nx, (z, y, x). Cells where the surface was missing
  // in this frame are NaN at all depths.
  virtual void EvaluateFrame(int t, const std::vector<double>& depths, std::vector<float>* u,
                             std::vector<float>* v, std::vector<float>* w) const = 0;
  // The potential Phi (m^2/s) at the levels, same layout (for checks such as Laplace's equation).
  virtual void EvaluatePotential(int t, const std::vector<double>& depths, std::vector<float>* phi) const = 0;
  // True if EvaluateFrame/EvaluatePotential may be called from several threads at once.
  virtual bool thread_safe() const = 0;
  virtual double lambda() const = 0;
  virtual std::string name() const = 0;
  // Solver-specific facts for summary.json (the network: seed, epochs, lr, layer sizes, ...).
  virtual nlohmann::json Details() const { return nlohmann::json::object(); }
};

}  // namespace whvs
