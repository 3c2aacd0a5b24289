// `whvs spectrum` driver (see spectrum.h).
#include "whvs/pipeline/spectrum.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <utility>
#include <vector>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/core/version.h"
#include "whvs/io/figure.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/pipeline/spectrum_options.h"
#include "whvs/waves/eta_volume.h"
#include "whvs/waves/psd.h"

namespace whvs {
namespace fs = std::filesystem;
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = 180 / kPi;

std::string Fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.1f", v);
  return buf;
}

struct Analysis {
  PointSeries series;
  Psd psd;
  WaveParameters params;
  ConfidenceFactors ci;
  bool has3d = false;
  Spectrum3d s3;
  DirectionalStats peak, all;
};

// R^2 (1 - SS_res / SS_tot about the reference's mean), RMSE, NRMSE (RMSE / range of the
// reference), as DESIGN.md defines them for eta; used for PSD amplitudes and series.
struct Agreement {
  double r2 = NAN, rmse = NAN, nrmse = NAN;
  size_t n = 0;
};
Agreement Compare(const std::vector<double>& a, const std::vector<double>& ref) {
  Agreement g;
  double mean = 0, lo = INFINITY, hi = -INFINITY;
  for (size_t i = 0; i < a.size(); ++i) mean += ref[i], lo = std::min(lo, ref[i]), hi = std::max(hi, ref[i]);
  g.n = a.size();
  if (g.n == 0) return g;
  mean /= g.n;
  double ss_res = 0, ss_tot = 0;
  for (size_t i = 0; i < a.size(); ++i)
    ss_res += (a[i] - ref[i]) * (a[i] - ref[i]), ss_tot += (ref[i] - mean) * (ref[i] - mean);
  g.rmse = std::sqrt(ss_res / g.n);
  g.r2 = ss_tot > 0 ? 1 - ss_res / ss_tot : NAN;
  g.nrmse = hi > lo ? g.rmse / (hi - lo) : NAN;
  return g;
}

nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json TailJson(const PowerLawFit& f, double lo_fp, double hi_fp) {
  return {{"band_hz", {Num(f.f_lo), Num(f.f_hi)}}, {"band_fp_multiples_requested", {lo_fp, hi_fp}},
          {"exponent", Num(f.exponent)}, {"amplitude_m2_hz_pow_minus1_minus_p", Num(f.amplitude)},
          {"bins", f.bins}, {"r2_loglog", Num(f.r2)}, {"status", f.status}};
}

nlohmann::json DirJson(const DirectionalStats& d) {
  return {{"band_hz", {Num(d.f_lo), Num(d.f_hi)}},
          {"energy_m2", Num(d.energy)},
          {"mean_direction_deg", Num(d.mean_direction * kDeg)},
          {"peak_direction_deg", Num(d.peak_direction * kDeg)},
          {"m1", Num(d.m1)},
          {"spread_deg", Num(d.spread * kDeg)},
          {"equivalent_cos2s_s", Num(d.spread > 0 ? 2 / (d.spread * d.spread) - 1 : NAN)}};
}

EtaVolume Truncated(EtaVolume v, int nt) {
  if (nt < v.nt) {
    v.nt = nt;
    v.t.resize(nt);
    v.eta.resize(size_t(nt) * v.ny * v.nx);
  }
  return v;
}

Analysis Analyse(const EtaVolume& v, double px, double py, const SpectrumOptions& o, const GridBox* box,
                 bool want3d) {
  Analysis a;
  a.series = ExtractPointSeries(v, px, py, o.neighbourhood);
  WHVS_CHECK(v.nt >= o.segment, v.source, ": ", v.nt, " frames are fewer than the Welch segment length ", o.segment,
             " (--segment; the record must hold at least one segment)");
  WelchOptions wo;
  wo.segment_length = o.segment;
  a.psd = WelchPsd(a.series.eta, v.fs(), wo);
  double var = 0, mean = 0;
  for (double e : a.series.eta) mean += e;
  mean /= a.series.eta.size();
  for (double e : a.series.eta) var += (e - mean) * (e - mean);
  WHVS_CHECK(var > 0, v.source, ": the eta series at (", px, ", ", py, ") m is constant (no waves)");
  a.params = ComputeWaveParameters(a.psd, v.fs(), o.tail);
  a.ci = SpectralConfidence(a.psd.dof, o.confidence);
  if (want3d) {
    Spectrum3dOptions so;
    if (box) so.box = *box;
    so.theta_bins = o.theta_bins;
    so.depth = o.depth;
    so.keep_kf_max_values = o.keep_kf_max_values;
    a.s3 = WavenumberFrequencySpectrum(v, so);
    a.has3d = true;
    a.peak = ComputeDirectionalStats(a.s3, o.peak_band_lo * a.params.fp, o.peak_band_hi * a.params.fp);
    a.all = ComputeDirectionalStats(a.s3, 0, 0.5 * v.fs());
  }
  return a;
}

