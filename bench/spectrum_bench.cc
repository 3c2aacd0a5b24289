// The 3D wavenumber-frequency spectrum of a 1024-frame 256 x 256 record (the `whvs spectrum`
// 3D path: mean removal, 3D Hann taper, transpose to (y, x, t), one in-place single-precision
// r2c FFT, and the pass that accumulates S(f), the dispersion shell and S(theta, f)), against
// baselines measured in the same run:
//   BM_Fftw3dR2c   one plain FFTW r2c 3D transform of the same array (planned once, outside
//                  the timing, FFTW_ESTIMATE as the spectrum uses)
//   BM_Memcpy      one memcpy of the record (268 MB): the memory-traffic floor
// Report the ratio BM_Spectrum3d / BM_Fftw3dR2c (and / BM_Memcpy) from one run.
#include <benchmark/benchmark.h>
#include <fftw3.h>

#include <cmath>
#include <cstring>
#include <random>

#include "whvs/waves/spectrum3d.h"

namespace {

constexpr int kT = 1024, kN = 256;

// A sum of a few plane waves and noise at 4 Hz on a 0.5 m grid (the content does not change
// the cost; it only has to be finite everywhere).
const whvs::EtaVolume& Record() {
  static const whvs::EtaVolume v = [] {
    whvs::EtaVolume r;
    r.source = "bench";
    r.nt = kT, r.ny = r.nx = kN, r.dt = 0.25, r.dx = r.dy = 0.5;
    for (int i = 0; i < kT; ++i) r.t.push_back(i * r.dt);
    for (int i = 0; i < kN; ++i) r.x.push_back(i * r.dx), r.y.push_back(i * r.dy);
    r.eta.resize(size_t(kT) * kN * kN);
    std::mt19937 rng(1);
    std::normal_distribution<float> noise(0, 0.01f);
    for (int it = 0; it < kT; ++it)
      for (int iy = 0; iy < kN; ++iy)
        for (int ix = 0; ix < kN; ++ix)
          r.eta[(size_t(it) * kN + iy) * kN + ix] =
              0.2f * std::cos(0.49f * r.x[ix] - 2.2f * r.t[it]) +
              0.1f * std::cos(0.3f * r.x[ix] + 0.6f * r.y[iy] - 2.6f * r.t[it]) + noise(rng);
    return r;
  }();
  return v;
}

void BM_Spectrum3d(benchmark::State& state) {
  const whvs::EtaVolume& v = Record();
  for (auto _ : state) {
    whvs::Spectrum3d s = whvs::WavenumberFrequencySpectrum(v);
    benchmark::DoNotOptimize(s.total);
  }
  state.SetBytesProcessed(int64_t(state.iterations()) * int64_t(v.eta.size() * sizeof(float)));
}

void BM_Fftw3dR2c(benchmark::State& state) {
  const whvs::EtaVolume& v = Record();
  const int nf = kT / 2 + 1;
  float* buf = fftwf_alloc_real(size_t(kN) * kN * 2 * nf);
  fftwf_plan plan = fftwf_plan_dft_r2c_3d(kN, kN, kT, buf, reinterpret_cast<fftwf_complex*>(buf), FFTW_ESTIMATE);
  for (auto _ : state) {
    state.PauseTiming();
    // Refill (the transform is in place): the record's values, one padded row of kT each
    // (the content, not its order, is what a baseline needs).
    for (size_t i = 0; i < size_t(kN) * kN; ++i) std::memcpy(buf + i * 2 * nf, v.eta.data() + i * kT, sizeof(float) * kT);
    state.ResumeTiming();
    fftwf_execute(plan);
    benchmark::DoNotOptimize(buf[1]);
  }
  fftwf_destroy_plan(plan);
  fftwf_free(buf);
  state.SetBytesProcessed(int64_t(state.iterations()) * int64_t(v.eta.size() * sizeof(float)));
}

void BM_Memcpy(benchmark::State& state) {
  const whvs::EtaVolume& v = Record();
  std::vector<float> dst(v.eta.size());
  for (auto _ : state) {
    std::memcpy(dst.data(), v.eta.data(), v.eta.size() * sizeof(float));
    benchmark::DoNotOptimize(dst.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(int64_t(state.iterations()) * int64_t(v.eta.size() * sizeof(float)));
}

BENCHMARK(BM_Memcpy)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_Fftw3dR2c)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_Spectrum3d)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace

BENCHMARK_MAIN();
