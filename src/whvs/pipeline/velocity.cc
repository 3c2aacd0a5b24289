#include "whvs/pipeline/velocity.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <tuple>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/core/logging.h"
#include "whvs/core/progress.h"
#include "whvs/core/version.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/io/vtk.h"
#include "whvs/pipeline/velocity_figure.h"
#include "whvs/pipeline/velocity_options.h"
#include "whvs/waves/eta_volume.h"
#include "whvs/waves/resolved_band.h"
#ifdef WHVS_HAVE_NETWORK_SOLVER
#include "whvs/hydro/network_solver.h"
#endif

namespace whvs {
namespace fs = std::filesystem;

namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// Uniform spacing of a coordinate (throws naming the file and variable).
double Spacing(const std::vector<double>& v, const fs::path& file, const std::string& name) {
  WHVS_CHECK(v.size() >= 2, file.string(), ": variable '", name, "' needs at least 2 values, got ", v.size());
  const double d = (v.back() - v.front()) / double(v.size() - 1);
  WHVS_CHECK(d > 0, file.string(), ": variable '", name, "' must be increasing");
  for (size_t i = 1; i < v.size(); ++i)
    WHVS_CHECK(std::abs(v[i] - v[i - 1] - d) <= 1e-3 * d, file.string(), ": variable '", name,
               "' is not evenly spaced (step ", v[i] - v[i - 1], " at index ", i, ", mean ", d, ")");
  return d;
}

std::pair<int, int> ParseFrames(const std::string& spec, int nt) {
  if (spec.empty()) return {0, nt};
  const size_t colon = spec.find(':');
  WHVS_CHECK(colon != std::string::npos, "--frames: expected A:B (frame indices, B exclusive), got '", spec, "'");
  auto num = [&](const std::string& s, int dflt) {
    if (s.empty()) return dflt;
    size_t used = 0;
    int v = 0;
    try {
      v = std::stoi(s, &used);
    } catch (...) {
      used = 0;
    }
    WHVS_CHECK(used == s.size() && !s.empty(), "--frames: '", s, "' is not an integer (in '", spec, "')");
    return v;
  };
  const int a = num(spec.substr(0, colon), 0), b = num(spec.substr(colon + 1), nt);
  WHVS_CHECK(a >= 0 && b <= nt && b - a >= 3, "--frames ", spec, ": need 0 <= A, B <= ", nt,
             " (frames in the file) and at least 3 frames, got [", a, ", ", b, ")");
  return {a, b};
}

struct Truth {
  std::unique_ptr<NetcdfReader> nc;
  fs::path file;
  std::vector<double> z;
  int surface_level = -1;              // index of z = 0
  bool has_surface = false;            // u_s, v_s, w_s (time, y, x): the velocity at z = eta
  bool has_eta = false;                // eta (time, y, x): the elevation the truth holds
  std::vector<uint8_t> valid;          // (y, x), 1 if no mask file
  nlohmann::json band = nlohmann::json::object();  // its band attributes and band_mismatch
};

// Whether the truth has `name` (time, ny, nx) with at least frame_end frames (throws naming the
// file and the variable when it has it in another shape).
bool HasTruthField(const NetcdfReader& nc, const fs::path& file, const std::string& name, int ny, int nx,
                   int frame_end) {
  if (!nc.HasVariable(name)) return false;
  const std::vector<size_t> shape = nc.Shape(name);
  WHVS_CHECK(shape.size() == 3 && shape[1] == size_t(ny) && shape[2] == size_t(nx) && shape[0] >= size_t(frame_end),
             file.string(), ": truth ", name, " must be (time >= ", frame_end, ", ", ny, ", ", nx,
             ") like the input grid, got ", shape.size(), " dimensions");
  return true;
}

Truth OpenTruth(const fs::path& path, int ny, int nx, int frame_end) {
  Truth t;
  t.file = path;
  if (fs::is_directory(path)) t.file = fs::exists(path / "gt" / "velocity.nc") ? path / "gt" / "velocity.nc" : path / "velocity.nc";
  WHVS_CHECK(fs::exists(t.file), path.string(), ": --truth needs a whvs synth folder with gt/velocity.nc or a velocity.nc (",
             t.file.string(), " not found; was the run made with --no-velocity?)");
  t.nc = std::make_unique<NetcdfReader>(t.file);
  for (const char* v : {"u", "v", "w", "z"})
    WHVS_CHECK(t.nc->HasVariable(v), t.file.string(), ": truth has no variable '", v, "'");
  const std::vector<size_t> shape = t.nc->Shape("u");
  WHVS_CHECK(shape.size() == 4 && shape[2] == size_t(ny) && shape[3] == size_t(nx), t.file.string(),
             ": truth u must be (time, z, ", ny, ", ", nx, ") like the input grid, got ", shape.size(), " dimensions");
  WHVS_CHECK(shape[0] >= size_t(frame_end), t.file.string(), ": truth has ", shape[0], " frames, the input needs ",
             frame_end);
  t.z = t.nc->ReadDouble("z");
  int surface_fields = 0;
  for (const char* v : {"u_s", "v_s", "w_s"}) surface_fields += HasTruthField(*t.nc, t.file, v, ny, nx, frame_end);
  WHVS_CHECK(surface_fields == 0 || surface_fields == 3, t.file.string(),
             ": truth has only some of u_s, v_s, w_s (the velocity at z = eta needs all three)");
  t.has_surface = surface_fields == 3;
  t.has_eta = HasTruthField(*t.nc, t.file, "eta", ny, nx, frame_end);
  t.valid.assign(size_t(ny) * nx, 1);
  const fs::path eta_nc = t.file.parent_path() / "eta.nc";
  if (fs::exists(eta_nc)) {
    NetcdfReader e(eta_nc);
    if (e.HasVariable("valid") && e.Shape("valid") == std::vector<size_t>{size_t(ny), size_t(nx)}) {
      const std::vector<int> v = e.ReadInt("valid");
      for (size_t q = 0; q < v.size(); ++q) t.valid[q] = v[q] != 0;
    }
  }
  for (size_t k = 0; k < t.z.size(); ++k)
    if (std::abs(t.z[k]) < 1e-9) t.surface_level = int(k);
  return t;
}

// Relative difference |a - b| / b.
double RelativeDifference(double a, double b) { return std::abs(a - b) / std::abs(b); }

// Why the truth's band is not the band of this run (processing band `band`, anti-alias filter
// on or off), or "" when it is (or the truth is not band-limited: no truth_band, or "full").
std::string BandMismatch(const nlohmann::json& truth_band, const ResolvedBand& band, bool anti_alias) {
  if (!truth_band.contains("truth_band") || truth_band["truth_band"] == "full") return "";
  if (!anti_alias) return "this run has --anti-alias off, so its velocities hold every wave of the record";
  if (!truth_band.contains("band_k_max_rad_m") || !truth_band.contains("band_f_max_hz"))
    return "the truth does not record its band (global attributes band_k_max_rad_m, band_f_max_hz)";
  const double k = truth_band["band_k_max_rad_m"].get<double>(), f = truth_band["band_f_max_hz"].get<double>();
  if (RelativeDifference(k, band.k_max) <= 0.01 && RelativeDifference(f, band.f_max_hz()) <= 0.01) return "";
  char b[256];
  std::snprintf(b, sizeof b, "its band |k| <= %.4g rad/m, f <= %.4g Hz differs from this run's |k| <= %.4g rad/m, "
                "f <= %.4g Hz by more than 1%%", k, f, band.k_max, band.f_max_hz());
  return b;
}

// The truth's band attributes (those it has: the band its velocities were limited to and the
// variance outside it) and band_mismatch (BandMismatch, logged as a warning when true).
nlohmann::json TruthBandJson(const NetcdfReader& nc, const fs::path& file, const ResolvedBand& band, bool anti_alias) {
  nlohmann::json j = nlohmann::json::object();
  for (const char* a : {"truth_band", "theory"})
    if (nc.HasAttribute("", a)) j[a] = nc.AttributeString("", a);
  for (const char* a : {"band_k_max_rad_m", "band_f_max_hz", "band_fraction", "unresolved_eta_variance_fraction",
                        "unresolved_velocity_variance_fraction"})
    if (nc.HasAttribute("", a)) j[a] = nc.AttributeDouble("", a);
  const std::string why = BandMismatch(j, band, anti_alias);
  j["band_mismatch"] = !why.empty();
  if (!why.empty())
    WHVS_LOG_WARN(file.string(), ": the truth is band-limited (truth_band = ", j["truth_band"].get<std::string>(),
                  ") but ", why, ": the metrics compare different sets of waves");
  return j;
}

struct Metric {
  double e2 = 0, r2 = 0, e2i = 0, r2i = 0;
  long n = 0;
  double Rel() const { return r2 > 0 ? std::sqrt(e2 / r2) : NAN; }
  double RelInterior() const { return r2i > 0 ? std::sqrt(e2i / r2i) : NAN; }
};

}  // namespace

