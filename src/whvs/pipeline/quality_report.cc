// The quality report of a reconstruction without ground truth (see quality_report.h).
#include "whvs/pipeline/quality_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "whvs/core/error.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/waves/eta_volume.h"
#include "whvs/waves/spectrum3d.h"

namespace whvs {
namespace fs = std::filesystem;

void QualityReportOptions::Check() const {
  WHVS_CHECK(!run.empty(), "run: give a reconstruction folder");
  WHVS_CHECK(fs::is_directory(run), run.string(), ": reconstruction folder not found");
  WHVS_CHECK(footprint_fraction > 0 && footprint_fraction <= 1, "footprint_fraction: must be in (0, 1], got ",
             footprint_fraction);
  WHVS_CHECK(stability_low > 0 && stability_low < 1 && stability_high > 1 && std::isfinite(stability_high),
             "stability range: must hold 1 (0 < low < 1 < high), got [", stability_low, ", ", stability_high, "]");
  WHVS_CHECK(min_dispersion_seconds > 0 && std::isfinite(min_dispersion_seconds),
             "min_dispersion_seconds: must be > 0 s, got ", min_dispersion_seconds);
  WHVS_CHECK(min_dispersion_frames >= 16, "min_dispersion_frames: must be >= 16 (the 3D spectrum's minimum), got ",
             min_dispersion_frames);
  WHVS_CHECK(std::isfinite(depth), "--depth: must be finite (m; <= 0 = deep water), got ", depth);
}

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kMinCells = 16;  // fewer cells with data give no per-frame statistic

nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

// Median of the finite values (NaN when there are none).
double Median(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  if (v.empty()) return NAN;
  const size_t h = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + h, v.end());
  if (v.size() % 2) return v[h];
  return 0.5 * (v[h] + *std::max_element(v.begin(), v.begin() + h));
}

std::vector<double> Field(const nlohmann::json& frames, const char* key) {
  std::vector<double> v;
  for (const auto& f : frames) v.push_back(f[key].is_number() ? f[key].get<double>() : NAN);
  return v;
}

std::string Fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

// The (y, x) variables of eta.nc must be (time, y, x) like eta.
void CheckCube(const NetcdfReader& r, const char* var, size_t nt, size_t ny, size_t nx) {
  const std::vector<size_t> shape = r.Shape(var);
  WHVS_CHECK(r.Dimensions(var) == std::vector<std::string>({"time", "y", "x"}) && shape.size() == 3 &&
                 shape[0] == nt && shape[1] == ny && shape[2] == nx,
             r.path().string(), ": variable '", var, "' must be (time, y, x) = (", nt, ", ", ny, ", ", nx, ")");
}

// summary.json's frames[i][key] per frame of eta.nc (matched by "index", else by position);
// null where a frame has none.
std::vector<nlohmann::json> ReadFrameObjects(const nlohmann::json& s, const fs::path& file, int nt,
                                             const std::string& key) {
  WHVS_CHECK(s.is_object() && s.contains("frames") && s["frames"].is_array(), file.string(),
             ": expected an object with a \"frames\" list");
  std::vector<nlohmann::json> out(nt, nullptr);
  const nlohmann::json& frames = s["frames"];
  for (size_t k = 0; k < frames.size(); ++k) {
    const nlohmann::json& f = frames[k];
    WHVS_CHECK(f.is_object(), file.string(), ": frames[", k, "] is not an object");
    long i = long(k);
    if (f.contains("index")) {
      WHVS_CHECK(f["index"].is_number_integer(), file.string(), ": frames[", k, "].index is not an integer");
      i = f["index"].get<long>();
    }
    if (i < 0 || i >= nt || !f.contains(key) || f[key].is_null()) continue;
    WHVS_CHECK(f[key].is_object(), file.string(), ": frames[", k, "].", key, " is not an object");
    out[i] = f[key];
  }
  return out;
}

