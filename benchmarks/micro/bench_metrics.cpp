// Evaluation metrics throughput on 2048x1024 frames: float16 histogram accumulation, SMIYC bins, segment metrics.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "eval/pixel_metrics.h"
#include "eval/segment_metrics.h"

namespace {

constexpr int64_t kH = 1024, kW = 2048, kPixels = kH * kW;

struct Frame {
  std::vector<float> scores;
  std::vector<uint8_t> labels;
};

// Smooth-ish scores in [0, 1] with 5 % positives and 10 % void; `zeros` of the scores are exactly 0 (hot bins).
const Frame& frame(double zeros) {
  static std::vector<std::pair<double, Frame>> cache;
  for (const auto& [z, f] : cache)
    if (z == zeros) return f;
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  Frame f;
  f.scores.resize(kPixels);
  f.labels.resize(kPixels);
  for (int64_t i = 0; i < kPixels; ++i) {
    const float r = u(rng);
    f.labels[i] = r < 0.05f ? 1 : r < 0.15f ? 255 : 0;
    f.scores[i] = u(rng) < zeros ? 0.0f : std::pow(u(rng), f.labels[i] == 1 ? 0.3f : 3.0f);
  }
  cache.emplace_back(zeros, std::move(f));
  return cache.back().second;
}

void exact_accumulate(benchmark::State& state) {
  const Frame& f = frame(static_cast<double>(state.range(0)) / 100);
  pixood::eval::PixelAccumulator acc;
  for (auto _ : state) acc.add_frame(f.scores, f.labels);
  benchmark::DoNotOptimize(acc.positives());
  state.SetItemsProcessed(state.iterations() * kPixels);
}
BENCHMARK(exact_accumulate)->Arg(0)->Arg(90)->ArgName("zeros_pct")->Unit(benchmark::kMillisecond);

void scalar_kernel(benchmark::State& state) {
  const Frame& f = frame(0);
  std::vector<uint32_t> hist(2 * pixood::eval::PixelAccumulator::kBins + 1);
  for (auto _ : state) pixood::eval::detail::count_pixels(f.scores.data(), f.labels.data(), kPixels, hist.data(), true);
  benchmark::DoNotOptimize(hist.data());
  state.SetItemsProcessed(state.iterations() * kPixels);
}
BENCHMARK(scalar_kernel)->Unit(benchmark::kMillisecond);

void smiyc_accumulate(benchmark::State& state) {
  const Frame& f = frame(0);
  for (auto _ : state) {
    pixood::eval::PixelAccumulator acc(true);
    acc.add_frame(f.scores, f.labels);
    benchmark::DoNotOptimize(acc.frames());
  }
  state.SetItemsProcessed(state.iterations() * kPixels);
}
BENCHMARK(smiyc_accumulate)->Unit(benchmark::kMillisecond);

void curve_metrics(benchmark::State& state) {
  const Frame& f = frame(0);
  pixood::eval::PixelAccumulator acc(true);
  for (int i = 0; i < 8; ++i) acc.add_frame(f.scores, f.labels);
  const auto compat = static_cast<pixood::eval::Compat>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(acc.metrics(compat).ap);
}
BENCHMARK(curve_metrics)->DenseRange(0, 2)->ArgName("compat")->Unit(benchmark::kMillisecond);

void segment_frame(benchmark::State& state) {
  // Blobs: GT discs, predictions as shifted discs plus noise.
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<float> scores(kPixels);
  std::vector<uint8_t> labels(kPixels, 0);
  for (auto& s : scores) s = 0.4f * u(rng);
  for (int b = 0; b < 40; ++b) {
    const float cy = u(rng) * kH, cx = u(rng) * kW, r = 10 + 60 * u(rng), dy = 20 * u(rng), dx = 20 * u(rng);
    for (int64_t y = 0; y < kH; ++y)
      for (int64_t x = 0; x < kW; ++x) {
        const float gy = y - cy, gx = x - cx, py = gy - dy, px = gx - dx;
        if (gy * gy + gx * gx <= r * r) labels[y * kW + x] = 1;
        if (py * py + px * px <= r * r) scores[y * kW + x] = 0.5f + 0.5f * u(rng);
      }
  }
  for (int64_t i = 0; i < kW * 100; ++i) labels[i] = 255;
  const auto config = pixood::eval::SegmentConfig::anomaly_track(0.5);
  for (auto _ : state) benchmark::DoNotOptimize(pixood::eval::evaluate_segments(scores, labels, kH, kW, config));
  state.SetItemsProcessed(state.iterations() * kPixels);
}
BENCHMARK(segment_frame)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