std::vector<std::string> VelocitySolverNames() {
#ifdef WHVS_HAVE_NETWORK_SOLVER
  RegisterNetworkPotentialSolver();  // idempotent
#endif
  return PotentialSolver::Names();
}

void VelocityOptions::Check() const {
  WHVS_CHECK(!eta_file.empty(), "velocity: the input eta.nc is required");
  WHVS_CHECK(fs::exists(eta_file), eta_file.string(), ": no such file (expected an eta.nc of whvs synth/reconstruct)");
  WHVS_CHECK(!out.empty(), "--out: required");
  CheckOutputFolder(out, {eta_file, truth}, overwrite);
  WHVS_CHECK(!depths.empty(), "--depths: at least one depth level is needed");
  for (double z : depths)
    WHVS_CHECK(std::isfinite(z) && z <= 0 && z >= -1e4, "--depths: levels must be <= 0 m (Z up, 0 = mean sea level), got ", z);
  WHVS_CHECK(scheme == "spectral" || scheme == "paper", "--scheme: expected spectral or paper, got '", scheme, "'");
  if (!time_derivative.empty()) ParseTimeDerivative(time_derivative, "--time-derivative");
  if (!space_derivative.empty()) ParseSpaceDerivative(space_derivative, "--space-derivative");
  WHVS_CHECK(cutoff_hz >= 0, "--cutoff-hz: must be >= 0 (0 = automatic), got ", cutoff_hz);
  WHVS_CHECK(linear || !linear_taylor, "--linear-taylor: needs --linear (Eqs. 1-3 give the velocities at z = eta "
             "already)");
  WHVS_CHECK(denoise == "off" || denoise == "auto" || denoise == "on" || denoise == "dispersion",
             "--denoise: expected auto, on, off or dispersion, got '", denoise, "'");
  WHVS_CHECK(std::isfinite(current_max) && current_max >= 0, "--current-max: must be >= 0 m/s, got ", current_max);
  WHVS_CHECK(std::isfinite(eta_std_gap) && (eta_std_gap == 0 || eta_std_gap >= 1),
             "--eta-std-gap: must be 0 (off) or >= 1 (a multiple of the median eta_std), got ", eta_std_gap);
  solver.Check();
  WHVS_CHECK(truth.empty() || fs::exists(truth), truth.string(), ": --truth not found");
  WHVS_CHECK(vtk_every >= 1, "--vtk-every: must be >= 1, got ", vtk_every);
  WHVS_CHECK(figures >= 0 && figures <= 100, "--figures: must be in [0, 100], got ", figures);
  WHVS_CHECK(metrics_margin >= 0, "--metrics-margin: must be >= 0 m, got ", metrics_margin);
}