// The frames' cells: per frame the count with data; the footprint (cells with data in at
// least `fraction` of the reconstructed frames).
std::vector<uint8_t> Footprint(const QualityInput& in, const std::vector<bool>& ok, double fraction) {
  const size_t n = size_t(in.ny) * in.nx;
  std::vector<int> count(n, 0);
  int frames = 0;
  for (int it = 0; it < in.nt; ++it) {
    if (!ok[it]) continue;
    ++frames;
    const float* e = in.eta.data() + it * n;
    for (size_t c = 0; c < n; ++c) count[c] += std::isfinite(e[c]);
  }
  std::vector<uint8_t> fp(n, 0);
  for (size_t c = 0; c < n; ++c) fp[c] = frames > 0 && count[c] >= fraction * frames;
  return fp;
}

// Coverage, std(eta) and the median eta_std of frame `it`.
nlohmann::json FrameBasics(const QualityInput& in, int it, const std::vector<uint8_t>& footprint, long fp_cells) {
  const size_t n = size_t(in.ny) * in.nx;
  const float* e = in.eta.data() + it * n;
  long cells = 0, inside = 0;
  double sum = 0, sum2 = 0;
  std::vector<double> sd;
  for (size_t c = 0; c < n; ++c) {
    if (!std::isfinite(e[c])) continue;
    ++cells, inside += footprint[c];
    sum += e[c], sum2 += double(e[c]) * e[c];
    if (!in.eta_std.empty()) sd.push_back(in.eta_std[it * n + c]);
  }
  const double mean = cells ? sum / cells : NAN;
  const double std = cells >= kMinCells ? std::sqrt(std::max(0.0, sum2 / cells - mean * mean)) : NAN;
  return {{"valid_cells", cells},
          {"footprint_coverage", Num(fp_cells > 0 ? double(inside) / fp_cells : NAN)},
          {"std_m", Num(std)},
          {"uncertainty_median_m", Num(in.eta_std.empty() ? NAN : Median(sd))}};
}

// True when frames it - lag, it, it + lag exist, are reconstructed and equally spaced.
bool Centred(const QualityInput& in, const std::vector<bool>& ok, int it, int lag) {
  if (it - lag < 0 || it + lag >= in.nt || !ok[it - lag] || !ok[it] || !ok[it + lag]) return false;
  const double a = in.t[it] - in.t[it - lag], b = in.t[it + lag] - in.t[it];
  return a > 0 && b > 0 && std::abs(a - b) <= 1e-3 * (a + b);
}

// Temporal residuals of frame `it`: rms(r) over the cells with data in it and its neighbours,
// the temporal noise rms(r) sqrt(2/3), and the wave-corrected noise from the lag-1 and lag-2
// residuals over the cells with data in all five frames.
nlohmann::json TemporalResidual(const QualityInput& in, const std::vector<bool>& ok, int it) {
  nlohmann::json j = {{"temporal_cells", 0}, {"temporal_residual_rms_m", nullptr}, {"temporal_noise_m", nullptr},
                      {"temporal_noise_wave_corrected_m", nullptr}};
  if (!Centred(in, ok, it, 1)) return j;
  const size_t n = size_t(in.ny) * in.nx;
  auto at = [&](int f, size_t c) { return double(in.eta[f * n + c]); };
  const bool five = Centred(in, ok, it, 2) && Centred(in, ok, it - 1, 1) && Centred(in, ok, it + 1, 1);
  long n3 = 0, n5 = 0;
  double s3 = 0, s51 = 0, s52 = 0;
  for (size_t c = 0; c < n; ++c) {
    const double r = at(it, c) - 0.5 * (at(it - 1, c) + at(it + 1, c));
    if (!std::isfinite(r)) continue;
    ++n3, s3 += r * r;
    if (!five) continue;
    const double r2 = at(it, c) - 0.5 * (at(it - 2, c) + at(it + 2, c));
    if (!std::isfinite(r2)) continue;
    ++n5, s51 += r * r, s52 += r2 * r2;
  }
  j["temporal_cells"] = n3;
  if (n3 >= kMinCells) {
    const double rms = std::sqrt(s3 / n3);
    j["temporal_residual_rms_m"] = rms;
    j["temporal_noise_m"] = rms * std::sqrt(2.0 / 3.0);
  }
  if (n5 >= kMinCells) j["temporal_noise_wave_corrected_m"] = std::sqrt(std::max(0.0, (16 * s51 - s52) / n5 / 22.5));
  return j;
}

