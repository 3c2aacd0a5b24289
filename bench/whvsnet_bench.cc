// WHVS-Net forward-pass benchmark at the paper's reconstruction region, 1632x1280, batch 1,
// grayscale, fp32 CPU, with RANDOMLY INITIALISED weights (the cost does not depend on the
// weight values). BM_StripStages, BM_LocalCorrelation and BM_Conv3x3Precision time what
// `whvs reconstruct --method whvs` runs: 256-row strips, the refinement's kernels, bf16. torch::InferenceMode, channels_last for the
// convolutions, at::set_num_threads(WHVS_THREADS or 2).
//
// glibc's allocator is tuned as `whvs` tunes it (core/memory.h: freed buffers reused, not
// page-faulted anew). The context lines name the CPU's SIMD and the ISA limits of the run: to
// time the kernels of an AVX2-only CPU on an AVX-512 one,
//   ATEN_CPU_CAPABILITY=avx2 DNNL_MAX_CPU_ISA=AVX2 build/bench/whvs_bench_whvsnet
// (frame-level figures as ratios to the plane-prior SGBM: bench/whvsnet-speed.sh).
// Each benchmark runs one untimed warm-up call, then fixed iterations; peak_rss_MB is the
// process's peak resident size so far (cumulative over the benchmarks run before).
#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <string>

#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include "whvs/core/memory.h"
#include "whvs/model/attention.h"
#include "whvs/model/correlation.h"
#include "whvs/model/decoder.h"
#include "whvs/model/encoders.h"
#include "whvs/model/precision.h"
#include "whvs/model/refine.h"
#include "whvs/model/whvs_net.h"

namespace {

using namespace whvs::model;

constexpr int64_t kH = 1280, kW = 1632;

bool CpuHas(const char* feature) {
#if defined(__x86_64__) && defined(__GNUC__)
  __builtin_cpu_init();
  if (std::string(feature) == "avx2") return __builtin_cpu_supports("avx2");
  if (std::string(feature) == "avx512f") return __builtin_cpu_supports("avx512f");
  if (std::string(feature) == "avx512bf16") return __builtin_cpu_supports("avx512bf16");
#endif
  (void)feature;
  return false;
}

void Setup() {
  static bool done = false;
  if (done) return;
  whvs::TuneAllocatorForLargeBuffers();
  const char* t = std::getenv("WHVS_THREADS");
  at::set_num_threads(t ? std::atoi(t) : 2);
  torch::manual_seed(0);
  done = true;
}

double PeakRssMb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}

WhvsNetOptions VariantOptions(int variant) {
  WhvsNetOptions o;
  switch (variant) {
    case 0: break;  // default: linear attention at 1/8, exact at 1/16, 1/32, D_a = 32
    case 1: o.attention_kind_eighth(AttentionKind::kExact); break;  // exact global everywhere
    case 2: o.use_attention(false); break;                         // Table 3 w/o attn.+ref.
    case 3: o.channels_last(false); break;                          // default, NCHW
  }
  return o;
}

const char* VariantName(int v) {
  static const char* names[] = {"default(linear@1/8,exact@1/16,1/32,Da=32)", "exact_global_all_scales(Da=32)",
                                "no_attention_no_reference", "default_NCHW"};
  return names[v];
}

void BM_WhvsNetForward(benchmark::State& state) {
  Setup();
  const int v = static_cast<int>(state.range(0));
  state.SetLabel(VariantName(v));
  WhvsNet net(VariantOptions(v));
  net->eval();
  torch::InferenceMode im;
  auto left = torch::rand({1, 1, kH, kW}) * 2 - 1, right = torch::rand({1, 1, kH, kW}) * 2 - 1;
  auto ext = torch::zeros({1, 12});
  benchmark::DoNotOptimize(net(left, right, ext).disparity);  // warm-up
  for (auto _ : state) benchmark::DoNotOptimize(net(left, right, ext).disparity);
  state.counters["params_M"] = CountParameters(*net) / 1e6;
  state.counters["peak_rss_MB"] = PeakRssMb();
}
BENCHMARK(BM_WhvsNetForward)->DenseRange(0, 3)->Iterations(2)->Unit(benchmark::kMillisecond);

// The parts of the default forward at full size: shared encoder on the pair, reference
// encoder, correlation at 1/8.
void BM_SharedEncoderPair(benchmark::State& state) {
  Setup();
  SharedEncoder enc;
  torch::InferenceMode im;
  auto pair = (torch::rand({2, 1, kH, kW}) * 2 - 1).contiguous(torch::MemoryFormat::ChannelsLast);
  benchmark::DoNotOptimize(enc(pair));
  for (auto _ : state) benchmark::DoNotOptimize(enc(pair));
  state.counters["peak_rss_MB"] = PeakRssMb();
}
BENCHMARK(BM_SharedEncoderPair)->Iterations(3)->Unit(benchmark::kMillisecond);

