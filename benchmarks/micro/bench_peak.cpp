// The machine's arithmetic peak, measured: register-resident FMA chains (fp32, the widest vectors Highway
// dispatches to) on every OpenMP thread. Kernels quote their efficiency against this number.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "benchmarks/micro/bench_peak.cpp"
#include <hwy/foreach_target.h>  // must precede highway.h
#include <hwy/highway.h>

#include <benchmark/benchmark.h>
#include <omp.h>

HWY_BEFORE_NAMESPACE();
namespace pixood::bench {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// Returns the FLOPs done: 12 independent chains hide the FMA latency on every current core.
double FmaChains(int64_t iterations) {
  double flops = 0;
#pragma omp parallel reduction(+ : flops)
  {
    const hn::ScalableTag<float> d;
    // Distinct starting values: identical chains would let the compiler compute one and copy it (CSE), which
    // once made this "peak" 12x the FMAs actually issued per iteration / latency, i.e. too high.
    const float tid = static_cast<float>(omp_get_thread_num());
    auto a0 = hn::Set(d, 1.00f + tid), a1 = hn::Set(d, 1.01f + tid), a2 = hn::Set(d, 1.02f + tid),
         a3 = hn::Set(d, 1.03f + tid), a4 = hn::Set(d, 1.04f + tid), a5 = hn::Set(d, 1.05f + tid),
         a6 = hn::Set(d, 1.06f + tid), a7 = hn::Set(d, 1.07f + tid), a8 = hn::Set(d, 1.08f + tid),
         a9 = hn::Set(d, 1.09f + tid), a10 = hn::Set(d, 1.10f + tid), a11 = hn::Set(d, 1.11f + tid);
    const auto m = hn::Set(d, 0.999999f), c = hn::Set(d, 1e-7f);
    for (int64_t i = 0; i < iterations; ++i) {
      a0 = hn::MulAdd(a0, m, c); a1 = hn::MulAdd(a1, m, c); a2 = hn::MulAdd(a2, m, c); a3 = hn::MulAdd(a3, m, c);
      a4 = hn::MulAdd(a4, m, c); a5 = hn::MulAdd(a5, m, c); a6 = hn::MulAdd(a6, m, c); a7 = hn::MulAdd(a7, m, c);
      a8 = hn::MulAdd(a8, m, c); a9 = hn::MulAdd(a9, m, c); a10 = hn::MulAdd(a10, m, c); a11 = hn::MulAdd(a11, m, c);
    }
    const auto sum = hn::Add(hn::Add(hn::Add(a0, a1), hn::Add(a2, a3)),
                             hn::Add(hn::Add(hn::Add(a4, a5), hn::Add(a6, a7)), hn::Add(hn::Add(a8, a9), hn::Add(a10, a11))));
    benchmark::DoNotOptimize(hn::GetLane(sum));
    flops += 2.0 * 12.0 * static_cast<double>(hn::Lanes(d)) * static_cast<double>(iterations);
  }
  return flops;
}

const char* TargetNameImpl() { return hwy::TargetName(HWY_TARGET); }

}  // namespace HWY_NAMESPACE
}  // namespace pixood::bench
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pixood::bench {
HWY_EXPORT(FmaChains);
HWY_EXPORT(TargetNameImpl);

void fp32_fma_peak(benchmark::State& state) {
  double flops = 0;
  for (auto _ : state) flops += HWY_DYNAMIC_DISPATCH(FmaChains)(20'000'000);
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsRate);
  state.counters["threads"] = omp_get_max_threads();
  state.SetLabel(HWY_DYNAMIC_DISPATCH(TargetNameImpl)());
}
BENCHMARK(fp32_fma_peak)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace pixood::bench

BENCHMARK_MAIN();
#endif