// Why the dispersion share cannot be computed for this record ("" when it can).
std::string DispersionObstacle(const QualityInput& in, const QualityReportOptions& o, double dt) {
  const double record = in.nt * dt;
  if (record < o.min_dispersion_seconds || in.nt < o.min_dispersion_frames) {
    std::ostringstream os;
    os << "record " << Fixed(record, 1) << " s (" << in.nt << " frames) < " << Fixed(o.min_dispersion_seconds, 0)
       << " s and " << o.min_dispersion_frames << " frames";
    return os.str();
  }
  if (in.length_unit != "m")
    return "lengths in baseline units (eta in '" + in.length_unit + "'): the dispersion shell needs metres "
           "(reconstruct with --baseline)";
  for (int it = 1; it < in.nt; ++it)
    if (std::abs(in.t[it] - in.t[it - 1] - dt) > 1e-3 * dt)
      return "frames not evenly spaced in time (step " + std::to_string(in.t[it] - in.t[it - 1]) + " s at frame " +
             std::to_string(it) + ", mean " + std::to_string(dt) + " s)";
  for (const auto* axis : {&in.x, &in.y}) {
    const double d = (axis->back() - axis->front()) / double(axis->size() - 1);
    for (size_t i = 1; i < axis->size(); ++i)
      if (std::abs((*axis)[i] - (*axis)[i - 1] - d) > 1e-3 * d) return "grid not evenly spaced";
  }
  return "";
}

// The share of the (k, f) spectrum's energy on the linear dispersion shell, or why not.
nlohmann::json Dispersion(const QualityInput& in, const QualityReportOptions& o, double dt) {
  nlohmann::json j = {{"computed", false},
                      {"needs", "a record of at least " + Fixed(o.min_dispersion_seconds, 0) + " s and " +
                                    std::to_string(o.min_dispersion_frames) + " evenly spaced frames, in metres"}};
  const std::string obstacle = DispersionObstacle(in, o, dt);
  if (!obstacle.empty()) {
    j["reason"] = obstacle;
    return j;
  }
  EtaVolume v;
  v.source = in.source, v.nt = in.nt, v.ny = in.ny, v.nx = in.nx;
  v.t = in.t, v.x = in.x, v.y = in.y, v.eta = in.eta;
  v.dt = dt;
  v.dx = (in.x.back() - in.x.front()) / (in.nx - 1);
  v.dy = (in.y.back() - in.y.front()) / (in.ny - 1);
  Spectrum3dOptions so;
  so.depth = o.depth;
  Spectrum3d s;
  try {
    s = WavenumberFrequencySpectrum(v, so);
  } catch (const Error& e) {
    j["reason"] = e.what();
    return j;
  }
  size_t peak = 1;
  for (size_t k = 1; k < s.S_f_shell.size(); ++k)
    if (s.S_f_shell[k] > s.S_f_shell[peak]) peak = k;
  const double fp = peak < s.f.size() && s.S_f_shell[peak] > 0 ? s.f[peak] : NAN;
  j["computed"] = true;
  j.erase("needs");
  j["shell_energy_fraction"] = Num(ShellEnergyFraction(s));  // as `whvs spectrum` reports it
  j["fp_shell_hz"] = Num(fp);
  j["omega_p_dt"] = Num(2 * kPi * fp * dt);
  j["box"] = {{"x_m", {in.x[s.box.ix0], in.x[s.box.ix1 - 1]}}, {"y_m", {in.y[s.box.iy0], in.y[s.box.iy1 - 1]}},
              {"nx", s.nx}, {"ny", s.ny}};
  j["gap_fraction"] = s.gap_fraction;
  j["depth_m"] = o.depth;
  return j;
}

