#include "whvs/pipeline/velocity.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/core/progress.h"
#include "whvs/core/version.h"
#include "whvs/io/image.h"
#include "whvs/io/netcdf.h"
#include "whvs/io/vtk.h"
#include "whvs/pipeline/velocity_figure.h"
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
  std::vector<int> depth_level;        // per requested depth, index or -1
  std::vector<uint8_t> valid;          // (y, x), 1 if no mask file
};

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
  WHVS_CHECK(denoise == "off" || denoise == "auto" || denoise == "on", "--denoise: expected auto, on or off, got '",
             denoise, "'");
  solver.Check();
  WHVS_CHECK(truth.empty() || fs::exists(truth), truth.string(), ": --truth not found");
  WHVS_CHECK(vtk_every >= 1, "--vtk-every: must be >= 1, got ", vtk_every);
  WHVS_CHECK(figures >= 0 && figures <= 100, "--figures: must be in [0, 100], got ", figures);
  WHVS_CHECK(metrics_margin >= 0, "--metrics-margin: must be >= 0 m, got ", metrics_margin);
}

nlohmann::json RunVelocity(const VelocityOptions& o) {
  VelocitySolverNames();  // every solver this build has, registered
  o.Check();
  const auto t_start = std::chrono::steady_clock::now();
  // --- read eta -------------------------------------------------------------------------
  NetcdfReader in(o.eta_file);
  for (const char* v : {"eta", "x", "y", "time"})
    WHVS_CHECK(in.HasVariable(v), o.eta_file.string(), ": no variable '", v, "' (expected eta(time, y, x), x, y, time)");
  const std::vector<size_t> shape = in.Shape("eta");
  WHVS_CHECK(shape.size() == 3, o.eta_file.string(), ": eta must be (time, y, x), got ", shape.size(), " dimensions");
  const std::vector<double> x = in.ReadDouble("x"), y = in.ReadDouble("y"), time_all = in.ReadDouble("time");
  WHVS_CHECK(x.size() == shape[2] && y.size() == shape[1] && time_all.size() == shape[0], o.eta_file.string(),
             ": eta (", shape[0], ", ", shape[1], ", ", shape[2], ") does not match time, y, x (", time_all.size(), ", ",
             y.size(), ", ", x.size(), ")");
  const auto [f0, f1] = ParseFrames(o.frames, int(shape[0]));
  const int nt = f1 - f0, ny = int(shape[1]), nx = int(shape[2]);
  WHVS_CHECK(nx >= 3 && ny >= 3, o.eta_file.string(), ": grid of ", nx, " x ", ny, " cells is too small (>= 3 x 3)");
  const double dx = Spacing(x, o.eta_file, "x"), dy = Spacing(y, o.eta_file, "y");
  const std::vector<double> time(time_all.begin() + f0, time_all.begin() + f1);
  const double dt = Spacing(time, o.eta_file, "time");
  GridRecord eta(nt, ny, nx, dt, dx, dy);
  eta.data = in.ReadSlabFloat("eta", {size_t(f0), 0, 0}, {size_t(nt), size_t(ny), size_t(nx)});
  size_t missing = 0;
  for (float& e : eta.data) {
    if (!std::isfinite(e) || std::abs(e) > 1e3) e = NAN;  // NaN, or a netCDF fill value
    missing += std::isnan(e);
  }
  WHVS_CHECK(missing < eta.data.size(), o.eta_file.string(), ": eta has no finite value in frames [", f0, ", ", f1, ")");
  const double t_read = Seconds(t_start);

  Truth truth;
  if (!o.truth.empty()) truth = OpenTruth(o.truth, ny, nx, f1);

  // --- surface velocities ------------------------------------------------------------------
  auto t0 = std::chrono::steady_clock::now();
  SurfaceVelocityOptions so;
  so.SetScheme(o.scheme);
  if (!o.time_derivative.empty()) so.time_derivative = ParseTimeDerivative(o.time_derivative, "--time-derivative");
  if (!o.space_derivative.empty()) so.space_derivative = ParseSpaceDerivative(o.space_derivative, "--space-derivative");
  so.cutoff_hz = o.cutoff_hz;
  so.nonlinear = !o.linear;
  DenoiseReport denoise;
  double t_denoise = 0;
  if (o.denoise != "off") {
    const auto td = std::chrono::steady_clock::now();
    DenoiseOptions dn;
    if (o.denoise == "on") dn.min_relative_noise = 0;
    denoise = DenoiseEta(&eta, dn);
    t_denoise = Seconds(td);
  }
  const SurfaceVelocity surface = ComputeSurfaceVelocity(eta, so);
  const double t_surface = Seconds(t0);

  // --- subsurface fit -------------------------------------------------------------------------
  t0 = std::chrono::steady_clock::now();
  std::unique_ptr<PotentialSolver> solver = PotentialSolver::Create(o.solver);
  solver->Fit(surface);
  const double t_fit = Seconds(t0);

  // --- outputs ------------------------------------------------------------------------------
  const int nz = int(o.depths.size());
  const size_t cells = size_t(nx) * ny;
  double t_subsurface = 0, t_vtk = 0, t_fig = 0;
  nlohmann::json metrics, s;
  WriteFolderAtomically(o.out, "velocity", [&](const fs::path& partial) {
    if (o.vtk) fs::create_directories(partial / "vtk");
    if (o.figures > 0) fs::create_directories(partial / "figures");
    NetcdfWriter nc(partial / "velocity.nc");
    nc.AddDimension("time", 0);
    nc.AddDimension("z", nz);
    nc.AddDimension("y", ny);
    nc.AddDimension("x", nx);
    nc.AddVariable("time", NcType::kDouble, {"time"});
    nc.SetAttribute("time", "units", "s");
    nc.SetAttribute("time", "long_name", "time (as in the input eta.nc)");
    nc.SetAttribute("time", "axis", "T");
    nc.AddVariable("z", NcType::kDouble, {"z"});
    nc.SetAttribute("z", "units", "m");
    nc.SetAttribute("z", "positive", "up");
    nc.SetAttribute("z", "axis", "Z");
    nc.SetAttribute("z", "long_name", "depth level, height above mean sea level (negative below)");
    nc.AddVariable("y", NcType::kDouble, {"y"});
    nc.SetAttribute("y", "units", "m");
    nc.SetAttribute("y", "axis", "Y");
    nc.SetAttribute("y", "long_name", "sea-frame Y");
    nc.AddVariable("x", NcType::kDouble, {"x"});
    nc.SetAttribute("x", "units", "m");
    nc.SetAttribute("x", "axis", "X");
    nc.SetAttribute("x", "long_name", "sea-frame X");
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
    nc.SetAttribute("", "time_derivative", ToString(so.time_derivative));
    nc.SetAttribute("", "space_derivative", ToString(so.space_derivative));
    nc.SetAttribute("", "time_integral_cutoff_hz", surface.cutoff_hz);
    nc.SetAttribute("", "solver", solver->name());
    nc.SetAttribute("", "lambda", solver->lambda());
    nc.SetAttribute("", "fit_level", o.solver.fit_level);
    nc.SetAttribute("", "sea_frame", "Z up, mean sea level Z = 0 (as the input)");
    nc.EndDefine();
    nc.Write("x", x);
    nc.Write("y", y);
    nc.Write("z", o.depths);
    nc.Write("time", time);
    nc.WriteSlab("u_s", {0, 0, 0}, {size_t(nt), size_t(ny), size_t(nx)}, surface.ux.data.data());
    nc.WriteSlab("v_s", {0, 0, 0}, {size_t(nt), size_t(ny), size_t(nx)}, surface.uy.data.data());
    nc.WriteSlab("w_s", {0, 0, 0}, {size_t(nt), size_t(ny), size_t(nx)}, surface.uz.data.data());

    // metrics setup
    std::vector<std::string> level_names = {"surface"};
    for (double z : o.depths) {
      char b[32];
      std::snprintf(b, sizeof b, "z=%g", z);
      level_names.push_back(b);
    }
    std::vector<std::array<Metric, 3>> m(nz + 1);
    std::vector<int> truth_level(nz + 1, -1);
    if (truth.nc) {
      truth_level[0] = truth.surface_level;
      for (int k = 0; k < nz; ++k)
        for (size_t l = 0; l < truth.z.size(); ++l)
          if (std::abs(truth.z[l] - o.depths[k]) < 1e-6) truth_level[k + 1] = int(l);
    }
    std::vector<uint8_t> interior(cells, 0);
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const double d = std::min({i * dx, (nx - 1 - i) * dx, j * dy, (ny - 1 - j) * dy});
        interior[size_t(j) * nx + i] = d >= o.metrics_margin - 1e-9;
      }
    auto accumulate = [&](int level, int c, const float* got, const std::vector<float>& want) {
      Metric& mm = m[level][c];
      for (size_t q = 0; q < cells; ++q) {
        if (!truth.valid[q] || !std::isfinite(got[q]) || !std::isfinite(want[q])) continue;
        const double e = double(got[q]) - want[q], r = double(want[q]) * want[q];
        mm.e2 += e * e, mm.r2 += r, ++mm.n;
        if (interior[q]) mm.e2i += e * e, mm.r2i += r;
      }
    };

    // figures: instants spread over the record; colour range from the surface U_z
    std::vector<int> fig_frames;
    for (int k = 0; k < std::min(o.figures, nt); ++k)
      fig_frames.push_back(o.figures == 1 ? nt / 2 : int(std::lround(double(k) * (nt - 1) / (std::min(o.figures, nt) - 1))));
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
    // contour step: eta's standard deviation rounded down to 1, 2 or 5 times a power of ten
    double eta_step = 0.1;
    if (eta_sd > 0) {
      const double p = std::pow(10.0, std::floor(std::log10(eta_sd))), r = eta_sd / p;
      eta_step = p * (r >= 5 ? 5 : r >= 2 ? 2 : 1);
    }

    std::vector<PvdEntry> pvd;
    const int threads = solver->thread_safe() ? std::max(1, omp_get_max_threads()) : 1;
    const int batch = 2 * threads;
    std::vector<std::vector<float>> bu(batch), bv(batch), bw(batch);
    Progress progress("velocity", nt, "frames");
    for (int b0 = 0; b0 < nt; b0 += batch) {
      const int b1 = std::min(nt, b0 + batch);
      auto ts = std::chrono::steady_clock::now();
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
      for (int t = b0; t < b1; ++t) solver->EvaluateFrame(t, o.depths, &bu[t - b0], &bv[t - b0], &bw[t - b0]);
      for (int t = b0; t < b1; ++t) {
        const std::vector<size_t> start{size_t(t), 0, 0, 0}, count{1, size_t(nz), size_t(ny), size_t(nx)};
        nc.WriteSlab("u", start, count, bu[t - b0].data());
        nc.WriteSlab("v", start, count, bv[t - b0].data());
        nc.WriteSlab("w", start, count, bw[t - b0].data());
      }
      t_subsurface += Seconds(ts);
      for (int t = b0; t < b1; ++t) {
        const std::vector<float>* fld[3] = {&bu[t - b0], &bv[t - b0], &bw[t - b0]};
        if (truth.nc) {
          const GridRecord* sf[3] = {&surface.ux, &surface.uy, &surface.uz};
          for (int level = 0; level <= nz; ++level) {
            if (truth_level[level] < 0) continue;
            for (int c = 0; c < 3; ++c) {
              const std::vector<float> want = truth.nc->ReadSlabFloat(
                  vol[c], {size_t(f0 + t), size_t(truth_level[level]), 0, 0}, {1, 1, size_t(ny), size_t(nx)});
              const float* got = level == 0 ? sf[c]->frame(t) : fld[c]->data() + size_t(level - 1) * cells;
              accumulate(level, c, got, want);
            }
          }
        }
        if (o.vtk && t % o.vtk_every == 0) {
          ts = std::chrono::steady_clock::now();
          // levels from the deepest up to the free surface, so that z grows with k
          std::vector<int> order(nz);
          for (int k = 0; k < nz; ++k) order[k] = k;
          std::sort(order.begin(), order.end(), [&](int a, int b) { return o.depths[a] < o.depths[b]; });
          const int nk = nz + 1;
          const size_t np = cells * nk;
          std::vector<float> pts(3 * np), vel(3 * np), speed(np), valid(np);
          for (int k = 0; k < nk; ++k)
            for (int j = 0; j < ny; ++j)
              for (int i = 0; i < nx; ++i) {
                const size_t q = size_t(j) * nx + i, p = size_t(k) * cells + q;
                const bool top = k == nz;
                const size_t src = top ? 0 : size_t(order[k]) * cells + q;
                const float zv = top ? surface.eta_filled.frame(t)[q] : float(o.depths[order[k]]);
                const float u = top ? surface.ux.frame(t)[q] : bu[t - b0][src];
                const float v = top ? surface.uy.frame(t)[q] : bv[t - b0][src];
                const float w = top ? surface.uz.frame(t)[q] : bw[t - b0][src];
                pts[3 * p] = float(x[i]), pts[3 * p + 1] = float(y[j]), pts[3 * p + 2] = zv;
                const bool ok = std::isfinite(u) && std::isfinite(v) && std::isfinite(w);
                // gaps: NaN (ParaView leaves NaN points out of contours and colours them with the NaN
                // colour; a 0 would look like still water), valid = 0
                vel[3 * p] = ok ? u : NAN, vel[3 * p + 1] = ok ? v : NAN, vel[3 * p + 2] = ok ? w : NAN;
                speed[p] = ok ? std::sqrt(u * u + v * v + w * w) : NAN;
                valid[p] = ok ? 1.f : 0.f;
              }
          char name[64];
          std::snprintf(name, sizeof name, "frame_%06d.vts", f0 + t);
          WriteVtsStructuredGrid(partial / "vtk" / name, nx, ny, nk, pts,
                                 {{"velocity", 3, std::move(vel)}, {"speed", 1, std::move(speed)}, {"valid", 1, std::move(valid)}});
          pvd.push_back({time[t], name});
          t_vtk += Seconds(ts);
        }
        if (std::find(fig_frames.begin(), fig_frames.end(), t) != fig_frames.end()) {
          ts = std::chrono::steady_clock::now();
          UzFigureInput fi;
          fi.nx = nx, fi.ny = ny, fi.x = x, fi.y = y;
          fi.uz.assign(surface.uz.frame(t), surface.uz.frame(t) + cells);
          fi.eta.assign(surface.eta_filled.frame(t), surface.eta_filled.frame(t) + cells);
          fi.uz_limit = uz_lim, fi.eta_step = eta_step, fi.time = time[t];
          char name[64];
          std::snprintf(name, sizeof name, "uz_over_eta_%06d.png", f0 + t);
          WriteUzFigure(partial / "figures" / name, fi);
          t_fig += Seconds(ts);
        }
      }
      progress.Advance(b1 - b0);
    }
    progress.Finish();
    if (o.vtk) WritePvd(partial / "vtk" / "velocity.pvd", pvd);
    nc.Close();
    if (truth.nc) {
      metrics["truth"] = fs::absolute(truth.file).string();
      metrics["definition"] =
          "relative RMSE sqrt(sum (a - a_true)^2 / sum a_true^2) over the selected frames; 'all': every cell in the truth "
          "footprint; 'interior': cells >= metrics_margin_m from the grid edges; surface against the truth's z = 0";
      metrics["metrics_margin_m"] = o.metrics_margin;
      for (int level = 0; level <= nz; ++level) {
        if (truth_level[level] < 0) continue;
        nlohmann::json l;
        const char* cn[3] = {"u", "v", "w"};
        for (int c = 0; c < 3; ++c) {
          l[cn[c]] = {{"all", m[level][c].Rel()}, {"interior", m[level][c].RelInterior()},
                      {"rms_truth", m[level][c].n ? std::sqrt(m[level][c].r2 / m[level][c].n) : 0.0}};
        }
        metrics["levels"][level_names[level]] = l;
      }
    }
  s["input"] = fs::absolute(o.eta_file).string();
  s["frames"] = {{"first", f0}, {"end", f1}, {"count", nt}, {"dt_s", dt}};
  s["grid"] = {{"nx", nx}, {"ny", ny}, {"dx_m", dx}, {"dy_m", dy}, {"missing_fraction", double(missing) / eta.data.size()}};
  s["surface"] = {{"theory", o.linear ? "linear" : "nonlinear"},
                  {"time_derivative", ToString(so.time_derivative)},
                  {"space_derivative", ToString(so.space_derivative)},
                  {"time_integral_cutoff_hz", surface.cutoff_hz},
                  {"peak_frequency_hz", surface.peak_hz},
                  {"cutoff_rule", o.cutoff_hz > 0 ? "given (--cutoff-hz)" : "max(2 / T_record, 0.1 f_p)"},
                  {"filter", "H(f) = r^8 / (1 + r^8), r = f / f_c"}};
  s["denoise"] = {{"method", o.denoise}};
  if (o.denoise != "off")
    s["denoise"].update({{"applied", denoise.applied},
                         {"applied_rule", "noise sigma >= 0.05 std(eta) (auto) or always (on)"},
                         {"eta_std_m", denoise.eta_std_m},
                         {"noise_sigma_m", denoise.noise_sigma_m},
                         {"variance_removed", denoise.variance_removed},
                         {"k_half_gain_rad_m", denoise.k_half_gain_rad_m},
                         {"rule", "3D DCT, gain max(0, 1 - N/S) per (|k|, omega) bin; N(|k|) from the cells off the "
                                  "dispersion shell (lower quartile / 0.1015), else the |k| >= 0.75 k_Nyquist plateau"},
                         {"seconds", t_denoise}});
  s["subsurface"] = {{"solver", solver->name()},
                     {"lambda", solver->lambda()},
                     {"lambda_rule", o.solver.lambda >= 0 ? "given (--lambda)" : "GCV"},
                     {"fit_level", o.solver.fit_level},
                     {"edge_mode", o.solver.edge_mode},
                     {"depths_m", o.depths}};
  if (!solver->Details().empty()) s["subsurface"]["network"] = solver->Details();
  s["timings_s"] = {{"read", t_read},          {"surface", t_surface}, {"fit", t_fit}, {"subsurface_and_write", t_subsurface},
                    {"vtk", t_vtk},            {"figures", t_fig},     {"total", Seconds(t_start)}};
  s["threads"] = omp_get_max_threads();
  if (!metrics.is_null()) s["metrics"] = metrics;
  WriteJson(partial / "summary.json", s);
  });
  return s;
}

std::string FormatVelocitySummary(const nlohmann::json& s) {
  char b[512];
  std::string out;
  std::snprintf(b, sizeof b, "  frames %d (dt %.3g s), grid %d x %d (%.3g m)\n", s["frames"]["count"].get<int>(),
                s["frames"]["dt_s"].get<double>(), s["grid"]["nx"].get<int>(), s["grid"]["ny"].get<int>(),
                s["grid"]["dx_m"].get<double>());
  out += b;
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
  if (s.contains("metrics")) {
    std::snprintf(b, sizeof b, "  relative RMSE vs truth (all cells / >= %g m from the edges):\n",
                  s["metrics"]["metrics_margin_m"].get<double>());
    out += b;
    for (const auto& [name, l] : s["metrics"]["levels"].items()) {
      std::snprintf(b, sizeof b, "    %-9s U_x %.3f / %.3f   U_y %.3f / %.3f   U_z %.3f / %.3f\n", name.c_str(),
                    l["u"]["all"].get<double>(), l["u"]["interior"].get<double>(), l["v"]["all"].get<double>(),
                    l["v"]["interior"].get<double>(), l["w"]["all"].get<double>(), l["w"]["interior"].get<double>());
      out += b;
    }
  }
  return out;
}

}  // namespace whvs