nlohmann::json AnalysisJson(const EtaVolume& v, const Analysis& a, const SpectrumOptions& o) {
  nlohmann::json j;
  j["input"] = {{"file", v.source}, {"frames", v.nt}, {"fs_hz", v.fs()}, {"duration_s", v.nt * v.dt},
                {"grid", {{"nx", v.nx}, {"ny", v.ny}, {"dx_m", v.dx}, {"dy_m", v.dy},
                          {"x_m", {v.x.front(), v.x.back()}}, {"y_m", {v.y.front(), v.y.back()}}}}};
  j["point"] = {{"x_m", a.series.x}, {"y_m", a.series.y}, {"node_x_m", a.series.node_x},
                {"node_y_m", a.series.node_y}, {"neighbourhood_m", a.series.radius}, {"nodes", a.series.nodes},
                {"filled_samples", a.series.filled}};
  j["welch"] = {{"segment_length", o.segment}, {"segment_s", o.segment * v.dt}, {"df_hz", a.psd.df},
                {"segments", a.psd.segments}, {"overlap", 0.5}, {"window", "hann"}, {"detrend", "linear"},
                {"dof", a.psd.dof}, {"confidence_level", o.confidence}, {"ci_factor_lo", a.ci.lo},
                {"ci_factor_hi", a.ci.hi}};
  const WaveParameters& p = a.params;
  j["parameters"] = {{"hm0_m", p.hm0}, {"fp_hz", p.fp}, {"tp_s", p.tp}, {"fp_weighted_hz", Num(p.fp_weighted)}, {"tm01_s", p.tm01}, {"tm02_s", p.tm02},
                     {"tm_10_s", p.tm_10}, {"m0_m2", p.m0}, {"m1_m2_hz", p.m1}, {"m2_m2_hz2", p.m2},
                     {"series_std_m", std::sqrt(p.m0)},
                     {"tail", {{"equilibrium", TailJson(p.equilibrium, o.tail.equilibrium_lo, o.tail.equilibrium_hi)},
                               {"saturation", TailJson(p.saturation, o.tail.saturation_lo, o.tail.saturation_hi)},
                               {"fit", "least squares of log S on log f over the bins of the band"},
                               {"upper_clip_fraction_of_nyquist", o.tail.max_fraction_nyquist}}}};
  if (a.has3d) {
    const Spectrum3d& s = a.s3;
    j["spectrum_3d"] = {
        {"box", {{"ix", {s.box.ix0, s.box.ix1}}, {"iy", {s.box.iy0, s.box.iy1}},
                 {"x_m", {v.x[s.box.ix0], v.x[s.box.ix1 - 1]}}, {"y_m", {v.y[s.box.iy0], v.y[s.box.iy1 - 1]}},
                 {"nx", s.nx}, {"ny", s.ny}}},
        {"frames", s.nt}, {"df_hz", s.df}, {"dkx_rad_m", s.dkx}, {"dky_rad_m", s.dky},
        {"dtheta_deg", s.dtheta * kDeg}, {"mean_removed_m", s.mean}, {"variance_m2", s.variance},
        {"integral_m2", s.total}, {"shell_energy_fraction", ShellEnergyFraction(s)},
        {"gap_fraction", s.gap_fraction}, {"taper_energy", s.taper_energy}, {"depth_m", o.depth},
        {"method", "3D FFT of the mean-removed record, gaps set to 0, separable 3D Hann taper, "
                   "normalized so that the integral over kx, ky, f equals the variance of the data; "
                   "S(theta, f) = shell |k - k(f)| <= h(f) of the linear dispersion relation"},
        {"direction_convention", "cartesian going-to, degrees from +X counter-clockwise (a wave travelling "
                                 "towards +X has 0, towards +Y 90); nautical coming-from = (x_bearing + 180 - "
                                 "theta) mod 360, as efth's dir in spectrum.nc"},
        {"x_bearing_deg", o.x_bearing_deg},
        {"peak_band", DirJson(a.peak)},
        {"all_frequencies", DirJson(a.all)},
        {"peak_band_fp_multiples", {o.peak_band_lo, o.peak_band_hi}}};
  }
  return j;
}