void BM_ReferenceEncoder(benchmark::State& state) {
  Setup();
  ReferenceEncoder enc;
  torch::InferenceMode im;
  auto left = (torch::rand({1, 1, kH, kW}) * 2 - 1).contiguous(torch::MemoryFormat::ChannelsLast);
  benchmark::DoNotOptimize(enc(left));
  for (auto _ : state) benchmark::DoNotOptimize(enc(left));
}
BENCHMARK(BM_ReferenceEncoder)->Iterations(3)->Unit(benchmark::kMillisecond);

void BM_Correlation8(benchmark::State& state) {
  Setup();
  Correlation corr;
  torch::InferenceMode im;
  auto fl = torch::randn({1, 128, kH / 8, kW / 8}), fr = torch::randn({1, 128, kH / 8, kW / 8});
  benchmark::DoNotOptimize(corr(fl, fr).disparity);
  for (auto _ : state) benchmark::DoNotOptimize(corr(fl, fr).disparity);
}
BENCHMARK(BM_Correlation8)->Iterations(3)->Unit(benchmark::kMillisecond);

// Decoder at full size (3 scales, default widths) including convex upsampling x8.
// Arg: 1 = channels_last context, 0 = NCHW.
void BM_Decoder(benchmark::State& state) {
  Setup();
  Decoder dec;
  torch::InferenceMode im;
  const auto fmt = state.range(0) ? torch::MemoryFormat::ChannelsLast : torch::MemoryFormat::Contiguous;
  std::vector<torch::Tensor> ctx, ds, dm;
  const std::vector<int64_t> ch{96, 128, 160};
  for (int s = 0; s < 3; ++s) {
    const int64_t h = kH / (8 << s), w = kW / (8 << s);
    ctx.push_back(torch::randn({1, ch[s], h, w}).contiguous(fmt));
    ds.push_back(torch::rand({1, 1, h, w}) * 20);
    dm.push_back(torch::rand({1, 1, h, w}) * 20);
  }
  benchmark::DoNotOptimize(dec(ctx, ds, dm).full);
  for (auto _ : state) benchmark::DoNotOptimize(dec(ctx, ds, dm).full);
}
BENCHMARK(BM_Decoder)->Arg(1)->Arg(0)->Iterations(3)->Unit(benchmark::kMillisecond);

// Attention alone (projections from a 96-channel F'_s included) at 1/8 (N = 160 x 204 =
// 32,640 tokens) and 1/16 (N = 8,160). Args: {scale divisor, D_a, kind (0 exact, 1 linear)}.
void BM_Attention(benchmark::State& state) {
  Setup();
  const int64_t div = state.range(0), da = state.range(1);
  const auto kind = static_cast<AttentionKind>(state.range(2));
  Attention attn(AttentionOptions(96).key_dim(da).block_size(512).kind(kind));
  torch::InferenceMode im;
  auto ref = torch::randn({1, 96, kH / div, kW / div}), v = torch::randn({1, 1, kH / div, kW / div});
  benchmark::DoNotOptimize(attn(ref, v));
  for (auto _ : state) benchmark::DoNotOptimize(attn(ref, v));
  state.counters["tokens"] = static_cast<double>((kH / div) * (kW / div));
  state.counters["peak_rss_MB"] = PeakRssMb();
}
BENCHMARK(BM_Attention)
    ->Args({8, 32, 0})
    ->Args({8, 64, 0})
    ->Args({8, 128, 0})
    ->Args({8, 32, 1})
    ->Args({16, 32, 0})
    ->Args({32, 32, 0})
    ->Iterations(2)
    ->Unit(benchmark::kMillisecond);

