// whvs spectrum ETA_NC --out DIR [--reference GT_ETA_NC] [--point X Y] [--neighbourhood R]
//                [--segment N] [--no-3d] [--overwrite] [--quiet]
#include <cstdio>

#include "commands.h"
#include "option_cli.h"
#include "whvs/pipeline/spectrum.h"
#include "whvs/pipeline/spectrum_options.h"

namespace whvs::cli {

void setup_spectrum(CLI::App& app, SpectrumCommand& c) {
  AddOptions(app, SpectrumOptionTable(), c.options);
  app.get_option("eta")->required();
  app.get_option("--out")->required();
  app.add_flag("--quiet", c.quiet, "print nothing on success");
  RecordGivenOptions(app, c.given);
}

int run_spectrum(SpectrumCommand& c) {
  const SpectrumOptions& o = c.options;
  CheckValue("--depth", o.depth, true, "a finite depth in m (<= 0: deep water)");
  RefuseUnused(c.given, "--depth", !o.spectrum_3d,
               "the depth sets the dispersion shell of the 3D spectra, which --no-3d skips");
  const nlohmann::json r = RunSpectrum(o);
  if (!c.quiet) std::printf("whvs spectrum: %s -> %s\n%s", o.eta.c_str(), o.out.c_str(), FormatSpectrum(r).c_str());
  return 0;
}

}  // namespace whvs::cli