void WriteCsv(const fs::path& path, const Analysis& a, const Analysis* ref) {
  WriteAtomically(path, [&](const fs::path& tmp) {
    std::ofstream f(tmp);
    f << "f_hz,S_m2_per_hz,ci_lo_m2_per_hz,ci_hi_m2_per_hz" << (ref ? ",S_reference_m2_per_hz" : "") << "\n";
    char buf[160];
    for (size_t k = 0; k < a.psd.f.size(); ++k) {
      std::snprintf(buf, sizeof(buf), "%.6g,%.6e,%.6e,%.6e", a.psd.f[k], a.psd.S[k], a.psd.S[k] * a.ci.lo,
                    a.psd.S[k] * a.ci.hi);
      f << buf;
      if (ref) {
        std::snprintf(buf, sizeof(buf), ",%.6e", ref->psd.S[k]);
        f << buf;
      }
      f << "\n";
    }
    WHVS_CHECK(f.good(), path.string(), ": write failed");
  });
}

// wavespectra's layout of S(theta, f): efth(freq, dir) in m2 Hz-1 deg-1, freq in Hz, dir the
// nautical direction the waves come from (degrees clockwise from North), given the compass
// bearing of +X: dir = bearing - theta + 180 (mod 360), theta going-to from +X counter-clockwise.
// Returns the dir values ascending and, for each, its theta bin.
std::vector<std::pair<double, size_t>> NauticalDirections(const std::vector<double>& theta_rad, double x_bearing_deg) {
  std::vector<std::pair<double, size_t>> dirs;
  for (size_t j = 0; j < theta_rad.size(); ++j) {
    double d = std::fmod(x_bearing_deg - theta_rad[j] * kDeg + 180.0, 360.0);
    if (d < 0) d += 360.0;
    if (d >= 360.0 - 1e-9) d = 0;
    dirs.emplace_back(d, j);
  }
  std::sort(dirs.begin(), dirs.end());
  return dirs;
}

void DefineWavespectraLayout(NetcdfWriter& w, size_t nf, size_t ndir, double x_bearing_deg) {
  w.AddDimension("freq", nf);
  w.AddDimension("dir", ndir);
  w.AddVariable("freq", NcType::kDouble, {"freq"});
  w.SetAttribute("freq", "units", "Hz");
  w.SetAttribute("freq", "standard_name", "sea_surface_wave_frequency");
  w.SetAttribute("freq", "long_name", "frequency of the 3D spectrum (= f3d)");
  w.AddVariable("dir", NcType::kDouble, {"dir"});
  w.SetAttribute("dir", "units", "degree");
  w.SetAttribute("dir", "standard_name", "sea_surface_wave_from_direction");
  w.SetAttribute("dir", "long_name", "direction the waves come from, clockwise from North (nautical), bin centre");
  w.SetAttribute("dir", "x_bearing_deg", std::to_string(x_bearing_deg));
  w.AddVariable("efth", NcType::kDouble, {"freq", "dir"});
  w.SetAttribute("efth", "units", "m2 s degree-1");  // = m2 Hz-1 degree-1, as wavespectra writes it
  w.SetAttribute("efth", "standard_name", "sea_surface_wave_directional_variance_spectral_density");
  w.SetAttribute("efth", "long_name", "S_theta_f in wavespectra's layout and direction convention");
}

void WriteWavespectraLayout(NetcdfWriter& w, const Spectrum3d& s, double x_bearing_deg) {
  const auto dirs = NauticalDirections(s.theta, x_bearing_deg);
  const size_t nf = s.f.size(), nd = dirs.size();
  std::vector<double> dir(nd), efth(nf * nd);
  for (size_t q = 0; q < nd; ++q) {
    dir[q] = dirs[q].first;
    for (size_t k = 0; k < nf; ++k) efth[k * nd + q] = s.S_theta_f[dirs[q].second * nf + k] / kDeg;
  }
  w.Write("freq", s.f);
  w.Write("dir", dir);
  w.Write("efth", efth);
}

