#include <cstdio>

#include "commands.h"
#include "option_cli.h"
#include "whvs/core/logging.h"
#include "whvs/pipeline/velocity.h"
#include "whvs/pipeline/velocity_options.h"

namespace whvs::cli {

void setup_velocity(CLI::App& app, VelocityCommand& c) {
  VelocityOptions& o = c.options;
  AddOptions(app, VelocityOptionTable(), o);
  app.get_option("eta")->required();
  app.get_option("--out")->required();
  app.get_option("--depths")->delimiter(',')->default_str(CLI::detail::to_string(o.depths));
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
