// The direct subsurface solver: Eq. (5) solved per time step by regularized least squares in
// the Fourier domain (matrix-free, one set of 2D FFTs per frame).
//
// Domain. The (non-periodic) grid is extended by mirror images in X and Y to a 2nx x 2ny
// periodic domain with the parity of the gradient of an even potential: U_z evenly, U_x oddly
// across the X edges (evenly across Y), U_y oddly across the Y edges; the mean horizontal velocity
// is taken out first. The modes of Eq. (4) are the FFT modes of that domain,
// k = (pi n / (nx dx), pi m / (ny dy)). Only the original quadrant is returned. The odd
// reflection makes U_x jump at the X edges (U_y at the Y edges) unless it vanishes there, and
// the field below the edges depends on the unobserved surface outside the grid (weight ~|z|/(pi d)
// at distance d, the half-space Poisson kernel): accuracy drops within a few |z| of the edges
// (README table: "all" vs "interior"). PotentialSolverOptions::edge_mode "blend" replaces grad Phi
// there by each component continued on its own even extension (no jump), which is more accurate.
//
// Per mode (kappa > 0), with G = (i kx, i ky, kappa) the gradient of one mode at z = 0 and
// d = (Ux^, Uy^, Uz^) the transformed surface velocity, Eq. (5) linearized at z = 0 is
//   min |G a - d|^2 + lambda kappa^2 |a|^2   =>   a = G* d / ((2 + lambda) kappa^2)
// (|G|^2 = 2 kappa^2). The kappa = 0 mode: the mean horizontal velocity is kept as a uniform,
// depth-independent current (Phi += Ux_mean X + Uy_mean Y); a mean U_z cannot belong to a
// decaying potential and is dropped.
//
// lambda by GCV (Golub-Heath-Wahba): the influence matrix of each mode is s P_G with
// s = 2 / (2 + lambda) and P_G the projector on G, so with P = sum |G* d|^2 / |G|^2 (the part of
// the data a potential flow can explain) and R = sum |d|^2 - P (what it cannot: noise,
// inconsistency between the three components), GCV(s) = (R + (1 - s)^2 P) / (3 - s)^2 up to a
// constant, minimized in closed form at s = 1 - R / (2P) (clamped to [0.05, 1]). P and R are
// summed over `gcv_frames` frames spread over the record; one lambda for the whole record.
// With Eq. (5) as written the penalty acts as the same shrink s on every mode (the paper's
// ||kappa a||^2 is the velocity energy of the mode up to the factor 2).
//
// z = eta (fit_level "eta"): the data are observed at z = eta, not 0. Taylor to first order,
// grad Phi(eta) = grad Phi(0) + eta d/dz grad Phi(0); fixed point: fit a from d - eta (d/dz G a)
// with the previous a, eta_iterations times. The correction uses only modes with
// kappa <= 1 / (2 max|eta|) (for shorter waves the Taylor series in kappa eta does not converge
// fast and the iteration would amplify them); they keep the z = 0 fit.
//
// Missing cells: the surface velocity is filled per frame like eta (FillMissing) before the
// FFT; the outputs are NaN below cells that were missing in that frame.
#pragma once

#include <complex>
#include <vector>

#include "whvs/hydro/potential_solver.h"

namespace whvs {

class DirectPotentialSolver : public PotentialSolver {
 public:
  explicit DirectPotentialSolver(const PotentialSolverOptions& options);
  ~DirectPotentialSolver() override;
  void Fit(const SurfaceVelocity& surface) override;
  void EvaluateFrame(int t, const std::vector<double>& depths, std::vector<float>* u, std::vector<float>* v,
                     std::vector<float>* w) const override;
  void EvaluatePotential(int t, const std::vector<double>& depths, std::vector<float>* phi) const override;
  bool thread_safe() const override { return true; }
  double lambda() const override { return lambda_; }
  std::string name() const override { return "direct"; }
  // GCV sums of the last Fit (see file comment); 0 when lambda was given.
  double gcv_explained() const { return gcv_p_; }
  double gcv_unexplained() const { return gcv_r_; }

  // The fitted coefficients of one frame on the mirrored domain (2ny x (nx + 1), r2c layout),
  // and the uniform current. Public for tests and the benchmark.
  struct Modes {
    std::vector<std::complex<double>> a;
    double mean_u = 0, mean_v = 0;
  };
  Modes FitFrame(int t) const;

 private:
  struct Plans;
  PotentialSolverOptions options_;
  const SurfaceVelocity* surface_ = nullptr;
  double lambda_ = 0, gcv_p_ = 0, gcv_r_ = 0;
  int nx_ = 0, ny_ = 0;
  double dx_ = 1, dy_ = 1;
  std::vector<double> kx_, ky_;   // wavenumbers of the r2c layout (kx: nx+1, ky: 2ny)
  Plans* plans_ = nullptr;
};

}  // namespace whvs