namespace {

// The selected frames [f0, f1) of the input eta.nc and their grid.
struct EtaInput {
  std::vector<double> x, y;        // m
  std::vector<double> time;        // s, of the selected frames
  int f0 = 0, f1 = 0;              // frame indices in the file, f1 exclusive
  int nt = 0, ny = 0, nx = 0;
  double dt = 0, dx = 0, dy = 0;
  GridRecord eta;                  // NaN where missing (or a netCDF fill value)
  size_t missing = 0;              // NaN cells of eta
  size_t std_gaps = 0;             // of those, cells made gaps by eta_std_gap
};

// --eta-std-gap: the cells of `r` whose eta_std is above eta_std_gap times the record's median
// made NaN; returns how many.
size_t MarkUncertainCells(const NetcdfReader& in, const VelocityOptions& o, EtaInput* r);

size_t MarkUncertainCells(const NetcdfReader& in, const VelocityOptions& o, EtaInput* r) {
  WHVS_CHECK(in.HasVariable("eta_std"), o.eta_file.string(),
             ": --eta-std-gap needs the variable eta_std (eta.nc of whvs reconstruct), which this file has not");
  const std::vector<float> sd = in.ReadSlabFloat("eta_std", {size_t(r->f0), 0, 0},
                                                 {size_t(r->nt), size_t(r->ny), size_t(r->nx)});
  std::vector<float> finite;
  for (size_t q = 0; q < sd.size(); ++q)
    if (std::isfinite(sd[q]) && std::isfinite(r->eta.data[q])) finite.push_back(sd[q]);
  if (finite.empty()) return 0;
  std::nth_element(finite.begin(), finite.begin() + finite.size() / 2, finite.end());
  const double limit = o.eta_std_gap * finite[finite.size() / 2];
  size_t n = 0;
  for (size_t q = 0; q < sd.size(); ++q)
    if (std::isfinite(r->eta.data[q]) && std::isfinite(sd[q]) && sd[q] > limit) r->eta.data[q] = NAN, ++n;
  r->missing += n;
  return n;
}

EtaInput ReadEta(const VelocityOptions& o) {
  NetcdfReader in(o.eta_file);
  for (const char* v : {"eta", "x", "y", "time"})
    WHVS_CHECK(in.HasVariable(v), o.eta_file.string(), ": no variable '", v, "' (expected eta(time, y, x), x, y, time)");
  const std::vector<size_t> shape = in.Shape("eta");
  WHVS_CHECK(shape.size() == 3, o.eta_file.string(), ": eta must be (time, y, x), got ", shape.size(), " dimensions");
  EtaInput r;
  r.x = in.ReadDouble("x"), r.y = in.ReadDouble("y");
  const std::vector<double> time_all = in.ReadDouble("time");
  WHVS_CHECK(r.x.size() == shape[2] && r.y.size() == shape[1] && time_all.size() == shape[0], o.eta_file.string(),
             ": eta (", shape[0], ", ", shape[1], ", ", shape[2], ") does not match time, y, x (", time_all.size(), ", ",
             r.y.size(), ", ", r.x.size(), ")");
  std::tie(r.f0, r.f1) = ParseFrames(o.frames, int(shape[0]));
  r.nt = r.f1 - r.f0, r.ny = int(shape[1]), r.nx = int(shape[2]);
  WHVS_CHECK(r.nx >= 3 && r.ny >= 3, o.eta_file.string(), ": grid of ", r.nx, " x ", r.ny, " cells is too small (>= 3 x 3)");
  r.dx = Spacing(r.x, o.eta_file, "x"), r.dy = Spacing(r.y, o.eta_file, "y");
  r.time.assign(time_all.begin() + r.f0, time_all.begin() + r.f1);
  r.dt = Spacing(r.time, o.eta_file, "time");
  r.eta = GridRecord(r.nt, r.ny, r.nx, r.dt, r.dx, r.dy);
  r.eta.data = in.ReadSlabFloat("eta", {size_t(r.f0), 0, 0}, {size_t(r.nt), size_t(r.ny), size_t(r.nx)});
  for (float& e : r.eta.data) {
    if (!std::isfinite(e) || std::abs(e) > 1e3) e = NAN;  // NaN, or a netCDF fill value
    r.missing += std::isnan(e);
  }
  if (o.eta_std_gap > 0) r.std_gaps = MarkUncertainCells(in, o, &r);
  WHVS_CHECK(r.missing < r.eta.data.size(), o.eta_file.string(), ": eta has no finite value in frames [", r.f0, ", ",
             r.f1, ")");
  return r;
}

// The free-surface velocities, after the anti-alias filter and the optional denoising of eta.
struct SurfaceStage {
  SurfaceVelocityOptions options;
  ResolvedBand band;               // the band of the record (recorded with anti_alias off too)
  BandLimitReport band_limit;      // the anti-alias filter (applied = false when off)
  double band_limit_s = 0;         // time of the anti-alias filter
  DenoiseReport denoise;
  double denoise_s = 0;            // time of the denoising
  SurfaceVelocity velocity;        // the surface velocities written and judged (their level: SurfaceLevelText)
  // Linear theory with the fit at the mean level (--fit-level mean): the same velocities at
  // z = 0, which the fit imposes there (empty otherwise: the fit takes `velocity`).
  std::optional<SurfaceVelocity> at_mean_level;
  const SurfaceVelocity& FitInput() const { return at_mean_level ? *at_mean_level : velocity; }
};

SurfaceStage ComputeSurface(const VelocityOptions& o, const ResolvedBand& band, GridRecord* eta) {
  SurfaceStage r;
  r.band = band;
  r.options.SetScheme(o.scheme);
  if (!o.time_derivative.empty()) r.options.time_derivative = ParseTimeDerivative(o.time_derivative, "--time-derivative");
  if (!o.space_derivative.empty())
    r.options.space_derivative = ParseSpaceDerivative(o.space_derivative, "--space-derivative");
  r.options.cutoff_hz = o.cutoff_hz;
  r.options.nonlinear = !o.linear;
  r.options.linear_at_eta = o.linear_taylor;
  if (o.anti_alias) {
    const auto tb = std::chrono::steady_clock::now();
    r.band_limit = BandLimitEta(eta, band.k_max, band.omega_max);
    r.band_limit_s = Seconds(tb);
  }
  if (o.denoise != "off") {
    const auto td = std::chrono::steady_clock::now();
    DenoiseOptions dn;
    if (o.denoise == "on" || o.denoise == "dispersion") dn.min_relative_noise = 0;
    dn.shell_filter = o.denoise == "dispersion";
    dn.current_max = o.current_max;
    if (o.anti_alias) dn.k_max = band.k_max, dn.omega_max = band.omega_max;  // the floors from inside the band
    r.denoise = DenoiseEta(eta, dn);
    r.denoise_s = Seconds(td);
  }
  r.velocity = ComputeSurfaceVelocity(*eta, r.options);
  if (o.linear && o.linear_taylor && o.solver.fit_level == "mean") {
    SurfaceVelocityOptions at_zero = r.options;
    at_zero.linear_at_eta = false;
    r.at_mean_level = ComputeSurfaceVelocity(*eta, at_zero);
  }
  return r;
}

// Where u_s, v_s, w_s are (summary.json surface.level, velocity.nc surface_level).
std::string SurfaceLevelText(const SurfaceVelocityOptions& o) {
  if (o.nonlinear) return "z = eta (Eqs. 1-3)";
  return o.linear_at_eta ? "z = eta (linear theory at z = 0 continued by one Taylor term)" : "z = 0 (linear theory)";
}

// Times of the stages, s.
struct Timings {
  double read = 0, surface = 0, fit = 0;
  double subsurface = 0, vtk = 0, figures = 0;  // the output stage: evaluation + velocity.nc, vtk/, figures/
};

// Which waves the velocities represent (velocity.nc's global attribute `band`).
std::string BandText(const SurfaceStage& surface, bool anti_alias) {
  const ResolvedBand& b = surface.band;
  char t[512];
  if (anti_alias)
    std::snprintf(t, sizeof t,
                  "waves with |k| <= %.6g rad/m and f <= %.6g Hz: eta was low-passed to this band (the anti-alias "
                  "filter, %.3g of the grid's and the frame rate's Nyquist limits, deep water) before the velocities",
                  b.k_max, b.f_max_hz(), b.fraction);
  else
    std::snprintf(t, sizeof t,
                  "every wave of the record (anti-alias filter off), including any beyond the resolved band |k| <= "
                  "%.6g rad/m, f <= %.6g Hz, which alias",
                  b.k_max, b.f_max_hz());
  return t;
}

// velocity.nc with its dimensions, coordinates, attributes and the surface velocities written;
// u, v, w follow frame by frame.
void StartVelocityNc(NetcdfWriter& nc, const VelocityOptions& o, const EtaInput& in, const SurfaceStage& surface,
                     const PotentialSolver& solver) {
  nc.AddDimension("time", 0);
  nc.AddDimension("z", int(o.depths.size()));
  nc.AddDimension("y", in.ny);
  nc.AddDimension("x", in.nx);
  DefineEtaCoordinates(nc, "m");  // time, x, y as in the input eta.nc
  nc.AddVariable("z", NcType::kDouble, {"z"});
  nc.SetAttribute("z", "units", "m");
  nc.SetAttribute("z", "positive", "up");
  nc.SetAttribute("z", "axis", "Z");
  nc.SetAttribute("z", "long_name", "depth level, height above mean sea level (negative below)");
  const char* comp[3] = {"x", "y", "upward"};
  const char* sname[3] = {"sea_water_x_velocity", "sea_water_y_velocity", "upward_sea_water_velocity"};
  const char* surf[3] = {"u_s", "v_s", "w_s"};
  const char* vol[3] = {"u", "v", "w"};
  for (int c = 0; c < 3; ++c) {
    nc.AddVariable(surf[c], NcType::kFloat, {"time", "y", "x"});
    nc.SetFillValue(surf[c], NAN);
    nc.SetAttribute(surf[c], "units", "m s-1");
    nc.SetAttribute(surf[c], "long_name", std::string("sea water ") + comp[c] + " velocity at the free surface z = eta");
    nc.SetAttribute(surf[c], "comment", "WHVS-Net Eqs. (1)-(3) (or linear theory, see global attribute theory)");
    nc.AddVariable(vol[c], NcType::kFloat, {"time", "z", "y", "x"});
    nc.SetFillValue(vol[c], NAN);
    nc.SetAttribute(vol[c], "units", "m s-1");
    nc.SetAttribute(vol[c], "standard_name", sname[c]);
    nc.SetAttribute(vol[c], "long_name", std::string("sea water ") + comp[c] + " velocity below the surface (potential fit)");
  }
  nc.SetAttribute("", "Conventions", "CF-1.8");
  nc.SetAttribute("", "title", "WHVS velocity field from the free surface");
  nc.SetAttribute("", "source", std::string("whvs ") + WHVS_VERSION + " velocity");
  nc.SetAttribute("", "input", fs::absolute(o.eta_file).string());
  nc.SetAttribute("", "theory", o.linear ? "linear" : "nonlinear (WHVS-Net Eqs. 1-3)");
  nc.SetAttribute("", "surface_level", SurfaceLevelText(surface.options));
  nc.SetAttribute("", "time_derivative", ToString(surface.options.time_derivative));
  nc.SetAttribute("", "space_derivative", ToString(surface.options.space_derivative));
  nc.SetAttribute("", "time_integral_cutoff_hz", surface.velocity.cutoff_hz);
  nc.SetAttribute("", "solver", solver.name());
  nc.SetAttribute("", "lambda", solver.lambda());
  nc.SetAttribute("", "fit_level", o.solver.fit_level);
  nc.SetAttribute("", "sea_frame", "Z up, mean sea level Z = 0 (as the input)");
  nc.SetAttribute("", "band_k_max_rad_m", surface.band.k_max);
  nc.SetAttribute("", "band_f_max_hz", surface.band.f_max_hz());
  nc.SetAttribute("", "band_fraction", surface.band.fraction);
  nc.SetAttribute("", "anti_alias", o.anti_alias ? "on" : "off");
  nc.SetAttribute("", "band", BandText(surface, o.anti_alias));
  nc.EndDefine();
  nc.Write("x", in.x);
  nc.Write("y", in.y);
  nc.Write("z", o.depths);
  nc.Write("time", in.time);
  const std::vector<size_t> start{0, 0, 0}, count{size_t(in.nt), size_t(in.ny), size_t(in.nx)};
  nc.WriteSlab("u_s", start, count, surface.velocity.ux.data.data());
  nc.WriteSlab("v_s", start, count, surface.velocity.uy.data.data());
  nc.WriteSlab("w_s", start, count, surface.velocity.uz.data.data());
}

// The velocities of one frame t: at the depth levels (z, y, x) and, through `surface`, at z = eta.
struct FrameVelocity {
  int t = 0;
  const SurfaceVelocity* surface = nullptr;
  const std::vector<float>* level[3] = {nullptr, nullptr, nullptr};  // u, v, w
};

// One level of the comparison: which estimate against which truth.
struct MetricLevel {
  std::string name;
  int estimate = -1;             // -1: the surface velocities, k: depth level depths[k]
  bool truth_surface = false;    // against the truth's u_s, v_s, w_s (z = eta)
  int truth_level = -1;          // else against this index of the truth's z
};

// The levels compared (velocity.h): surface, z=0 when the truth has u_s and no depth 0 is asked
// for, and each depth level the truth has.
std::vector<MetricLevel> PlanMetricLevels(const Truth& truth, const std::vector<double>& depths) {
  std::vector<MetricLevel> levels;
  if (truth.has_surface) levels.push_back({"surface", -1, true, -1});
  else if (truth.surface_level >= 0) levels.push_back({"surface", -1, false, truth.surface_level});
  bool depth_zero = false;
  for (int k = 0; k < int(depths.size()); ++k) {
    depth_zero |= std::abs(depths[k]) < 1e-9;
    char b[32];
    std::snprintf(b, sizeof b, "z=%g", depths[k]);
    for (size_t l = 0; l < truth.z.size(); ++l)
      if (std::abs(truth.z[l] - depths[k]) < 1e-6) levels.push_back({b, k, false, int(l)});
  }
  if (truth.has_surface && truth.surface_level >= 0 && !depth_zero)
    levels.push_back({"z=0", -1, false, truth.surface_level});
  return levels;
}

// Relative RMSE against the truth per level and component (and of eta when the truth has it),
// summed frame by frame.
class TruthMetrics {
 public:
  TruthMetrics(const Truth& truth, const VelocityOptions& o, const EtaInput& in)
      : truth_(truth), o_(o), in_(in), cells_(size_t(in.nx) * in.ny), levels_(PlanMetricLevels(truth, o.depths)),
        m_(levels_.size()) {
    interior_.assign(cells_, 0);
    for (int j = 0; j < in.ny; ++j)
      for (int i = 0; i < in.nx; ++i) {
        const double d = std::min({i * in.dx, (in.nx - 1 - i) * in.dx, j * in.dy, (in.ny - 1 - j) * in.dy});
        interior_[size_t(j) * in.nx + i] = d >= o.metrics_margin - 1e-9;
      }
  }