void WriteNetcdf(const fs::path& path, const EtaVolume& v, const Analysis& a, const Analysis* ref,
                 const nlohmann::json& summary, double x_bearing_deg) {
  NetcdfWriter w(path);
  const size_t nf = a.psd.f.size();
  w.AddDimension("f", nf);
  w.AddVariable("f", NcType::kDouble, {"f"});
  w.SetAttribute("f", "units", "Hz");
  w.SetAttribute("f", "long_name", "frequency of the Welch point spectrum");
  auto psd_var = [&](const std::string& name, const std::string& long_name) {
    w.AddVariable(name, NcType::kDouble, {"f"});
    w.SetAttribute(name, "units", "m2 Hz-1");
    w.SetAttribute(name, "long_name", long_name);
  };
  psd_var("psd", "one-sided Welch PSD of eta at the point (Hann, 50% overlap, linear detrend)");
  psd_var("psd_ci_lo", "lower confidence limit of psd");
  psd_var("psd_ci_hi", "upper confidence limit of psd");
  if (ref) psd_var("psd_reference", "psd of the reference record at the same point");
  const bool d3 = a.has3d;
  const bool d3ref = d3 && ref && ref->has3d;
  const bool kept = d3 && !a.s3.S_kf.empty();
  if (d3) {
    const Spectrum3d& s = a.s3;
    w.AddDimension("f3d", s.f.size());
    w.AddDimension("theta", s.theta.size());
    w.AddVariable("f3d", NcType::kDouble, {"f3d"});
    w.SetAttribute("f3d", "units", "Hz");
    w.SetAttribute("f3d", "long_name", "frequency of the 3D spectrum");
    w.AddVariable("theta", NcType::kDouble, {"theta"});
    w.SetAttribute("theta", "units", "degree");
    w.SetAttribute("theta", "long_name", "direction the waves travel to, from +X counter-clockwise (bin centre)");
    for (const char* name : {"S_theta_f", "S_theta_f_reference", "S_theta_f_residual"}) {
      if (std::string(name) != "S_theta_f" && !d3ref) continue;
      w.AddVariable(name, NcType::kDouble, {"theta", "f3d"});
      w.SetAttribute(name, "units", "m2 Hz-1 degree-1");
    }
    w.SetAttribute("S_theta_f", "long_name", "directional frequency spectrum on the linear dispersion shell");
    if (d3ref) {
      w.SetAttribute("S_theta_f_reference", "long_name", "S_theta_f of the reference over the same box");
      w.SetAttribute("S_theta_f_residual", "long_name", "S_theta_f - S_theta_f_reference");
    }
    for (const char* name : {"S_f_3d", "S_f_shell"}) {
      w.AddVariable(name, NcType::kDouble, {"f3d"});
      w.SetAttribute(name, "units", "m2 Hz-1");
    }
    w.SetAttribute("S_f_3d", "long_name", "3D spectrum integrated over all wavenumbers");
    w.SetAttribute("S_f_shell", "long_name", "3D spectrum integrated over the dispersion shell");
    DefineWavespectraLayout(w, s.f.size(), s.theta.size(), x_bearing_deg);
    if (kept) {
      w.AddDimension("ky", s.ky.size());
      w.AddDimension("kx", s.kx.size());
      w.AddVariable("kx", NcType::kDouble, {"kx"});
      w.AddVariable("ky", NcType::kDouble, {"ky"});
      w.SetAttribute("kx", "units", "rad m-1");
      w.SetAttribute("ky", "units", "rad m-1");
      w.SetAttribute("kx", "long_name", "wavenumber along X (propagation direction; f >= 0)");
      w.SetAttribute("ky", "long_name", "wavenumber along Y (propagation direction; f >= 0)");
      w.AddVariable("S_kf", NcType::kFloat, {"f3d", "ky", "kx"}, 4);
      w.SetAttribute("S_kf", "units", "m2 (rad m-1)-2 Hz-1");
      w.SetAttribute("S_kf", "long_name", "wavenumber-frequency spectrum (one-sided in f)");
    }
  }
  w.SetAttribute("", "Conventions", "CF-1.8");
  w.SetAttribute("", "source", std::string("whvs ") + WHVS_VERSION + " spectrum");
  w.SetAttribute("", "input", v.source);
  w.SetAttribute("", "summary", summary.dump());
  w.EndDefine();
  w.Write("f", a.psd.f);
  w.Write("psd", a.psd.S);
  std::vector<double> lo(nf), hi(nf);
  for (size_t k = 0; k < nf; ++k) lo[k] = a.psd.S[k] * a.ci.lo, hi[k] = a.psd.S[k] * a.ci.hi;
  w.Write("psd_ci_lo", lo);
  w.Write("psd_ci_hi", hi);
  if (ref) w.Write("psd_reference", ref->psd.S);
  if (d3) {
    const Spectrum3d& s = a.s3;
    w.Write("f3d", s.f);
    std::vector<double> th(s.theta.size());
    for (size_t j = 0; j < th.size(); ++j) th[j] = s.theta[j] * kDeg;
    w.Write("theta", th);
    auto per_deg = [](std::vector<double> x) {
      for (double& e : x) e /= kDeg;  // m2/(Hz rad) -> m2/(Hz degree)
      return x;
    };
    w.Write("S_theta_f", per_deg(s.S_theta_f));
    if (d3ref) {
      std::vector<double> res(s.S_theta_f.size());
      for (size_t i = 0; i < res.size(); ++i) res[i] = s.S_theta_f[i] - ref->s3.S_theta_f[i];
      w.Write("S_theta_f_reference", per_deg(ref->s3.S_theta_f));
      w.Write("S_theta_f_residual", per_deg(res));
    }
    w.Write("S_f_3d", s.S_f);
    w.Write("S_f_shell", s.S_f_shell);
    WriteWavespectraLayout(w, s, x_bearing_deg);
    if (kept) {
      w.Write("kx", s.kx);
      w.Write("ky", s.ky);
      w.Write("S_kf", s.S_kf);
    }
  }
  w.Close();
}

