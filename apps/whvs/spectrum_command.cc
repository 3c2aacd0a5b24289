// whvs spectrum ETA_NC --out DIR [--reference GT_ETA_NC] [--point X Y] [--neighbourhood R]
//                [--segment N] [--no-3d] [--overwrite] [--quiet]
#include <cstdio>

#include "commands.h"
#include "whvs/pipeline/spectrum.h"

namespace whvs::cli {

void setup_spectrum(CLI::App& app, SpectrumCommand& c) {
  app.add_option("eta", c.options.eta, "eta NetCDF (OUT/eta.nc of whvs reconstruct, or gt/eta.nc of whvs synth)")
      ->required();
  app.add_option("--out", c.options.out, "output folder (spectrum.json, psd.csv, spectrum.nc, figures)")->required();
  app.add_option("--reference", c.options.reference,
                 "reference eta NetCDF (e.g. the synthetic ground truth gt/eta.nc) to compare with");
  app.add_option("--point", c.point, "analysis point X Y in m (default: the grid centre)")->expected(2);
  app.add_option("--neighbourhood", c.options.neighbourhood,
                 "average the series over the grid nodes within this radius, m (0: nearest node)")
      ->capture_default_str();
  app.add_option("--segment", c.options.segment, "Welch segment length, samples (even)")->capture_default_str();
  app.add_option("--depth", c.options.depth, "water depth for the dispersion shell, m (<= 0: deep water)")
      ->capture_default_str();
  app.add_flag("--no-3d", c.no_3d, "skip the 3D wavenumber-frequency and directional spectra");
  app.add_flag("--no-figures", c.no_figures, "do not write the PNG figures");
  app.add_flag("--overwrite", c.options.overwrite, "replace an existing output folder");
  app.add_flag("--quiet", c.quiet, "print nothing on success");
  RecordGivenOptions(app, c.given);
}

int run_spectrum(SpectrumCommand& c) {
  const SpectrumOptions& o = c.options;
  CheckValue("--depth", o.depth, true, "a finite depth in m (<= 0: deep water)");
  RefuseUnused(c.given, "--depth", c.no_3d, "the depth sets the dispersion shell of the 3D spectra, which --no-3d skips");
  if (!c.point.empty()) {
    c.options.has_point = true;
    c.options.point_x = c.point[0];
    c.options.point_y = c.point[1];
  }
  c.options.spectrum_3d = !c.no_3d;
  c.options.figures = !c.no_figures;
  const nlohmann::json r = RunSpectrum(c.options);
  if (!c.quiet)
    std::printf("whvs spectrum: %s -> %s\n%s", c.options.eta.c_str(), c.options.out.c_str(), FormatSpectrum(r).c_str());
  return 0;
}

}  // namespace whvs::cli