  // Reads the truth of frame f.t and adds its errors.
  void AddFrame(const FrameVelocity& f) {
    const char* vol[3] = {"u", "v", "w"};
    const char* surf[3] = {"u_s", "v_s", "w_s"};
    const GridRecord* sf[3] = {&f.surface->ux, &f.surface->uy, &f.surface->uz};
    const size_t t = size_t(in_.f0 + f.t), ny = size_t(in_.ny), nx = size_t(in_.nx);
    for (size_t level = 0; level < levels_.size(); ++level) {
      const MetricLevel& l = levels_[level];
      for (int c = 0; c < 3; ++c) {
        const std::vector<float> want =
            l.truth_surface ? truth_.nc->ReadSlabFloat(surf[c], {t, 0, 0}, {1, ny, nx})
                            : truth_.nc->ReadSlabFloat(vol[c], {t, size_t(l.truth_level), 0, 0}, {1, 1, ny, nx});
        const float* got = l.estimate < 0 ? sf[c]->frame(f.t) : f.level[c]->data() + size_t(l.estimate) * cells_;
        Accumulate(&m_[level][c], got, want);
      }
    }
    if (truth_.has_eta) {
      // the eta the surface stage used: gap-filled, NaN again where the input was missing
      std::vector<float> got(f.surface->eta_filled.frame(f.t), f.surface->eta_filled.frame(f.t) + cells_);
      const uint8_t* missing = f.surface->missing.data() + size_t(f.t) * cells_;
      for (size_t q = 0; q < cells_; ++q)
        if (missing[q]) got[q] = NAN;
      Accumulate(&eta_, got.data(), truth_.nc->ReadSlabFloat("eta", {t, 0, 0}, {1, ny, nx}));
    }
  }

