// The network subsurface solver (WHVS-Net §2.5, solver (b)): a fully connected network
// t -> a_nm(t) that outputs the coefficients of the potential of Eq. (4) for every frame,
// trained with Adam on the loss of Eq. (5) over the whole record (libtorch, CPU).
//
// Modes. The same domain and modes as the direct solver (hydro/direct_solver.h): the grid is
// extended by mirror images to a periodic 2nx x 2ny domain with the parity of an even Phi, whose
// modes are the FFT modes k = (pi n / (nx dx), pi m / (ny dy)). On the original grid an even
// potential is a cosine series, so a_nm is real and the basis is
//   Phi = sum_nm c_nm(t) cos(k_n (X + dx/2)) cos(k_m (Y + dy/2)) e^{kappa_nm Z} + U0 X + V0 Y,
// (X, Y from the first cell; the half cell is the mirror's symmetry axis), with the uniform
// current (U0, V0)(t) as the kappa = 0 mode, as in the direct solver. Every mode is harmonic
// and decays as e^{kappa Z}: the network's Phi satisfies Laplace's equation and the deep-water
// bottom condition by construction, whatever the weights.
//
// Loss in the spectral domain. grad Phi at z = 0 is, component by component, a DST/DCT series:
// U_x has -k_n c_nm on sin(k_n X) cos(k_m Y), U_y -k_m c_nm on cos sin, U_z kappa c_nm on cos cos.
// By Parseval (the discrete cosine/sine bases are orthogonal on the grid) the grid sum of
// Eq. (5),  sum_cells |grad Phi - U|^2 + lambda sum_nm w_nm kappa^2 c_nm^2,  equals
//   sum_nm A_nm (c_nm - c*_nm)^2 + (U0 - <U_x>)^2 N + (V0 - <U_y>)^2 N + const
// with A_nm = w^x k_n^2 + w^y k_m^2 + w^z kappa^2 (1 + lambda) (w: the grid norms of the basis
// functions, N the number of cells), c* the per-frame least-squares solution (= the direct
// solver's), and const the part no potential explains. So the network is trained on the
// exact Eq. (5) misfit, evaluated from three 2D DCT/DSTs of each frame once, without any
// per-point evaluation; `horizontal_weight` scales w^x, w^y as in the direct solver.
//
// Retained modes (to keep the output layer small): the modes sorted by their share of the
// fitted energy sum_t A c*^2, the smallest set holding `mode_energy` of it (at most
// `max_modes`); the others are zero (their energy is reported in Details()).
//
// Network. Input: normalized time tau = t / (nt - 1) in [0, 1] encoded by the cosine features
// gamma_j = cos(pi j tau), j < J (complete on the record's frames: the time analogue of the
// mirror), J the smallest count holding `time_energy` of the energy of c* along time (DCT-I of
// each retained mode). Body: `hidden_layers` fully connected layers of `hidden` units (SiLU)
// on gamma; output: one linear layer on [gamma, h] -> (M + 2) values (M retained c_nm, U0, V0),
// each multiplied by its target's rms over the record (output normalization), zero-initialized
// (the fit starts from Phi = 0). Trained with Adam (minibatches of `batch_frames` frames,
// shuffled with `seed`, learning rate cosine-decayed from lr to lr/100 in every stage) on the
// normalized Eq. (5) loss (divided by the data's energy, so 0 = perfect, 1 = Phi = 0).
//
// z = eta (fit_level "eta"): as in the direct solver, the data are corrected by the Taylor
// term, d <- d - eta d/dz grad Phi(0), with grad Phi from the current network and only modes
// with kappa <= 1 / (2 max|eta|) in the correction; after each of `eta_iterations` corrections
// the targets c* are recomputed and the network fine-tuned for `eta_epochs` epochs. The velocity
// is therefore imposed at z = eta to first order in kappa eta, not by evaluating the network's
// Phi at the scattered points (x, y, eta), which the spectral loss avoids.
//
// After training the network is evaluated once for every frame and the coefficients kept
// (nt x (M + 2) floats); EvaluateFrame then needs 3 inverse 2D DCT/DSTs per depth level on the
// original grid (no torch), and is thread-safe.
//
// lambda: the direct solver's GCV rule (hydro/direct_solver.h) unless given.
#pragma once

#include <memory>

#include "whvs/hydro/potential_solver.h"

namespace whvs {

// Library whvs_hydro_net (builds with libtorch): registers this solver as "network" with
// PotentialSolver::Register. Idempotent; call it before PotentialSolver::Create.
void RegisterNetworkPotentialSolver();

}  // namespace whvs