// Median of each numeric field of the frames' objects (null when none has one).
nlohmann::json FieldMedians(const std::vector<nlohmann::json>& photometric) {
  std::map<std::string, std::vector<double>> values;
  for (const auto& p : photometric)
    if (p.is_object())
      for (auto it = p.begin(); it != p.end(); ++it)
        if (it.value().is_number()) values[it.key()].push_back(it.value().get<double>());
  if (values.empty()) return nullptr;
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [key, v] : values) j[key] = Num(Median(v));
  j["frames"] = std::count_if(photometric.begin(), photometric.end(), [](const auto& p) { return p.is_object(); });
  return j;
}

// The record's medians over the per-frame values.
nlohmann::json RecordSummary(const QualityInput& in, const nlohmann::json& frames, long fp_cells,
                             const std::vector<double>& std_ratio, const QualityReportOptions& o) {
  nlohmann::json flagged = nlohmann::json::array();
  for (int it = 0; it < in.nt; ++it)
    if (std::isfinite(std_ratio[it]) && (std_ratio[it] < o.stability_low || std_ratio[it] > o.stability_high))
      flagged.push_back(it);
  std::vector<double> steps;
  for (int it = 1; it < in.nt; ++it) steps.push_back(in.t[it] - in.t[it - 1]);
  const double noise = Median(Field(frames, "temporal_noise_m"));
  const double uncertainty = Median(Field(frames, "uncertainty_median_m"));
  long reconstructed = 0;
  for (const auto& f : frames) reconstructed += f["status"].get<int>() == 1;
  return {{"frames", in.nt},
          {"frames_reconstructed", reconstructed},
          {"record_s", in.nt > 1 ? in.nt * (in.t.back() - in.t.front()) / (in.nt - 1) : 0.0},
          {"frame_spacing_s", Num(Median(steps))},
          {"footprint_cells", fp_cells},
          {"grid_cells", long(in.ny) * in.nx},
          {"footprint_coverage_median", Num(Median(Field(frames, "footprint_coverage")))},
          {"std_median_m", Num(Median(Field(frames, "std_m")))},
          {"std_ratio_range", {o.stability_low, o.stability_high}},
          {"std_flagged_frames", flagged},
          {"temporal_residual_rms_median_m", Num(Median(Field(frames, "temporal_residual_rms_m")))},
          {"temporal_noise_median_m", Num(noise)},
          {"temporal_noise_wave_corrected_median_m", Num(Median(Field(frames, "temporal_noise_wave_corrected_m")))},
          {"uncertainty_median_m", Num(uncertainty)},
          {"temporal_noise_over_uncertainty", Num(noise / uncertainty)},
          {"photometric", FieldMedians(in.photometric)},
          {"left_right", FieldMedians(in.left_right)}};
}

// What the report's numbers are, as quality.json says.
nlohmann::json Definitions(const QualityReportOptions& o) {
  return {{"footprint", "cells with data in >= " + Fixed(100 * o.footprint_fraction, 0) +
                            "% of the reconstructed frames"},
          {"temporal_noise_m", "rms(eta(t) - (eta(t - dt) + eta(t + dt)) / 2) * sqrt(2/3): sigma of noise "
                               "uncorrelated between frames, plus (1 - cos(w dt)) of a wave of frequency w"},
          {"temporal_noise_wave_corrected_m", "sqrt((16 <r1^2> - <r2^2>) / 22.5), r1, r2 the residuals at lags 1 "
                                              "and 2 over the cells with data in five frames: the (w dt)^4 term "
                                              "of the waves cancelled"},
          {"std_ratio", "std(eta) / its median over the frames"},
          {"lengths", "in length_unit: m, or baseline units (\"1\") for a run without --baseline"},
          {"shell_energy_fraction", "share of the (k, f) spectrum's energy within the linear dispersion shell"}};
}

}  // namespace