void WriteFigures(const fs::path& dir, const EtaVolume& v, const Analysis& a, const Analysis* ref, double level) {
  const cv::Scalar blue(180, 90, 20), red(40, 40, 200), grey(130, 130, 130), black(30, 30, 30);
  // ---- PSD, log-log, with CI, reference and f^-4 / f^-5 guides ----
  {
    PlotSeries s;
    for (size_t k = 1; k < a.psd.f.size(); ++k) {
      s.x.push_back(a.psd.f[k]);
      s.y.push_back(a.psd.S[k]);
      s.band_lo.push_back(a.psd.S[k] * a.ci.lo);
      s.band_hi.push_back(a.psd.S[k] * a.ci.hi);
    }
    s.color = blue;
    char label[96];
    std::snprintf(label, sizeof(label), "S(f), Hm0 %.3f m, fp %.3f Hz (%.0f%% CI)", a.params.hm0, a.params.fp,
                  100 * level);
    s.label = label;
    std::vector<PlotSeries> series = {s};
    if (ref) {
      PlotSeries r;
      for (size_t k = 1; k < ref->psd.f.size(); ++k) r.x.push_back(ref->psd.f[k]), r.y.push_back(ref->psd.S[k]);
      r.color = red;
      r.dashed = true;
      std::snprintf(label, sizeof(label), "reference, Hm0 %.3f m, fp %.3f Hz", ref->params.hm0, ref->params.fp);
      r.label = label;
      series.push_back(r);
    }
    // Guides through the spectrum at 2 fp (x 3, above the curve), over [1.2 fp, fs/2].
    const double f_a = 2 * a.params.fp;
    double s_a = NAN;
    for (size_t k = 1; k < a.psd.f.size(); ++k)
      if (a.psd.f[k] >= f_a) {
        s_a = a.psd.S[k];
        break;
      }
    double smax = 0;
    for (double x : s.y) smax = std::max(smax, x);
    for (int p : {4, 5}) {
      if (!std::isfinite(s_a)) break;
      PlotSeries g;
      for (double f = 1.2 * a.params.fp; f <= 0.5 * v.fs() * 1.0001; f *= 1.05)
        g.x.push_back(f), g.y.push_back(3 * s_a * std::pow(f / f_a, -p));
      g.color = p == 4 ? grey : black;
      g.dashed = true;
      g.width = 1.5;
      g.label = p == 4 ? "f^-4" : "f^-5";
      series.push_back(g);
    }
    PlotOptions o;
    o.title = "Point spectrum at (" + Fmt(a.series.x) + ", " + Fmt(a.series.y) + ") m";
    o.x.label = "f (Hz)";
    o.y.label = "S (m^2/Hz)";
    o.x.log = o.y.log = true;
    o.x.min = a.psd.df;
    o.x.max = 0.5 * v.fs();
    o.y.max = std::pow(10, std::ceil(std::log10(3 * smax)));
    o.y.min = o.y.max * 1e-7;
    o.legend_corner = 2;  // bottom-left: clear of the peak and the tail
    WriteImage(dir / "psd.png", RenderLinePlot(o, series));
  }
  // ---- time series overlay (the first 2 minutes) ----
  {
    const int n = std::min(v.nt, int(std::lround(120 * v.fs())) + 1);
    PlotSeries s, r;
    for (int i = 0; i < n; ++i) s.x.push_back(v.t[i]), s.y.push_back(a.series.eta[i]);
    s.color = blue;
    s.width = 1.5;
    s.label = "eta";
    std::vector<PlotSeries> series = {s};
    if (ref) {
      for (int i = 0; i < n; ++i) r.x.push_back(v.t[i]), r.y.push_back(ref->series.eta[i]);
      r.color = red;
      r.width = 1.2;
      r.label = "reference";
      series.insert(series.begin(), r);
    }
    PlotOptions o;
    o.width = 1200, o.height = 420;
    o.title = "eta at (" + Fmt(a.series.x) + ", " + Fmt(a.series.y) + ") m" +
              (n < v.nt ? ", first 120 s" : "");
    o.x.label = "t (s)";
    o.y.label = "eta (m)";
    WriteImage(dir / "series.png", RenderLinePlot(o, series));
  }
  // ---- S(theta, f), polar, f radial up to 3 fp ----
  if (a.has3d) {
    const Spectrum3d& s = a.s3;
    const double r_max = std::min(3 * a.params.fp, 0.5 * v.fs());
    const int nf = int(s.f.size());
    int nr = 1;
    while (nr < nf && s.f[nr] <= r_max) ++nr;
    nr = std::max(nr, 2);
    std::vector<double> r(s.f.begin(), s.f.begin() + nr);
    auto cut = [&](const std::vector<double>& full) {
      std::vector<double> out(s.theta.size() * nr);
      for (size_t j = 0; j < s.theta.size(); ++j)
        for (int i = 0; i < nr; ++i) out[j * nr + i] = full[j * nf + i] / kDeg;
      return out;
    };
    PolarHeatmapOptions o;
    o.radius_label = "f (Hz)";
    o.colorbar_label = "S (m^2 Hz^-1 deg^-1)";
    o.r_max = r[nr - 1] + 0.5 * s.df;
    const std::vector<double> main = cut(s.S_theta_f);
    o.title = "S(theta, f)";
    if (ref && ref->has3d) {
      const std::vector<double> rv = cut(ref->s3.S_theta_f);
      double vmax = 0;
      for (double x : main) vmax = std::max(vmax, x);
      for (double x : rv) vmax = std::max(vmax, x);
      o.vmin = 0, o.vmax = vmax;  // the same scale for both
      WriteImage(dir / "directional.png", RenderPolarHeatmap(o, s.theta, r, main));
      o.title = "S(theta, f) of the reference";
      WriteImage(dir / "directional_reference.png", RenderPolarHeatmap(o, s.theta, r, rv));
      std::vector<double> res(main.size());
      for (size_t i = 0; i < res.size(); ++i) res[i] = main[i] - rv[i];
      PolarHeatmapOptions d = o;
      d.title = "S(theta, f) - reference";
      d.colormap = Colormap::kDiverging;
      d.vmin = d.vmax = NAN;
      WriteImage(dir / "directional_residual.png", RenderPolarHeatmap(d, s.theta, r, res));
    } else {
      WriteImage(dir / "directional.png", RenderPolarHeatmap(o, s.theta, r, main));
    }
  }
}

}  // namespace

