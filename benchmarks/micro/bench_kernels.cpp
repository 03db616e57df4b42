// Backend kernels at ViT-S shapes (N = 991 tokens: DINOv2-S at 630×308), per backend and precision.
#include <benchmark/benchmark.h>

#include <vector>

#include "backend/backend.h"
#include "model/random_weights.h"

namespace pixood {
namespace {

void linear(benchmark::State& state, Precision precision, Epilogue::Kind kind) {
  const int64_t m = state.range(0), k = state.range(1), n = state.range(2);
  auto be = get_backend(BackendKind::Cpu);
  auto ctx = be->create_context();
  Tensor w = Tensor::from_f32({n, k}, normal_floats(static_cast<size_t>(n * k), 1));
  Tensor b = Tensor::from_f32({n}, normal_floats(static_cast<size_t>(n), 2));
  auto l = be->prepare_linear(w, b, precision);
  const auto x = normal_floats(static_cast<size_t>(m * k), 3);
  const auto gamma = normal_floats(static_cast<size_t>(n), 4);
  std::vector<float> y(static_cast<size_t>(m * n));
  const Epilogue e{kind, gamma.data()};
  for (auto _ : state) {
    be->linear(*ctx, *l, x.data(), m, y.data(), e);
    benchmark::DoNotOptimize(y.data());
  }
  state.counters["GFLOP/s"] = benchmark::Counter(2e-9 * static_cast<double>(m * k * n), benchmark::Counter::kIsIterationInvariantRate);
}

void attention(benchmark::State& state, Precision precision) {
  const int64_t n = state.range(0);
  const int heads = 6, d = 64;
  auto be = get_backend(BackendKind::Cpu);
  auto ctx = be->create_context();
  const auto qkv = normal_floats(static_cast<size_t>(n * 3 * heads * d), 5);
  std::vector<float> out(static_cast<size_t>(n * heads * d));
  const AttentionShape s{n, heads, d, nullptr, nullptr, 0, precision};
  for (auto _ : state) {
    be->attention(*ctx, qkv.data(), s, out.data());
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["GFLOP/s"] = benchmark::Counter(4e-9 * static_cast<double>(n * n * heads * d), benchmark::Counter::kIsIterationInvariantRate);
}

void layer_norm(benchmark::State& state) {
  const int64_t n = state.range(0), d = 384;
  auto be = get_backend(BackendKind::Cpu);
  auto ctx = be->create_context();
  const auto x = normal_floats(static_cast<size_t>(n * d), 6);
  const auto w = normal_floats(static_cast<size_t>(d), 7);
  std::vector<float> y(x.size());
  for (auto _ : state) {
    be->layer_norm(*ctx, {.x = x.data(), .rows = n, .dim = d, .weight = w.data(), .bias = w.data(), .eps = 1e-6f,
                          .y = y.data(), .y_stride = d});
    benchmark::DoNotOptimize(y.data());
  }
}

// 990 patches × 19 classes × 1000 prototypes × D 384: 14.4 GFLOP (docs/algorithm.md#work-per-frame).
void prototypes(benchmark::State& state, BackendKind backend_name, Precision precision) {
  const int64_t rows = state.range(0), classes = 19, k = 1000, dim = 384;
  auto be = get_backend(backend_name);
  auto ctx = be->create_context();
  std::vector<Tensor> protos;
  for (int64_t c = 0; c < classes; ++c) {
    protos.push_back(Tensor::from_f32({k, dim}, normal_floats(static_cast<size_t>(k * dim), static_cast<uint64_t>(c))));
  }
  auto pp = be->prepare_prototypes(protos, precision);
  const auto e = normal_floats(static_cast<size_t>(rows * dim), 99);
  std::vector<float> out(static_cast<size_t>(rows * classes));
  for (auto _ : state) {
    be->min_sq_distance(*ctx, *pp, {.e = e.data(), .rows = rows, .e_stride = dim, .out = out.data()});
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["GFLOP/s"] = benchmark::Counter(2e-9 * static_cast<double>(rows * classes * k * dim),
                                                 benchmark::Counter::kIsIterationInvariantRate);
}

#define PIXOOD_LINEAR_SHAPES ->Args({991, 384, 1152})->Args({991, 384, 384})->Args({991, 384, 1536})->Args({991, 1536, 384})
BENCHMARK_CAPTURE(linear, fp32, Precision::FP32, Epilogue::Kind::None) PIXOOD_LINEAR_SHAPES->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(linear, fp32_gelu, Precision::FP32, Epilogue::Kind::Gelu)->Args({991, 384, 1536})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(linear, fp32_residual, Precision::FP32, Epilogue::Kind::ScaledResidual)->Args({991, 1536, 384})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(linear, bf16, Precision::BF16, Epilogue::Kind::None) PIXOOD_LINEAR_SHAPES->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(linear, int8, Precision::INT8, Epilogue::Kind::None) PIXOOD_LINEAR_SHAPES->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(linear, int8_gelu, Precision::INT8, Epilogue::Kind::Gelu)->Args({991, 384, 1536})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(linear, int8_residual, Precision::INT8, Epilogue::Kind::ScaledResidual)->Args({991, 1536, 384})->UseRealTime()->Unit(benchmark::kMillisecond);
// The prototype stage's GEMM alone (990 × 384 · 384 × 19 000, oneDNN): the ceiling a fused kernel is judged by.
BENCHMARK_CAPTURE(linear, fp32_prototype_gemm, Precision::FP32, Epilogue::Kind::None)->Args({990, 384, 19000})->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(attention, fp32, Precision::FP32)->Arg(991)->Arg(805)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(attention, bf16, Precision::BF16)->Arg(991)->Arg(805)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(prototypes, cpu_fp32, BackendKind::Cpu, Precision::FP32)->Arg(990)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(prototypes, cpu_bf16, BackendKind::Cpu, Precision::BF16)->Arg(990)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(prototypes, cpu_int8, BackendKind::Cpu, Precision::INT8)->Arg(990)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(layer_norm)->Arg(991)->UseRealTime()->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace pixood

BENCHMARK_MAIN();
