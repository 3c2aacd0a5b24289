#include "whvs/pipeline/velocity_options.h"

namespace whvs {

namespace {

std::string SolverHelp() {
  std::string names;
  for (const std::string& n : VelocitySolverNames()) names += (names.empty() ? "" : ", ") + n;
  return "subsurface solver: direct (per-frame least squares) or network (t -> a_nm(t), libtorch); this build has: " +
         names;
}

// solver.network: the options of --solver network.
OptionTable<NetworkSolverOptions> MakeNetworkTable() {
  OptionTable<NetworkSolverOptions> t;
  t.Add({"epochs", "--net-epochs", "network: training epochs of the z = 0 fit", ""}, WHVS_FIELD(epochs))
      .Add({"eta_epochs", "--net-eta-epochs", "network: fine-tuning epochs after each z = eta correction", ""},
           WHVS_FIELD(eta_epochs))
      .Add({"lr", "--net-lr", "network: Adam learning rate (cosine decay to lr/100)", ""}, WHVS_FIELD(lr))
      .Add({"batch", "--net-batch", "network: frames per minibatch", ""}, WHVS_FIELD(batch_frames))
      .Add({"hidden", "--net-hidden", "network: hidden layer width", ""}, WHVS_FIELD(hidden))
      .Add({"layers", "--net-layers", "network: number of hidden layers", ""}, WHVS_FIELD(hidden_layers))
      .Add({"mode_energy", "--net-mode-energy", "network: retained modes hold this fraction of the fitted energy", ""},
           WHVS_FIELD(mode_energy))
      .Add({"max_modes", "--net-max-modes", "network: at most this many modes", ""}, WHVS_FIELD(max_modes))
      .Add({"threads", "--net-threads", "network: torch threads for training (0 = OpenMP's count)", "",
            /*recorded=*/false},
           WHVS_FIELD(threads))
      .Add({"time_energy", "", "network: retained temporal features hold this fraction of their energy", ""},
           WHVS_FIELD(time_energy))
      .Add({"max_time_features", "", "network: at most this many temporal features", ""},
           WHVS_FIELD(max_time_features))
      .Add({"seed", "--net-seed", "network: random seed (initialization, minibatch order), >= 0", ""},
           WHVS_FIELD(seed));
  return t;
}

OptionTable<VelocityOptions> MakeVelocityOptionTable() {
  OptionTable<VelocityOptions> t;
  t.Add({"eta", "eta", "input eta.nc (from whvs synth gt/ or whvs reconstruct)", ""}, WHVS_FIELD(eta_file))
      .Add({"out", "--out,-o", "output folder (must not exist unless --overwrite)", "", /*recorded=*/false},
           WHVS_FIELD(out))
      .AddList({"depths", "--depths", "depth levels, m, <= 0 (Z up from mean sea level)", ""}, 0,
               [](const VelocityOptions& o) { return o.depths; },
               [](VelocityOptions& o, const std::vector<double>& v) { o.depths = v; })
      .Add({"scheme", "--scheme",
            "derivatives: spectral (default, most accurate measured) or paper (backward 3-point in time, central in "
            "space)", ""},
           WHVS_FIELD(scheme))
      .Add({"time_derivative", "--time-derivative", "override: backward3, central2 or spectral", ""},
           WHVS_FIELD(time_derivative))
      .Add({"space_derivative", "--space-derivative", "override: central2, central4 or spectral", ""},
           WHVS_FIELD(space_derivative))
      .Add({"linear", "--linear", "linear theory (U_z = d eta/dt, U = grad ∫ -g eta dt) instead of Eqs. (1)-(3)", ""},
           WHVS_FIELD(linear))
      .Add({"linear_taylor", "--linear-taylor",
            "with --linear: continue the surface velocities from z = 0 to z = eta by one Taylor term (for a linear "
            "sea only: a real sea's bound waves already carry it)",
            ""},
           WHVS_FIELD(linear_taylor))
      .Add({"cutoff_hz", "--cutoff-hz", "time-integral high-pass cut-off, Hz (0 = max(2/T_record, 0.1 f_p))", ""},
           WHVS_FIELD(cutoff_hz))
      .Add({"anti_alias", "--anti-alias,!--no-anti-alias",
            "low-pass eta to the band the grid and frame rate resolve (|k| <= 0.8 pi / max(dx, dy) and k(0.8 f_Nyquist), "
            "f <= 0.8 f_Nyquist) before everything else: on (default; --anti-alias=off or --no-anti-alias turns it off)",
            ""},
           WHVS_FIELD(anti_alias))
      .Add({"denoise", "--denoise",
            "eta low-pass before the derivatives (Wiener gain in (k, omega), noise floor measured off the dispersion "
            "shell): auto (applied if the noise is >= 5% of std(eta)), on, off, or dispersion (the Wiener gain, then "
            "only the dispersion shell)", ""},
           WHVS_FIELD(denoise))
      .Add({"current_max", "--current-max",
            "--denoise dispersion: largest current speed whose Doppler shift the shell must keep, m/s", ""},
           WHVS_FIELD(current_max))
      .Add({"eta_std_gap", "--eta-std-gap",
            "treat cells whose eta_std is above this multiple of the record's median as gaps (0 = off; needs eta_std "
            "in the eta.nc)", ""},
           WHVS_FIELD(eta_std_gap))
      .Add({"solver", "--solver", SolverHelp(), ""}, WHVS_FIELD(solver.solver))
      .Include(MakeNetworkTable(), WHVS_FIELD(solver.network), "net_")
      .Add({"lambda_", "--lambda", "Tikhonov weight of Eq. (5) (< 0: chosen by GCV)", ""}, WHVS_FIELD(solver.lambda))
      .Add({"fit_level", "--fit-level", "where the surface velocity is imposed: eta or mean (z = 0)", ""},
           WHVS_FIELD(solver.fit_level))
      .Add({"edge_mode", "--edge-mode",
            "potential (grad Phi everywhere) or blend (per-component continuation within --edge-band of the grid "
            "edges)", ""},
           WHVS_FIELD(solver.edge_mode))
      .Add({"edge_band", "--edge-band", "blend band width, m", ""}, WHVS_FIELD(solver.edge_band))
      .Add({"truth", "--truth", "whvs synth folder (or its gt/velocity.nc): compare with the exact velocities", ""},
           WHVS_FIELD(truth))
      .Add({"metrics_margin", "--metrics-margin", "interior metrics: cells at least this far from the edges, m", ""},
           WHVS_FIELD(metrics_margin))
      .Add({"vtk", "--vtk", "write vtk/ (structured grids + velocity.pvd for ParaView)", ""}, WHVS_FIELD(vtk))
      .Add({"vtk_every", "--vtk-every", "VTK: every N-th frame", ""}, WHVS_FIELD(vtk_every))
      .Add({"figures", "--figures", "number of U_z-over-eta PNGs (0 = none)", ""}, WHVS_FIELD(figures))
      .Add({"frames", "--frames", "frame range A:B (indices, B exclusive; default all)", ""}, WHVS_FIELD(frames))
      .Add({"overwrite", "--overwrite", "replace an existing output folder", "", /*recorded=*/false},
           WHVS_FIELD(overwrite))
      // No flag: the Python keywords and the records.
      .Add({"eta_iterations", "", "fixed-point iterations of the z = eta correction", ""},
           WHVS_FIELD(solver.eta_iterations))
      .Add({"gcv_frames", "", "frames (evenly spread) whose misfits GCV sums", ""}, WHVS_FIELD(solver.gcv_frames))
      .Add({"horizontal_weight", "", "weight of U_x, U_y in the misfit of Eq. (5), relative to U_z", ""},
           WHVS_FIELD(solver.horizontal_weight));
  return t;
}

}  // namespace

const OptionTable<VelocityOptions>& VelocityOptionTable() {
  static const OptionTable<VelocityOptions> table = MakeVelocityOptionTable();
  return table;
}

}  // namespace whvs