QualityInput ReadQualityInput(const fs::path& run) {
  const fs::path file = run / "eta.nc";
  WHVS_CHECK(fs::exists(file), file.string(), ": not found (run `whvs reconstruct` first)");
  NetcdfReader r(file);
  QualityInput in;
  in.source = file.string();
  for (const char* v : {"eta", "time", "x", "y"})
    WHVS_CHECK(r.HasVariable(v), in.source, ": no variable '", v, "' (expected the eta.nc of whvs reconstruct)");
  in.t = r.ReadDouble("time"), in.x = r.ReadDouble("x"), in.y = r.ReadDouble("y");
  in.nt = int(in.t.size()), in.ny = int(in.y.size()), in.nx = int(in.x.size());
  WHVS_CHECK(in.nt >= 1 && in.nx >= 2 && in.ny >= 2, in.source, ": needs at least 1 frame and 2 x 2 cells, got ",
             in.nt, " frames of ", in.ny, " x ", in.nx);
  CheckCube(r, "eta", in.nt, in.ny, in.nx);
  in.eta = r.ReadFloat("eta");
  if (r.HasVariable("eta_std")) {
    CheckCube(r, "eta_std", in.nt, in.ny, in.nx);
    in.eta_std = r.ReadFloat("eta_std");
  }
  const size_t n = size_t(in.ny) * in.nx;
  if (r.HasVariable("status")) {
    WHVS_CHECK(r.Shape("status") == std::vector<size_t>({size_t(in.nt)}), in.source,
               ": variable 'status' must be (time) with ", in.nt, " values");
    in.status = r.ReadInt("status");
  } else {  // a file without status: a frame with any data counts as reconstructed
    for (int it = 0; it < in.nt; ++it)
      in.status.push_back(std::any_of(in.eta.begin() + it * n, in.eta.begin() + (it + 1) * n,
                                      [](float e) { return std::isfinite(e); }));
  }
  if (r.HasAttribute("eta", "units")) in.length_unit = r.AttributeString("eta", "units");
  const fs::path summary = run / "summary.json";
  WHVS_CHECK(fs::exists(summary), summary.string(), ": not found (a `whvs reconstruct` folder holds summary.json)");
  const nlohmann::json s = ReadJson(summary);
  in.photometric = ReadFrameObjects(s, summary, in.nt, "photometric");
  in.left_right = ReadFrameObjects(s, summary, in.nt, "left_right");
  return in;
}

nlohmann::json AssessQuality(const QualityInput& in, const QualityReportOptions& o) {
  const size_t n = size_t(in.ny) * in.nx;
  WHVS_CHECK(in.nt >= 1 && in.eta.size() == size_t(in.nt) * n && in.t.size() == size_t(in.nt) &&
                 in.status.size() == size_t(in.nt) && (in.eta_std.empty() || in.eta_std.size() == in.eta.size()),
             in.source, ": inconsistent record sizes");
  std::vector<bool> ok(in.nt);
  for (int it = 0; it < in.nt; ++it) ok[it] = in.status[it] == 1;
  const std::vector<uint8_t> footprint = Footprint(in, ok, o.footprint_fraction);
  const long fp_cells = std::count(footprint.begin(), footprint.end(), uint8_t(1));
  nlohmann::json frames = nlohmann::json::array();
  for (int it = 0; it < in.nt; ++it) {
    nlohmann::json f = {{"index", it}, {"time_s", in.t[it]}, {"status", ok[it] ? 1 : 0}};
    if (ok[it]) f.update(FrameBasics(in, it, footprint, fp_cells));
    else f.update({{"valid_cells", 0}, {"footprint_coverage", nullptr}, {"std_m", nullptr},
                   {"uncertainty_median_m", nullptr}});
    f.update(TemporalResidual(in, ok, it));
    f["photometric"] = it < int(in.photometric.size()) ? in.photometric[it] : nlohmann::json(nullptr);
    f["left_right"] = it < int(in.left_right.size()) ? in.left_right[it] : nlohmann::json(nullptr);
    frames.push_back(f);
  }
  const double median_std = Median(Field(frames, "std_m"));
  std::vector<double> ratio = Field(frames, "std_m");
  for (int it = 0; it < in.nt; ++it) {
    ratio[it] /= median_std;
    frames[it]["std_ratio"] = Num(ratio[it]);
  }
  nlohmann::json record = RecordSummary(in, frames, fp_cells, ratio, o);
  const double dt = in.nt > 1 ? (in.t.back() - in.t.front()) / (in.nt - 1) : 0.0;
  record["dispersion"] = Dispersion(in, o, dt);
  record["omega_p_dt"] = record["dispersion"].value("omega_p_dt", nlohmann::json(nullptr));
  return {{"eta", in.source}, {"length_unit", in.length_unit}, {"record", record}, {"frames", frames},
          {"definitions", Definitions(o)}};
}