  nlohmann::json ToJson() const {
    nlohmann::json metrics = truth_.band;
    metrics["truth"] = fs::absolute(truth_.file).string();
    metrics["definition"] = std::string(
        "relative RMSE sqrt(sum (a - a_true)^2 / sum a_true^2) over the selected frames; 'all': every cell in the truth "
        "footprint; 'interior': cells >= metrics_margin_m from the grid edges; ") +
        (truth_.has_surface ? "surface against the truth at z = eta (u_s, v_s, w_s), z=0 against its z = 0 level"
                            : "surface against the truth's z = 0") +
        (truth_.has_eta ? "; eta: the eta the velocities were computed from (after the anti-alias filter and the "
                          "denoising) against the truth's eta"
                        : "");
    metrics["metrics_margin_m"] = o_.metrics_margin;
    const char* cn[3] = {"u", "v", "w"};
    for (size_t level = 0; level < levels_.size(); ++level) {
      nlohmann::json l;
      for (int c = 0; c < 3; ++c) l[cn[c]] = MetricJson(m_[level][c]);
      metrics["levels"][levels_[level].name] = l;
    }
    if (truth_.has_eta) metrics["eta"] = MetricJson(eta_);
    return metrics;
  }

 private:
  static nlohmann::json MetricJson(const Metric& mm) {
    return {{"all", mm.Rel()}, {"interior", mm.RelInterior()}, {"rms_truth", mm.n ? std::sqrt(mm.r2 / mm.n) : 0.0}};
  }

  void Accumulate(Metric* mm, const float* got, const std::vector<float>& want) const {
    for (size_t q = 0; q < cells_; ++q) {
      if (!truth_.valid[q] || !std::isfinite(got[q]) || !std::isfinite(want[q])) continue;
      const double e = double(got[q]) - want[q], r = double(want[q]) * want[q];
      mm->e2 += e * e, mm->r2 += r, ++mm->n;
      if (interior_[q]) mm->e2i += e * e, mm->r2i += r;
    }
  }

