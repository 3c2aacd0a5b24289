// Velocity benchmark (whvs_bench_velocity): surface velocities (Eqs. 1-3) and the direct
// subsurface solve (Eqs. 4-5) for a 256 x 256 x 1024-frame record (dx 0.25 m, 4 Hz), with a
// baseline measured in the same run: one 3D real FFT of the same record (double precision,
// FFTW_ESTIMATE), the cheapest transform that touches every sample in the frequency domain.
// The direct solve of the whole record takes minutes on 2 cores, so it is timed on the first
// 64 frames (the cost per frame is the same for every frame) and extrapolated to 1024; the
// counter "extrapolated_1024_s" says so. The network solver (BM_NetworkSolve) trains on the whole
// record (timed in full) and evaluates 64 frames (extrapolated).
#include <benchmark/benchmark.h>
#include <fftw3.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
#include <memory>
#include <random>

#include "whvs/hydro/direct_solver.h"
#ifdef WHVS_HAVE_NETWORK_SOLVER
#include "whvs/hydro/network_solver.h"
#endif
#include "whvs/hydro/surface_velocity.h"

namespace {

using whvs::GridRecord;
constexpr int kN = 256, kT = 1024;

// Eight deep-water plane waves (directions and wavenumbers around a 0.35 Hz peak), built
// separably per frame.
const GridRecord& Record() {
  static const GridRecord rec = [] {
    GridRecord r(kT, kN, kN, 0.25, 0.25, 0.25);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> U(0, 1);
    struct W { double a, kx, ky, w, ph; };
    std::vector<W> waves;
    for (int i = 0; i < 8; ++i) {
      const double k = 0.3 + 0.6 * U(rng), th = 0.8 * (U(rng) - 0.5);
      waves.push_back({0.05 * U(rng) + 0.02, k * std::cos(th), k * std::sin(th), std::sqrt(9.81 * k), 6.28 * U(rng)});
    }
    std::vector<std::complex<double>> ex(kN), ey(kN);
    for (int t = 0; t < kT; ++t) {
      float* f = r.frame(t);
      std::fill(f, f + r.frame_size(), 0.f);
      for (const W& w : waves) {
        for (int i = 0; i < kN; ++i) ex[i] = std::polar(w.a, w.kx * i * 0.25 - w.w * t * 0.25 + w.ph);
        for (int j = 0; j < kN; ++j) ey[j] = std::polar(1.0, w.ky * j * 0.25);
        for (int j = 0; j < kN; ++j)
          for (int i = 0; i < kN; ++i) f[size_t(j) * kN + i] += float((ex[i] * ey[j]).real());
      }
    }
    return r;
  }();
  return rec;
}

void BM_Baseline3dFft(benchmark::State& state) {
  const GridRecord& r = Record();
  const size_t n = r.data.size();
  double* in = fftw_alloc_real(n);
  fftw_complex* out = fftw_alloc_complex(size_t(kT) * kN * (kN / 2 + 1));
  fftw_plan p = fftw_plan_dft_r2c_3d(kT, kN, kN, in, out, FFTW_ESTIMATE);
  for (auto _ : state) {
    state.PauseTiming();
    for (size_t i = 0; i < n; ++i) in[i] = r.data[i];
    state.ResumeTiming();
    fftw_execute(p);
    benchmark::DoNotOptimize(out[1][0]);
  }
  fftw_destroy_plan(p);
  fftw_free(in);
  fftw_free(out);
}

void Surface(benchmark::State& state, const char* scheme) {
  const GridRecord& r = Record();
  whvs::SurfaceVelocityOptions o;
  o.SetScheme(scheme);
  for (auto _ : state) {
    whvs::SurfaceVelocity s = whvs::ComputeSurfaceVelocity(r, o);
    benchmark::DoNotOptimize(s.uz.data[0]);
  }
  state.counters["frames_per_s"] = benchmark::Counter(double(kT) * state.iterations(), benchmark::Counter::kIsRate);
}
void BM_SurfaceVelocitySpectral(benchmark::State& state) { Surface(state, "spectral"); }
void BM_SurfaceVelocityPaper(benchmark::State& state) { Surface(state, "paper"); }

// Fit (GCV over 32 frames) + 64 frames at 3 depths (fit at z = eta, 3 iterations).
void BM_DirectSolve64Frames(benchmark::State& state) {
  static const whvs::SurfaceVelocity s = whvs::ComputeSurfaceVelocity(Record(), {});
  const int frames = 64;
  double per_frame = 0;
  for (auto _ : state) {
    auto solver = whvs::PotentialSolver::Create({});
    solver->Fit(s);
    std::vector<std::vector<float>> u(frames), v(frames), w(frames);
    const auto t0 = std::chrono::steady_clock::now();
#pragma omp parallel for schedule(dynamic, 1)
    for (int t = 0; t < frames; ++t) solver->EvaluateFrame(t, {-0.5, -1, -2}, &u[t], &v[t], &w[t]);
    per_frame = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / frames;
    benchmark::DoNotOptimize(w[0][0]);
  }
  state.counters["s_per_frame"] = per_frame;
  state.counters["extrapolated_1024_s"] = per_frame * kT;
}

// The network solver (builds with libtorch): Fit = GCV + the two spectral passes + training
// (defaults: z = eta, 150 + 3 x 40 epochs, 1 torch thread) over the whole 1024-frame record,
// timed in full; then 64 frames evaluated at 3 depths, extrapolated to 1024 like the direct solve.
void BM_NetworkSolve(benchmark::State& state) {
#ifdef WHVS_HAVE_NETWORK_SOLVER
  whvs::RegisterNetworkPotentialSolver();
#endif
  const std::vector<std::string> names = whvs::PotentialSolver::Names();
  if (std::find(names.begin(), names.end(), "network") == names.end()) {
    state.SkipWithError("this build has no libtorch (no network solver)");
    return;
  }
  static const whvs::SurfaceVelocity s = whvs::ComputeSurfaceVelocity(Record(), {});
  const int frames = 64;
  double fit = 0, per_frame = 0;
  whvs::PotentialSolverOptions o;
  o.solver = "network";
  for (auto _ : state) {
    auto solver = whvs::PotentialSolver::Create(o);
    auto t0 = std::chrono::steady_clock::now();
    solver->Fit(s);
    fit = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::vector<std::vector<float>> u(frames), v(frames), w(frames);
    t0 = std::chrono::steady_clock::now();
#pragma omp parallel for schedule(dynamic, 1)
    for (int t = 0; t < frames; ++t) solver->EvaluateFrame(t, {-0.5, -1, -2}, &u[t], &v[t], &w[t]);
    per_frame = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / frames;
    benchmark::DoNotOptimize(w[0][0]);
    state.counters["modes_kept"] = solver->Details()["modes_kept"].get<int>();
    state.counters["time_features"] = solver->Details()["time_features"].get<int>();
  }
  state.counters["fit_s"] = fit;
  state.counters["s_per_frame"] = per_frame;
  state.counters["extrapolated_1024_s"] = fit + per_frame * kT;
}

BENCHMARK(BM_Baseline3dFft)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_SurfaceVelocitySpectral)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_SurfaceVelocityPaper)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_DirectSolve64Frames)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_NetworkSolve)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
