#include "whvs/pipeline/spectrum_options.h"

namespace whvs {

namespace {

OptionTable<SpectrumOptions> MakeSpectrumOptionTable() {
  OptionTable<SpectrumOptions> t;
  t.Add({"eta", "eta", "eta NetCDF (OUT/eta.nc of whvs reconstruct, or gt/eta.nc of whvs synth)", ""}, WHVS_FIELD(eta))
      .Add({"out", "--out", "output folder (spectrum.json, psd.csv, spectrum.nc, figures)", "", /*recorded=*/false},
           WHVS_FIELD(out))
      .Add({"reference", "--reference",
            "reference eta NetCDF (e.g. the synthetic ground truth gt/eta.nc) to compare with", ""},
           WHVS_FIELD(reference))
      .AddList({"point", "--point", "analysis point X Y in m (default: the grid centre)", ""}, 2,
               [](const SpectrumOptions& o) {
                 return o.has_point ? std::vector<double>{o.point_x, o.point_y} : std::vector<double>{};
               },
               [](SpectrumOptions& o, const std::vector<double>& v) {
                 o.has_point = true;
                 o.point_x = v.at(0);
                 o.point_y = v.at(1);
               })
      .Add({"neighbourhood", "--neighbourhood",
            "average the series over the grid nodes within this radius, m (0: nearest node)", ""},
           WHVS_FIELD(neighbourhood))
      .Add({"segment", "--segment", "Welch segment length, samples (even)", ""}, WHVS_FIELD(segment))
      .Add({"depth", "--depth", "water depth for the dispersion shell, m (<= 0: deep water)", ""}, WHVS_FIELD(depth))
      .Add({"x_bearing_deg", "--x-bearing",
            "compass bearing that the grid's +X points to, degrees clockwise from North (efth's nautical dir; "
            "default 90: X east)",
            ""},
           WHVS_FIELD(x_bearing_deg))
      .Add({"spectrum_3d", "!--no-3d", "skip the 3D wavenumber-frequency and directional spectra", ""},
           WHVS_FIELD(spectrum_3d))
      .Add({"figures", "!--no-figures", "do not write the PNG figures", ""}, WHVS_FIELD(figures))
      .Add({"overwrite", "--overwrite", "replace an existing output folder", "", /*recorded=*/false},
           WHVS_FIELD(overwrite))
      // No flag: the Python keywords and the records.
      .Add({"confidence", "", "level of the PSD confidence interval, (0, 1)", ""}, WHVS_FIELD(confidence))
      .Add({"peak_band_lo", "", "lower edge of the directional peak band, multiple of fp", ""},
           WHVS_FIELD(peak_band_lo))
      .Add({"peak_band_hi", "", "upper edge of the directional peak band, multiple of fp", ""},
           WHVS_FIELD(peak_band_hi))
      .Add({"theta_bins", "", "direction bins of S(theta, f)", ""}, WHVS_FIELD(theta_bins))
      .Add({"tail_equilibrium_lo", "", "equilibrium tail band, lower edge, multiple of fp", ""},
           WHVS_FIELD(tail.equilibrium_lo))
      .Add({"tail_equilibrium_hi", "", "equilibrium tail band, upper edge, multiple of fp", ""},
           WHVS_FIELD(tail.equilibrium_hi))
      .Add({"tail_saturation_lo", "", "saturation tail band, lower edge, multiple of fp", ""},
           WHVS_FIELD(tail.saturation_lo))
      .Add({"tail_saturation_hi", "", "saturation tail band, upper edge, multiple of fp", ""},
           WHVS_FIELD(tail.saturation_hi))
      .Add({"tail_max_fraction_nyquist", "", "upper clip of both tail bands, fraction of fs/2", ""},
           WHVS_FIELD(tail.max_fraction_nyquist))
      .Add({"tail_min_bins", "", "tail fits need at least this many PSD bins", ""}, WHVS_FIELD(tail.min_bins))
      .Add({"tail_min_band_ratio", "", "tail fits need a band at least this wide (f_hi / f_lo)", ""},
           WHVS_FIELD(tail.min_band_ratio));
  return t;
}

}  // namespace

const OptionTable<SpectrumOptions>& SpectrumOptionTable() {
  static const OptionTable<SpectrumOptions> table = MakeSpectrumOptionTable();
  return table;
}

}  // namespace whvs
