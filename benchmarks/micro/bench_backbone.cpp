// Backbone forward at the paper's label-640 frame sizes, random ViT-S weights, CPU backend.
// Reports GFLOP/s from the analytic count (24·D² + 4·N·D per token per block + patch embed; docs/vit.md#work-counted).
#include <benchmark/benchmark.h>

#include <vector>

#include "model/random_weights.h"
#include "stages/backbone.h"

namespace pixood {
namespace {

double backbone_flops(const ArchConfig& a, const PatchGrid& g) {
  const double D = a.embed_dim, N = static_cast<double>(g.patches() + a.prefix_tokens());
  const double per_token_block = 2.0 * (3 * D * D + D * D + 2.0 * D * a.ffn_hidden) + 4.0 * N * D;
  return per_token_block * N * a.depth + 2.0 * static_cast<double>(g.patches()) * D * 3 * a.patch * a.patch;
}

void run(benchmark::State& state, const char* arch_name, int height, int width, Precision precision) {
  const ArchConfig& arch = find_arch(arch_name);
  const BackboneWeights w = map_weights(make_random_checkpoint(arch, CheckpointLayout::Original, 1), arch,
                                        CheckpointLayout::Original, "random");
  BackboneStage stage(w, get_backend(BackendKind::Cpu), precision);
  const PatchGrid g = stage.grid_for(height, width);
  std::vector<float> x(static_cast<size_t>(3 * height * width), 0.1f);
  std::vector<int> taps = {2, 5, 8, 11};
  std::vector<float> out(taps.size() * static_cast<size_t>(g.patches() * arch.embed_dim));
  stage.forward(x.data(), height, width, taps, out.data());
  for (auto _ : state) {
    stage.forward(x.data(), height, width, taps, out.data());
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["GFLOP/s"] = benchmark::Counter(backbone_flops(arch, g) * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

BENCHMARK_CAPTURE(run, dinov2_vits14_630x308_fp32, "dinov2_vits14", 308, 630, Precision::FP32)
    ->Unit(benchmark::kMillisecond)->MinTime(3.0)->UseRealTime();
BENCHMARK_CAPTURE(run, dinov3_vits16_640x320_fp32, "dinov3_vits16", 320, 640, Precision::FP32)
    ->Unit(benchmark::kMillisecond)->MinTime(3.0)->UseRealTime();
BENCHMARK_CAPTURE(run, dinov2_vits14_630x308_bf16, "dinov2_vits14", 308, 630, Precision::BF16)
    ->Unit(benchmark::kMillisecond)->MinTime(3.0)->UseRealTime();
BENCHMARK_CAPTURE(run, dinov3_vits16_640x320_bf16, "dinov3_vits16", 320, 640, Precision::BF16)
    ->Unit(benchmark::kMillisecond)->MinTime(3.0)->UseRealTime();
BENCHMARK_CAPTURE(run, dinov2_vits14_630x308_int8, "dinov2_vits14", 308, 630, Precision::INT8)
    ->Unit(benchmark::kMillisecond)->MinTime(3.0)->UseRealTime();
BENCHMARK_CAPTURE(run, dinov3_vits16_640x320_int8, "dinov3_vits16", 320, 640, Precision::INT8)
    ->Unit(benchmark::kMillisecond)->MinTime(3.0)->UseRealTime();

}  // namespace
}  // namespace pixood

BENCHMARK_MAIN();