// One inference strip (256 x 1632, the reconstruct default) through the default network with
// the 1/4 refinement, stage by stage: where the per-frame time goes. A 1632x1280 region takes
// 7 such strips at the default overlap of 64 rows (starts 0, 192, ..., 960 and 1024).
// Counters: ms per stage, mean over the iterations. Arg: 0 = float32, 1 = bfloat16
// convolutions (model/precision.h, `whvs reconstruct --precision bf16`).
void BM_StripStages(benchmark::State& state) {
  Setup();
  const bool bf16 = state.range(0) == 1;
  state.SetLabel(bf16 ? "bfloat16" : "float32");
  WhvsNetOptions o;
  WhvsNet net(o);
  net->eval();
  UseChannelsLast(*net);  // as WhvsEstimator does
  net->set_max_disparity(192);
  torch::InferenceMode im;
  const int64_t h = 256;
  auto left = torch::rand({1, 1, h, kW}) * 2 - 1, right = torch::rand({1, 1, h, kW}) * 2 - 1;
  auto ext = torch::zeros({1, 12});
  const auto fmt = torch::MemoryFormat::ChannelsLast;
  std::vector<double> ms(7, 0.0);
  auto clock = [] { return std::chrono::steady_clock::now(); };
  auto lap = [&](int i, std::chrono::steady_clock::time_point& t) {
    const auto n = clock();
    ms[i] += std::chrono::duration<double, std::milli>(n - t).count();
    t = n;
  };
  {
    BFloat16Autocast autocast(bf16);
    benchmark::DoNotOptimize(net(left, right, ext).disparity);  // warm-up
  }
  for (auto _ : state) {
    BFloat16Autocast autocast(bf16);
    auto t = clock();
    auto feats = net->film(net->encoder(torch::cat({left, right}, 0).contiguous(fmt)), torch::cat({ext, ext}, 0));
    lap(0, t);
    auto ref = net->reference(left.contiguous(fmt));
    lap(1, t);
    auto fl = feats.narrow(0, 0, 1), fr = feats.narrow(0, 1, 1);
    std::vector<torch::Tensor> dm, ds, ctx;
    for (int64_t s = 0; s < o.num_scales(); ++s) {
      auto fls = s == 0 ? fl : torch::nn::functional::avg_pool2d(fl, torch::nn::functional::AvgPool2dFuncOptions(1 << s));
      auto frs = s == 0 ? fr : torch::nn::functional::avg_pool2d(fr, torch::nn::functional::AvgPool2dFuncOptions(1 << s));
      dm.push_back(net->correlation[s](fls, frs).disparity);
    }
    lap(2, t);
    for (int64_t s = 0; s < o.num_scales(); ++s) {
      ds.push_back(net->attention[s](ref[s], dm[s]));
      ctx.push_back(ref[s]);
    }
    lap(3, t);
    auto dec = net->decoder(ctx, ds, dm);
    lap(4, t);
    auto r = net->refine(left.contiguous(), right.contiguous(), dec.per_scale[0]);
    benchmark::DoNotOptimize(r.full);
    lap(5, t);
  }
  const double n = static_cast<double>(state.iterations());
  const char* names[] = {"encoder_film_ms", "reference_ms", "correlation_ms", "attention_ms", "decoder_ms", "refine_ms"};
  for (int i = 0; i < 6; ++i) state.counters[names[i]] = ms[i] / n;
}
BENCHMARK(BM_StripStages)->Arg(0)->Arg(1)->Iterations(3)->Unit(benchmark::kMillisecond);

// The refinement's local correlation at 1/4 of a strip (32 channels, 64 x 408, radius 4):
// Arg 0 = the differentiable nine-warp form (training), 1 = the one-pass inference kernel.
void BM_LocalCorrelation(benchmark::State& state) {
  Setup();
  torch::InferenceMode im;
  auto fl = torch::randn({1, 32, 64, 408}), fr = torch::randn({1, 32, 64, 408});
  auto d = torch::rand({1, 1, 64, 408}) * 20;
  const bool fast = state.range(0) == 1;
  state.SetLabel(fast ? "one-pass kernel" : "nine bilinear warps");
  auto run = [&] { return fast ? LocalCorrelation(fl, fr, d, 4) : LocalCorrelationGeneric(fl, fr, d, 4); };
  benchmark::DoNotOptimize(run());
  for (auto _ : state) benchmark::DoNotOptimize(run());
}
BENCHMARK(BM_LocalCorrelation)->Arg(0)->Arg(1)->Iterations(5)->Unit(benchmark::kMillisecond);

// One 3x3 convolution of the refinement's size (64 -> 128 channels at 64 x 408, channels_last
// input and weights): Arg 0 = float32, 1 = bfloat16 under BFloat16Autocast.
void BM_Conv3x3Precision(benchmark::State& state) {
  Setup();
  torch::InferenceMode im;
  torch::nn::Conv2d conv(torch::nn::Conv2dOptions(64, 128, 3).padding(1));
  UseChannelsLast(*conv);
  auto x = torch::randn({1, 64, 64, 408}).contiguous(torch::MemoryFormat::ChannelsLast);
  const bool bf16 = state.range(0) == 1;
  state.SetLabel(bf16 ? "bfloat16" : "float32");
  BFloat16Autocast autocast(bf16);
  benchmark::DoNotOptimize(conv(x));
  for (auto _ : state) benchmark::DoNotOptimize(conv(x));
}
BENCHMARK(BM_Conv3x3Precision)->Arg(0)->Arg(1)->Iterations(10)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  const auto env = [](const char* name) { const char* v = std::getenv(name); return std::string(v ? v : "unset"); };
  benchmark::AddCustomContext("cpu_simd", std::string("avx2 ") + (CpuHas("avx2") ? "yes" : "no") + ", avx512f " +
                                              (CpuHas("avx512f") ? "yes" : "no") + ", avx512_bf16 " +
                                              (CpuHas("avx512bf16") ? "yes" : "no"));
  benchmark::AddCustomContext("ATEN_CPU_CAPABILITY", env("ATEN_CPU_CAPABILITY"));
  benchmark::AddCustomContext("DNNL_MAX_CPU_ISA", env("DNNL_MAX_CPU_ISA"));
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