void SpectrumOptions::Check() const {
  WHVS_CHECK(!eta.empty(), "spectrum: no input eta NetCDF given");
  WHVS_CHECK(fs::is_regular_file(eta), eta.string(), ": file not found");
  WHVS_CHECK(!out.empty(), "--out: required");
  CheckOutputFolder(out, {eta, reference}, overwrite);
  WHVS_CHECK(reference.empty() || fs::is_regular_file(reference), reference.string(),
             ": reference file not found (--reference)");
  WHVS_CHECK(segment >= 16 && segment % 2 == 0, "--segment: must be an even number of samples >= 16, got ", segment);
  WHVS_CHECK(std::isfinite(neighbourhood) && neighbourhood >= 0, "--neighbourhood: must be >= 0 m, got ", neighbourhood);
  WHVS_CHECK(confidence > 0 && confidence < 1, "confidence: must be in (0, 1), got ", confidence);
  WHVS_CHECK(peak_band_lo > 0 && peak_band_hi > peak_band_lo, "peak band: need 0 < lo < hi (multiples of fp)");
  WHVS_CHECK(!has_point || (std::isfinite(point_x) && std::isfinite(point_y)), "--point: must be finite (m)");
  WHVS_CHECK(std::isfinite(x_bearing_deg) && x_bearing_deg >= -360 && x_bearing_deg <= 360,
             "--x-bearing: expected degrees in [-360, 360], got ", x_bearing_deg);
  tail.Check();
}