nlohmann::json RunQualityReport(const QualityReportOptions& o) {
  o.Check();
  const QualityInput in = ReadQualityInput(o.run);
  nlohmann::json report = AssessQuality(in, o);
  const nlohmann::json& d = report["record"]["dispersion"];
  if (o.require_dispersion && !d["computed"].get<bool>())
    WHVS_THROW(in.source, ": --require-dispersion: the dispersion share was not computed: ",
               d["reason"].get<std::string>(), " (it needs ", d["needs"].get<std::string>(), ")");
  report["run"] = fs::absolute(o.run).string();
  WriteJson(o.run / "quality.json", report);  // temporary name, then rename
  return report;
}

std::string FormatQualityReport(const nlohmann::json& q) {
  const nlohmann::json& r = q["record"];
  auto num = [](const nlohmann::json& v, int digits, double scale = 1) {
    return v.is_number() ? Fixed(scale * v.get<double>(), digits) : std::string("n/a");
  };
  const std::string m = q.value("length_unit", "m") == "m" ? " m" : " (baseline units)";
  std::ostringstream os;
  os << "frames               " << r["frames"] << " (" << r["frames_reconstructed"] << " reconstructed), "
     << num(r["record_s"], 1) << " s, spacing " << num(r["frame_spacing_s"], 4) << " s\n";
  os << "footprint            " << r["footprint_cells"] << " of " << r["grid_cells"] << " cells; coverage median "
     << num(r["footprint_coverage_median"], 1, 100) << "%\n";
  os << "std(eta)             median " << num(r["std_median_m"], 4) << m << "; " << r["std_flagged_frames"].size()
     << " frame(s) outside [" << num(r["std_ratio_range"][0], 2) << ", " << num(r["std_ratio_range"][1], 2)
     << "] x the median\n";
  os << "temporal noise       " << num(r["temporal_noise_median_m"], 4) << m << " (wave-corrected "
     << num(r["temporal_noise_wave_corrected_median_m"], 4) << m << "; w_p dt " << num(r["omega_p_dt"], 3) << ")\n";
  os << "photometric          ";
  if (r["photometric"].is_object()) {
    for (auto it = r["photometric"].begin(); it != r["photometric"].end(); ++it)
      if (it.key() != "frames" && it.key() != "pixels") os << it.key() << " " << num(it.value(), 3) << ", ";
    os << "median of " << r["photometric"]["frames"] << " frame(s)";
    os << "\n";
  } else {
    os << "n/a (summary.json has no per-frame photometric record)\n";
  }
  os << "left-right check     ";
  if (r["left_right"].is_object()) {
    const nlohmann::json& lr = r["left_right"];
    os << "median |d_l - d_r| " << num(lr["median_abs_px"], 3) << " px, within 1 px "
       << num(lr["consistent_fraction"], 1, 100) << "%, unmatched " << num(lr["unmatched_fraction"], 1, 100)
       << "%, median of " << lr["frames"] << " frame(s)\n";
  } else {
    os << "n/a (no frame checked: reconstruct with --left-right-every N)\n";
  }
  os << "uncertainty          ";
  if (r["uncertainty_median_m"].is_number())
    os << "median eta_std " << num(r["uncertainty_median_m"], 4) << m << " (temporal noise / it "
       << num(r["temporal_noise_over_uncertainty"], 2) << ")\n";
  else
    os << "n/a (eta.nc has no eta_std)\n";
  const nlohmann::json& d = r["dispersion"];
  os << "dispersion share     "
     << (d["computed"].get<bool>() ? num(d["shell_energy_fraction"], 3) + " of the (k, f) energy on the linear shell"
                                   : "not computed: " + d["reason"].get<std::string>())
     << "\n";
  return os.str();
}

}  // namespace whvs