  const Truth& truth_;
  const VelocityOptions& o_;
  const EtaInput& in_;
  const size_t cells_;
  const std::vector<MetricLevel> levels_;
  std::vector<uint8_t> interior_;       // (y, x), 1 if >= metrics_margin from the edges
  std::vector<std::array<Metric, 3>> m_;  // per level, u, v, w
  Metric eta_;
};

// The frames of the figures (instants spread over the record) and their scales.
struct FigurePlan {
  std::vector<int> frames;
  double uz_limit = 0;             // colour range from the surface U_z
  double eta_step = 0.1;           // contour step of eta
};

FigurePlan PlanFigures(int figures, int nt, const SurfaceVelocity& surface) {
  FigurePlan p;
  for (int k = 0; k < std::min(figures, nt); ++k)
    p.frames.push_back(figures == 1 ? nt / 2 : int(std::lround(double(k) * (nt - 1) / (std::min(figures, nt) - 1))));
  double uz_lim = 0, eta_sd = 0;
  {
    std::vector<float> a;
    for (size_t q = 0; q < surface.uz.data.size(); q += 7)
      if (std::isfinite(surface.uz.data[q])) a.push_back(std::abs(surface.uz.data[q]));
    if (!a.empty()) {
      std::nth_element(a.begin(), a.begin() + a.size() * 99 / 100, a.end());
      uz_lim = a[a.size() * 99 / 100];
    }
    double s2 = 0;
    for (float e : surface.eta_filled.data) s2 += double(e) * e;
    eta_sd = std::sqrt(s2 / surface.eta_filled.data.size());
  }
  if (uz_lim <= 0) uz_lim = 0.1;
  p.uz_limit = uz_lim;
  // contour step: eta's standard deviation rounded down to 1, 2 or 5 times a power of ten
  if (eta_sd > 0) {
    const double pw = std::pow(10.0, std::floor(std::log10(eta_sd))), r = eta_sd / pw;
    p.eta_step = pw * (r >= 5 ? 5 : r >= 2 ? 2 : 1);
  }
  return p;
}

void WriteFigure(const fs::path& figures_dir, const EtaInput& in, const FigurePlan& plan, const FrameVelocity& f) {
  const size_t cells = size_t(in.nx) * in.ny;
  const SurfaceVelocity& s = *f.surface;
  UzFigureInput fi;
  fi.nx = in.nx, fi.ny = in.ny, fi.x = in.x, fi.y = in.y;
  fi.uz.assign(s.uz.frame(f.t), s.uz.frame(f.t) + cells);
  fi.eta.assign(s.eta_filled.frame(f.t), s.eta_filled.frame(f.t) + cells);
  fi.uz_limit = plan.uz_limit, fi.eta_step = plan.eta_step, fi.time = in.time[f.t];
  char name[64];
  std::snprintf(name, sizeof name, "uz_over_eta_%06d.png", in.f0 + f.t);
  WriteUzFigure(figures_dir / name, fi);
}

// vtk/frame_NNNNNN.vts of frame f.t; returns its entry of velocity.pvd.
PvdEntry WriteVtkFrame(const fs::path& vtk_dir, const EtaInput& in, const std::vector<double>& depths,
                       const FrameVelocity& f) {
  const int nx = in.nx, ny = in.ny, nz = int(depths.size());
  const size_t cells = size_t(nx) * ny;
  const SurfaceVelocity& s = *f.surface;
  const int t = f.t;
  // levels from the deepest up to the free surface, so that z grows with k
  std::vector<int> order(nz);
  for (int k = 0; k < nz; ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](int a, int b) { return depths[a] < depths[b]; });
  const int nk = nz + 1;
  const size_t np = cells * nk;
  std::vector<float> pts(3 * np), vel(3 * np), speed(np), valid(np);
  for (int k = 0; k < nk; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const size_t q = size_t(j) * nx + i, p = size_t(k) * cells + q;
        const bool top = k == nz;
        const size_t src = top ? 0 : size_t(order[k]) * cells + q;
        const float zv = top ? s.eta_filled.frame(t)[q] : float(depths[order[k]]);
        const float u = top ? s.ux.frame(t)[q] : (*f.level[0])[src];
        const float v = top ? s.uy.frame(t)[q] : (*f.level[1])[src];
        const float w = top ? s.uz.frame(t)[q] : (*f.level[2])[src];
        pts[3 * p] = float(in.x[i]), pts[3 * p + 1] = float(in.y[j]), pts[3 * p + 2] = zv;
        const bool ok = std::isfinite(u) && std::isfinite(v) && std::isfinite(w);
        // gaps: NaN (ParaView leaves NaN points out of contours and colours them with the NaN
        // colour; a 0 would look like still water), valid = 0
        vel[3 * p] = ok ? u : NAN, vel[3 * p + 1] = ok ? v : NAN, vel[3 * p + 2] = ok ? w : NAN;
        speed[p] = ok ? std::sqrt(u * u + v * v + w * w) : NAN;
        valid[p] = ok ? 1.f : 0.f;
      }
  char name[64];
  std::snprintf(name, sizeof name, "frame_%06d.vts", in.f0 + t);
  WriteVtsStructuredGrid(vtk_dir / name, nx, ny, nk, pts,
                         {{"velocity", 3, std::move(vel)}, {"speed", 1, std::move(speed)}, {"valid", 1, std::move(valid)}});
  return {in.time[t], name};
}