nlohmann::json RunSpectrum(const SpectrumOptions& o) {
  o.Check();
  EtaVolume v = ReadEtaVolume(o.eta);
  EtaVolume rv;
  const bool has_ref = !o.reference.empty();
  nlohmann::json notes = nlohmann::json::array();
  if (has_ref) {
    rv = ReadEtaVolume(o.reference);
    WHVS_CHECK(std::abs(rv.dt - v.dt) <= 1e-6 * v.dt, o.reference.string(), ": sampling interval ", rv.dt,
               " s differs from ", v.dt, " s of ", o.eta.string());
    WHVS_CHECK(std::abs(rv.t[0] - v.t[0]) <= 0.01 * v.dt, o.reference.string(), ": starts at t = ", rv.t[0],
               " s, ", o.eta.string(), " at ", v.t[0], " s (records must be simultaneous)");
    const int nt = std::min(v.nt, rv.nt);
    if (nt < v.nt || nt < rv.nt)
      notes.push_back("records cut to their common " + std::to_string(nt) + " frames");
    v = Truncated(std::move(v), nt);
    rv = Truncated(std::move(rv), nt);
  }
  double px, py;
  GridCentre(v, &px, &py);
  if (o.has_point) px = o.point_x, py = o.point_y;

  const Analysis a = Analyse(v, px, py, o, nullptr, o.spectrum_3d);
  nlohmann::json result = AnalysisJson(v, a, o);
  result["notes"] = notes;
  Analysis ra;
  if (has_ref) {
    // The reference over the same 3D box (in X, Y), if its grid has the same spacing and holds it.
    GridBox box;
    bool box_ok = false;
    if (a.has3d && std::abs(rv.dx - v.dx) < 1e-6 * v.dx && std::abs(rv.dy - v.dy) < 1e-6 * v.dy) {
      box.ix0 = int(std::lround((v.x[a.s3.box.ix0] - rv.x[0]) / rv.dx));
      box.iy0 = int(std::lround((v.y[a.s3.box.iy0] - rv.y[0]) / rv.dy));
      box.ix1 = box.ix0 + a.s3.box.nx();
      box.iy1 = box.iy0 + a.s3.box.ny();
      box_ok = box.ix0 >= 0 && box.iy0 >= 0 && box.ix1 <= rv.nx && box.iy1 <= rv.ny;
    }
    if (a.has3d && !box_ok)
      result["notes"].push_back("reference grid does not hold the 3D box with the same spacing: no S(theta, f) comparison");
    ra = Analyse(rv, px, py, o, &box, a.has3d && box_ok);
    nlohmann::json rj = AnalysisJson(rv, ra, o);
    nlohmann::json c;
    std::vector<double> s, sr;
    for (size_t k = 1; k < a.psd.S.size(); ++k) s.push_back(a.psd.S[k]), sr.push_back(ra.psd.S[k]);
    const Agreement ps = Compare(s, sr);
    c["psd"] = {{"r2", Num(ps.r2)}, {"rmse_m2_per_hz", Num(ps.rmse)}, {"nrmse", Num(ps.nrmse)}, {"bins", ps.n},
                {"band_hz", {a.psd.f[1], a.psd.f.back()}},
                {"definition", "over the PSD bins 0 < f <= fs/2; R^2 = 1 - SS_res/SS_tot about the reference mean, "
                               "NRMSE = RMSE / (max - min of the reference)"}};
    const Agreement ts = Compare(a.series.eta, ra.series.eta);
    c["series"] = {{"r2", Num(ts.r2)}, {"rmse_m", Num(ts.rmse)}, {"nrmse", Num(ts.nrmse)}, {"samples", ts.n}};
    c["hm0_m"] = {a.params.hm0, ra.params.hm0};
    c["hs_error_pct"] = 100 * (a.params.hm0 - ra.params.hm0) / ra.params.hm0;
    c["fp_hz"] = {a.params.fp, ra.params.fp};
    c["fp_error_hz"] = a.params.fp - ra.params.fp;
    c["fp_error_pct"] = 100 * (a.params.fp - ra.params.fp) / ra.params.fp;
    c["tail_exponent_equilibrium"] = {Num(a.params.equilibrium.exponent), Num(ra.params.equilibrium.exponent)};
    c["tail_exponent_saturation"] = {Num(a.params.saturation.exponent), Num(ra.params.saturation.exponent)};
    if (a.has3d && ra.has3d) {
      double max_abs = 0, ref_peak = 0, th_at = 0, f_at = 0, ss = 0;
      const size_t nf = a.s3.f.size();
      for (size_t i = 0; i < a.s3.S_theta_f.size(); ++i) {
        const double d = a.s3.S_theta_f[i] - ra.s3.S_theta_f[i];
        ss += d * d;
        ref_peak = std::max(ref_peak, ra.s3.S_theta_f[i]);
        if (std::abs(d) > max_abs) max_abs = std::abs(d), th_at = a.s3.theta[i / nf], f_at = a.s3.f[i % nf];
      }
      c["directional"] = {
          {"residual_max_abs_m2_per_hz_rad", max_abs},
          {"residual_max_abs_m2_per_hz_deg", max_abs / kDeg},
          {"residual_max_at", {{"theta_deg", th_at * kDeg}, {"f_hz", f_at}}},
          {"residual_rms_m2_per_hz_rad", std::sqrt(ss / a.s3.S_theta_f.size())},
          {"reference_peak_m2_per_hz_rad", ref_peak},
          {"mean_direction_error_deg",
           Num(std::remainder(a.peak.mean_direction - ra.peak.mean_direction, 2 * kPi) * kDeg)},
          {"spread_error_deg", Num((a.peak.spread - ra.peak.spread) * kDeg)}};
    }
    result["reference"] = rj;
    result["comparison"] = c;
  }
  result["settings"] = OptionsJson(SpectrumOptionTable(), o);

  WriteFolderAtomically(o.out, "spectrum", [&](const fs::path& partial) {
    WriteJson(partial / "spectrum.json", result);
    WriteCsv(partial / "psd.csv", a, has_ref ? &ra : nullptr);
    WriteNetcdf(partial / "spectrum.nc", v, a, has_ref ? &ra : nullptr, result, o.x_bearing_deg);
    if (o.figures) WriteFigures(partial, v, a, has_ref ? &ra : nullptr, o.confidence);
  });
  return result;
}

