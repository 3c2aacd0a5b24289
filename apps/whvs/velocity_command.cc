#include <cstdio>

#include "commands.h"
#include "whvs/core/logging.h"
#include "whvs/pipeline/velocity.h"

namespace whvs::cli {

void setup_velocity(CLI::App& app, VelocityCommand& c) {
  VelocityOptions& o = c.options;
  app.add_option("eta", o.eta_file, "input eta.nc (from whvs synth gt/ or whvs reconstruct)")->required();
  app.add_option("--out,-o", o.out, "output folder (must not exist unless --overwrite)")->required();
  app.add_option("--depths", o.depths, "depth levels, m, <= 0 (Z up from mean sea level)")
      ->delimiter(',')
      ->capture_default_str();
  app.add_option("--scheme", o.scheme, "derivatives: spectral (default, most accurate measured) or paper "
                                       "(backward 3-point in time, central in space)")
      ->capture_default_str();
  app.add_option("--time-derivative", o.time_derivative, "override: backward3, central2 or spectral");
  app.add_option("--space-derivative", o.space_derivative, "override: central2, central4 or spectral");
  app.add_flag("--linear", o.linear, "linear theory (U_z = d eta/dt, U = grad ∫ -g eta dt) instead of Eqs. (1)-(3)");
  app.add_option("--cutoff-hz", o.cutoff_hz, "time-integral high-pass cut-off, Hz (0 = max(2/T_record, 0.1 f_p))")
      ->capture_default_str();
  std::string names;
  for (const std::string& n : VelocitySolverNames()) names += (names.empty() ? "" : ", ") + n;
  app.add_option("--denoise", o.denoise, "eta low-pass before the derivatives (Wiener gain in (k, omega), noise floor "
                                         "measured off the dispersion shell): auto (applied if the noise is >= 5% of "
                                         "std(eta)), on, off")
      ->capture_default_str();
  app.add_option("--solver", o.solver.solver,
                 "subsurface solver: direct (per-frame least squares) or network (t -> a_nm(t), libtorch); this "
                 "build has: " + names)
      ->capture_default_str();
  NetworkSolverOptions& n = o.solver.network;
  app.add_option("--net-epochs", n.epochs, "network: training epochs of the z = 0 fit")->capture_default_str();
  app.add_option("--net-eta-epochs", n.eta_epochs, "network: fine-tuning epochs after each z = eta correction")
      ->capture_default_str();
  app.add_option("--net-lr", n.lr, "network: Adam learning rate (cosine decay to lr/100)")->capture_default_str();
  app.add_option("--net-batch", n.batch_frames, "network: frames per minibatch")->capture_default_str();
  app.add_option("--net-hidden", n.hidden, "network: hidden layer width")->capture_default_str();
  app.add_option("--net-layers", n.hidden_layers, "network: number of hidden layers")->capture_default_str();
  app.add_option("--net-mode-energy", n.mode_energy, "network: retained modes hold this fraction of the fitted energy")
      ->capture_default_str();
  app.add_option("--net-max-modes", n.max_modes, "network: at most this many modes")->capture_default_str();
  app.add_option("--net-threads", n.threads, "network: torch threads for training (0 = OpenMP's count)")
      ->capture_default_str();
  app.add_option("--net-seed", n.seed, "network: random seed (initialization, minibatch order), >= 0")
      ->capture_default_str()
      ->check(  // an unsigned option would take -1 as 2^64 - 1
          [](const std::string& v) { return v.find('-') == std::string::npos ? "" : "must be >= 0, got " + v; });
  app.add_option("--lambda", o.solver.lambda, "Tikhonov weight of Eq. (5) (< 0: chosen by GCV)")->capture_default_str();
  app.add_option("--fit-level", o.solver.fit_level, "where the surface velocity is imposed: eta or mean (z = 0)")
      ->capture_default_str();
  app.add_option("--edge-mode", o.solver.edge_mode, "potential (grad Phi everywhere) or blend (per-component "
                                                     "continuation within --edge-band of the grid edges)")
      ->capture_default_str();
  app.add_option("--edge-band", o.solver.edge_band, "blend band width, m")->capture_default_str();
  app.add_option("--truth", o.truth, "whvs synth folder (or its gt/velocity.nc): compare with the exact velocities");
  app.add_option("--metrics-margin", o.metrics_margin, "interior metrics: cells at least this far from the edges, m")
      ->capture_default_str();
  app.add_flag("--vtk", o.vtk, "write vtk/ (structured grids + velocity.pvd for ParaView)");
  app.add_option("--vtk-every", o.vtk_every, "VTK: every N-th frame")->capture_default_str();
  app.add_option("--figures", o.figures, "number of U_z-over-eta PNGs (0 = none)")->capture_default_str();
  app.add_option("--frames", o.frames, "frame range A:B (indices, B exclusive; default all)");
  app.add_flag("--overwrite", o.overwrite, "replace an existing output folder");
  app.add_flag("--quiet,-q", c.quiet, "no progress output");
  RecordGivenOptions(app, c.given);
}

int run_velocity(VelocityCommand& c) {
  if (c.quiet) SetLogLevel(LogLevel::kWarning);
  const VelocityOptions& o = c.options;
  const GivenOptions& given = c.given;
  CheckValue("--cutoff-hz", o.cutoff_hz, o.cutoff_hz >= 0, "a finite frequency >= 0 Hz (0 = automatic)");
  CheckValue("--edge-band", o.solver.edge_band, o.solver.edge_band > 0, "a finite width > 0 m");
  CheckValue("--metrics-margin", o.metrics_margin, o.metrics_margin >= 0, "a finite distance >= 0 m");
  // Options that the others given make do nothing.
  const bool network = o.solver.solver == "network";
  for (const char* flag : {"--net-epochs", "--net-eta-epochs", "--net-lr", "--net-batch", "--net-hidden", "--net-layers",
                           "--net-mode-energy", "--net-max-modes", "--net-threads", "--net-seed"})
    RefuseUnused(given, flag, !network, "an option of --solver network; the solver is " + o.solver.solver);
  RefuseUnused(given, "--edge-band", o.solver.edge_mode != "blend",
               "the blend band of --edge-mode blend; the edge mode is " + o.solver.edge_mode);
  RefuseUnused(given, "--metrics-margin", o.truth.empty(), "sets the interior metrics against --truth, which is not given");
  RefuseUnused(given, "--vtk-every", !o.vtk, "needs --vtk");
  const nlohmann::json s = RunVelocity(c.options);
  std::printf("whvs velocity: %s -> %s\n%s", c.options.eta_file.c_str(), c.options.out.c_str(),
              FormatVelocitySummary(s).c_str());
  return 0;
}

}  // namespace whvs::cli