// Evaluates the subsurface velocities frame by frame (batches of frames in parallel when the
// solver allows it), writes them to velocity.nc, and hands each frame to the metrics, vtk/ and
// figures/. Adds to the output-stage timings.
void WriteSubsurface(NetcdfWriter& nc, const fs::path& partial, const VelocityOptions& o, const EtaInput& in,
                     const SurfaceVelocity& surface, const PotentialSolver& solver, TruthMetrics* metrics,
                     Timings* timings) {
  const int nt = in.nt, nz = int(o.depths.size());
  const FigurePlan figures = PlanFigures(o.figures, nt, surface);
  std::vector<PvdEntry> pvd;
  const int threads = solver.thread_safe() ? std::max(1, omp_get_max_threads()) : 1;
  const int batch = 2 * threads;
  std::vector<std::vector<float>> bu(batch), bv(batch), bw(batch);
  Progress progress("velocity", nt, "frames");
  for (int b0 = 0; b0 < nt; b0 += batch) {
    const int b1 = std::min(nt, b0 + batch);
    auto ts = std::chrono::steady_clock::now();
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
    for (int t = b0; t < b1; ++t) solver.EvaluateFrame(t, o.depths, &bu[t - b0], &bv[t - b0], &bw[t - b0]);
    for (int t = b0; t < b1; ++t) {
      const std::vector<size_t> start{size_t(t), 0, 0, 0}, count{1, size_t(nz), size_t(in.ny), size_t(in.nx)};
      nc.WriteSlab("u", start, count, bu[t - b0].data());
      nc.WriteSlab("v", start, count, bv[t - b0].data());
      nc.WriteSlab("w", start, count, bw[t - b0].data());
    }
    timings->subsurface += Seconds(ts);
    for (int t = b0; t < b1; ++t) {
      const FrameVelocity f{t, &surface, {&bu[t - b0], &bv[t - b0], &bw[t - b0]}};
      if (metrics) metrics->AddFrame(f);
      if (o.vtk && t % o.vtk_every == 0) {
        ts = std::chrono::steady_clock::now();
        pvd.push_back(WriteVtkFrame(partial / "vtk", in, o.depths, f));
        timings->vtk += Seconds(ts);
      }
      if (std::find(figures.frames.begin(), figures.frames.end(), t) != figures.frames.end()) {
        ts = std::chrono::steady_clock::now();
        WriteFigure(partial / "figures", in, figures, f);
        timings->figures += Seconds(ts);
      }
    }
    progress.Advance(b1 - b0);
  }
  progress.Finish();
  if (o.vtk) WritePvd(partial / "vtk" / "velocity.pvd", pvd);
}

// summary.json's content (timings_s.total: the time since t_start).
nlohmann::json MakeSummary(const VelocityOptions& o, const EtaInput& in, const SurfaceStage& surface,
                           const PotentialSolver& solver, const Timings& tm,
                           std::chrono::steady_clock::time_point t_start, const nlohmann::json& metrics) {
  nlohmann::json s;
  s["input"] = fs::absolute(o.eta_file).string();
  s["frames"] = {{"first", in.f0}, {"end", in.f1}, {"count", in.nt}, {"dt_s", in.dt}};
  s["grid"] = {{"nx", in.nx}, {"ny", in.ny}, {"dx_m", in.dx}, {"dy_m", in.dy},
               {"missing_fraction", double(in.missing) / in.eta.data.size()},
               {"eta_std_gap_fraction", double(in.std_gaps) / in.eta.data.size()}};
  s["surface"] = {{"theory", o.linear ? "linear" : "nonlinear"},
                  {"level", SurfaceLevelText(surface.options)},
                  {"time_derivative", ToString(surface.options.time_derivative)},
                  {"space_derivative", ToString(surface.options.space_derivative)},
                  {"time_integral_cutoff_hz", surface.velocity.cutoff_hz},
                  {"peak_frequency_hz", surface.velocity.peak_hz},
                  {"cutoff_rule", o.cutoff_hz > 0 ? "given (--cutoff-hz)" : "max(2 / T_record, 0.1 f_p)"},
                  {"filter", "H(f) = r^8 / (1 + r^8), r = f / f_c"}};
  const ResolvedBand& band = surface.band;
  s["band"] = {{"k_max_rad_m", band.k_max},
               {"f_max_hz", band.f_max_hz()},
               {"fraction", band.fraction},
               {"applied", o.anti_alias},
               {"variance_removed", surface.band_limit.variance_removed},
               {"rule", "k_max = min(fraction pi / max(dx, dy), k(omega_max)), omega_max = fraction pi / dt (deep "
                        "water); anti-alias filter: 3D DCT coefficients beyond |k| > k_max or omega > omega_max set to 0"},
               {"seconds", surface.band_limit_s}};
  s["denoise"] = {{"method", o.denoise}};
  const DenoiseReport& dn = surface.denoise;
  if (o.denoise != "off")
    s["denoise"].update({{"applied", dn.applied},
                         {"applied_rule", "noise sigma >= 0.05 std(eta) (auto) or always (on)"},
                         {"eta_std_m", dn.eta_std_m},
                         {"noise_sigma_m", dn.noise_sigma_m},
                         {"variance_removed", dn.variance_removed},
                         {"k_half_gain_rad_m", dn.k_half_gain_rad_m},
                         {"shell_fraction_kept", dn.shell_fraction_kept},
                         {"rule", "3D DCT, gain max(0, 1 - N/S) per (|k|, omega) bin; N(|k|) from the cells off the "
                                  "dispersion shell (lower quartile / 0.1015), else the |k| >= 0.75 k_Nyquist plateau"},
                         {"seconds", surface.denoise_s}});
  s["subsurface"] = {{"solver", solver.name()},
                     {"lambda", solver.lambda()},
                     {"lambda_rule", o.solver.lambda >= 0 ? "given (--lambda)" : "GCV"},
                     {"fit_level", o.solver.fit_level},
                     {"edge_mode", o.solver.edge_mode},
                     {"depths_m", o.depths}};
  if (!solver.Details().empty()) s["subsurface"]["network"] = solver.Details();
  s["settings"] = OptionsJson(VelocityOptionTable(), o);
  s["timings_s"] = {{"read", tm.read},          {"surface", tm.surface}, {"fit", tm.fit},
                    {"subsurface_and_write", tm.subsurface},
                    {"vtk", tm.vtk},            {"figures", tm.figures}, {"total", Seconds(t_start)}};
  s["threads"] = omp_get_max_threads();
  if (!metrics.is_null()) s["metrics"] = metrics;
  return s;
}

}  // namespace