std::string FormatSpectrum(const nlohmann::json& r) {
  std::ostringstream os;
  char buf[256];
  auto d = [](const nlohmann::json& j) { return j.is_number() ? j.get<double>() : NAN; };
  const auto& p = r["parameters"];
  std::snprintf(buf, sizeof(buf), "point (%.2f, %.2f) m, %d frames at %.3g Hz, Welch %d samples (%d segments, dof %.1f)\n",
                d(r["point"]["x_m"]), d(r["point"]["y_m"]), int(r["input"]["frames"]), d(r["input"]["fs_hz"]),
                int(r["welch"]["segment_length"]), int(r["welch"]["segments"]), d(r["welch"]["dof"]));
  os << buf;
  std::snprintf(buf, sizeof(buf), "Hm0 %.4f m   Tp %.3f s   fp %.4f Hz   Tm01 %.3f s   Tm02 %.3f s\n", d(p["hm0_m"]),
                d(p["tp_s"]), d(p["fp_hz"]), d(p["tm01_s"]), d(p["tm02_s"]));
  os << buf;
  for (const char* band : {"equilibrium", "saturation"}) {
    const auto& t = p["tail"][band];
    std::snprintf(buf, sizeof(buf), "tail %-11s [%.3f, %.3f] Hz: exponent %.2f (%s)\n", band, d(t["band_hz"][0]),
                  d(t["band_hz"][1]), d(t["exponent"]), t["status"].get<std::string>().c_str());
    os << buf;
  }
  if (r.contains("spectrum_3d")) {
    const auto& s = r["spectrum_3d"];
    const auto& pb = s["peak_band"];
    std::snprintf(buf, sizeof(buf),
                  "3D spectrum %dx%dx%d: integral %.4g m^2 (variance %.4g m^2); peak band [%.3f, %.3f] Hz: "
                  "mean direction %.1f deg, peak %.1f deg, spread %.1f deg (going to, from +X ccw)\n",
                  int(s["box"]["nx"]), int(s["box"]["ny"]), int(s["frames"]), d(s["integral_m2"]), d(s["variance_m2"]),
                  d(pb["band_hz"][0]), d(pb["band_hz"][1]), d(pb["mean_direction_deg"]), d(pb["peak_direction_deg"]),
                  d(pb["spread_deg"]));
    os << buf;
  }
  if (r.contains("comparison")) {
    const auto& c = r["comparison"];
    std::snprintf(buf, sizeof(buf),
                  "vs reference: PSD R2 %.3f RMSE %.3g m^2/Hz NRMSE %.3f; Hs %.4f vs %.4f m (%+.2f%%); "
                  "fp %.4f vs %.4f Hz (%+.4f Hz, %+.2f%%)\n",
                  d(c["psd"]["r2"]), d(c["psd"]["rmse_m2_per_hz"]), d(c["psd"]["nrmse"]), d(c["hm0_m"][0]),
                  d(c["hm0_m"][1]), d(c["hs_error_pct"]), d(c["fp_hz"][0]), d(c["fp_hz"][1]), d(c["fp_error_hz"]),
                  d(c["fp_error_pct"]));
    os << buf;
    std::snprintf(buf, sizeof(buf),
                  "  tail exponents: equilibrium %.2f vs %.2f, saturation %.2f vs %.2f; series R2 %.3f RMSE %.4f m\n",
                  d(c["tail_exponent_equilibrium"][0]), d(c["tail_exponent_equilibrium"][1]),
                  d(c["tail_exponent_saturation"][0]), d(c["tail_exponent_saturation"][1]), d(c["series"]["r2"]),
                  d(c["series"]["rmse_m"]));
    os << buf;
    if (c.contains("directional")) {
      std::snprintf(buf, sizeof(buf), "  S(theta,f) residual max %.3g m^2/(Hz rad) at %.0f deg, %.3f Hz (reference peak %.3g)\n",
                    d(c["directional"]["residual_max_abs_m2_per_hz_rad"]), d(c["directional"]["residual_max_at"]["theta_deg"]),
                    d(c["directional"]["residual_max_at"]["f_hz"]), d(c["directional"]["reference_peak_m2_per_hz_rad"]));
      os << buf;
    }
  }
  return os.str();
}

}  // namespace whvs
