// Resampling and preprocessing throughput at PixOOD's real sizes (2048x1024 frames, 37x37 position grids).
#include <benchmark/benchmark.h>

#include <random>

#include "backend/resample.h"
#include "stages/preprocess.h"

namespace pixood {
namespace {

std::vector<float> random_planes(size_t n) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<float> v(n);
  for (float& x : v) x = u(rng);
  return v;
}

// The per-frame image resize with the plan kept across frames.
void BM_BilinearAA_2048x1024_to_630x308(benchmark::State& state) {
  const std::vector<float> src = random_planes(3u * 1024 * 2048);
  std::vector<float> dst(3u * 308 * 630);
  Resampler r(ResampleMode::BilinearAA, {3, 1024, 2048}, 308, 630);
  for (auto _ : state) {
    r.run(src, dst);
    benchmark::DoNotOptimize(dst.data());
  }
}
BENCHMARK(BM_BilinearAA_2048x1024_to_630x308)->Unit(benchmark::kMillisecond)->UseRealTime();

// The same with the tables rebuilt every call (resize_bilinear_aa).
void BM_BilinearAA_2048x1024_to_630x308_Unplanned(benchmark::State& state) {
  const std::vector<float> src = random_planes(3u * 1024 * 2048);
  for (auto _ : state) benchmark::DoNotOptimize(resize_bilinear_aa(src, {3, 1024, 2048}, 308, 630));
}
BENCHMARK(BM_BilinearAA_2048x1024_to_630x308_Unplanned)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_Preprocess_2048x1024_Label640(benchmark::State& state) {
  Image img;
  img.width = 2048;
  img.height = 1024;
  img.planes = random_planes(3u * 1024 * 2048);
  const InputSize size = target_size(1024, 2048, 640, 14, Rounding::Paper);
  for (auto _ : state) benchmark::DoNotOptimize(preprocess(img, size));
}
BENCHMARK(BM_Preprocess_2048x1024_Label640)->Unit(benchmark::kMillisecond)->UseRealTime();

// DINOv2 position embeddings: [384, 37, 37] -> [384, 22, 45] by the +0.1 scale_factor path.
void BM_BicubicPosEmbed_37_to_22x45(benchmark::State& state) {
  const std::vector<float> src = random_planes(384u * 37 * 37);
  for (auto _ : state)
    benchmark::DoNotOptimize(resize_by_scale(ResampleMode::Bicubic, src, {384, 37, 37}, 22.1 / 37, 45.1 / 37));
}
BENCHMARK(BM_BicubicPosEmbed_37_to_22x45)->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace
}  // namespace pixood

BENCHMARK_MAIN();