nlohmann::json RunVelocity(const VelocityOptions& o) {
  VelocitySolverNames();  // every solver this build has, registered
  o.Check();
  const auto t_start = std::chrono::steady_clock::now();
  Timings tm;
  EtaInput in = ReadEta(o);
  tm.read = Seconds(t_start);

  const ResolvedBand band = ResolvedBandOf(in.dx, in.dy, in.dt);
  Truth truth;
  if (!o.truth.empty()) {
    truth = OpenTruth(o.truth, in.ny, in.nx, in.f1);
    truth.band = TruthBandJson(*truth.nc, truth.file, band, o.anti_alias);
  }

  auto t0 = std::chrono::steady_clock::now();
  const SurfaceStage surface = ComputeSurface(o, band, &in.eta);
  tm.surface = Seconds(t0);

  t0 = std::chrono::steady_clock::now();
  std::unique_ptr<PotentialSolver> solver = PotentialSolver::Create(o.solver);
  solver->Fit(surface.FitInput());
  tm.fit = Seconds(t0);

  nlohmann::json s;
  WriteFolderAtomically(o.out, "velocity", [&](const fs::path& partial) {
    if (o.vtk) fs::create_directories(partial / "vtk");
    if (o.figures > 0) fs::create_directories(partial / "figures");
    NetcdfWriter nc(partial / "velocity.nc");
    StartVelocityNc(nc, o, in, surface, *solver);
    std::optional<TruthMetrics> metrics;
    if (truth.nc) metrics.emplace(truth, o, in);
    WriteSubsurface(nc, partial, o, in, surface.velocity, *solver, metrics ? &*metrics : nullptr, &tm);
    nc.Close();
    s = MakeSummary(o, in, surface, *solver, tm, t_start, metrics ? metrics->ToJson() : nlohmann::json());
    WriteJson(partial / "summary.json", s);
  });
  return s;
}

namespace {

// The band line of FormatVelocitySummary ("" for a summary without `band`).
std::string FormatBand(const nlohmann::json& s) {
  if (!s.contains("band")) return "";
  const nlohmann::json& b = s["band"];
  char t[512];
  if (b["applied"].get<bool>())
    std::snprintf(t, sizeof t, "  band: |k| <= %.4g rad/m, f <= %.4g Hz (anti-alias filter on: %.3g%% of eta's variance "
                  "removed)\n", b["k_max_rad_m"].get<double>(), b["f_max_hz"].get<double>(),
                  100 * b["variance_removed"].get<double>());
  else
    std::snprintf(t, sizeof t, "  band: |k| <= %.4g rad/m, f <= %.4g Hz resolved; anti-alias filter off (every wave of "
                  "the record kept)\n", b["k_max_rad_m"].get<double>(), b["f_max_hz"].get<double>());
  return t;
}

// The metrics table of FormatVelocitySummary: the truth's band, one line per level, eta.
std::string FormatMetrics(const nlohmann::json& m) {
  char b[512];
  std::string out;
  if (m.contains("truth_band")) {
    const bool full = m["truth_band"] == "full";
    if (full || !m.contains("band_k_max_rad_m") || !m.contains("band_f_max_hz"))
      std::snprintf(b, sizeof b, "  truth: %s band", m["truth_band"].get<std::string>().c_str());
    else
      std::snprintf(b, sizeof b, "  truth: %s band, |k| <= %.4g rad/m, f <= %.4g Hz",
                    m["truth_band"].get<std::string>().c_str(), m["band_k_max_rad_m"].get<double>(),
                    m["band_f_max_hz"].get<double>());
    out += b;
    if (m.contains("unresolved_velocity_variance_fraction")) {
      std::snprintf(b, sizeof b, " (%.3g%% of the sea's surface-velocity variance outside it)",
                    100 * m["unresolved_velocity_variance_fraction"].get<double>());
      out += b;
    }
    out += m.value("band_mismatch", false) ? " -- not the band of this run (band_mismatch, see the warning)\n" : "\n";
  }
  std::snprintf(b, sizeof b, "  relative RMSE vs truth (all cells / >= %g m from the edges):\n",
                m["metrics_margin_m"].get<double>());
  out += b;
  if (m.contains("levels"))
    for (const auto& [name, l] : m["levels"].items()) {
      std::snprintf(b, sizeof b, "    %-9s U_x %.3f / %.3f   U_y %.3f / %.3f   U_z %.3f / %.3f\n", name.c_str(),
                    l["u"]["all"].get<double>(), l["u"]["interior"].get<double>(), l["v"]["all"].get<double>(),
                    l["v"]["interior"].get<double>(), l["w"]["all"].get<double>(), l["w"]["interior"].get<double>());
      out += b;
    }
  if (m.contains("eta")) {
    std::snprintf(b, sizeof b, "    %-9s eta %.3f / %.3f\n", "eta", m["eta"]["all"].get<double>(),
                  m["eta"]["interior"].get<double>());
    out += b;
  }
  return out;
}

}  // namespace

std::string FormatVelocitySummary(const nlohmann::json& s) {
  char b[512];
  std::string out;
  std::snprintf(b, sizeof b, "  frames %d (dt %.3g s), grid %d x %d (%.3g m)\n", s["frames"]["count"].get<int>(),
                s["frames"]["dt_s"].get<double>(), s["grid"]["nx"].get<int>(), s["grid"]["ny"].get<int>(),
                s["grid"]["dx_m"].get<double>());
  out += b;
  out += FormatBand(s);
  std::snprintf(b, sizeof b, "  surface: %s, d/dt %s, grad %s, time-integral cut-off %.4g Hz (f_p %.3g Hz)\n",
                s["surface"]["theory"].get<std::string>().c_str(), s["surface"]["time_derivative"].get<std::string>().c_str(),
                s["surface"]["space_derivative"].get<std::string>().c_str(),
                s["surface"]["time_integral_cutoff_hz"].get<double>(), s["surface"]["peak_frequency_hz"].get<double>());
  out += b;
  std::snprintf(b, sizeof b, "  subsurface: %s solver, lambda %.4g (%s), fit at z = %s\n",
                s["subsurface"]["solver"].get<std::string>().c_str(), s["subsurface"]["lambda"].get<double>(),
                s["subsurface"]["lambda_rule"].get<std::string>().c_str(),
                s["subsurface"]["fit_level"].get<std::string>() == "eta" ? "eta" : "0");
  out += b;
  std::snprintf(b, sizeof b, "  time: %.2f s total (surface %.2f s, fit %.2f s, subsurface + write %.2f s)\n",
                s["timings_s"]["total"].get<double>(), s["timings_s"]["surface"].get<double>(),
                s["timings_s"]["fit"].get<double>(), s["timings_s"]["subsurface_and_write"].get<double>());
  out += b;
  if (s.contains("metrics")) out += FormatMetrics(s["metrics"]);
  return out;
}

}  // namespace whvs
