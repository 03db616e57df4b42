// N-P scoring at C = 19: 990 patches (ViT-S/14 at 630 x 308) and 48 510 (eval_scale_factor 7), each variant fast
// and reference, plus the 2000^2 table build and its compaction.
#include <benchmark/benchmark.h>

#include <memory>
#include <vector>

#include "backend/scoring.h"
#include "model/np_params.h"
#include "model/np_synthetic.h"

namespace pixood {
namespace {

constexpr int kClasses = 19;
constexpr int64_t kFitRows = 40000;

const NpTrainingData& data() {
  static const NpTrainingData d = make_synthetic_np_training(kClasses, 5000, 2024);
  return d;
}

// Synthetic realistic classes fitted on the original's 2000 x 2000 grid, tables compacted at 1e-6 (as a model file
// stores them); full_tables keeps the 4e6-point tables, like the original (and
// benchmarks/scripts/peers/scoring_scipy.py).
const NpParams& model(bool full_tables) {
  static std::unique_ptr<NpParams> compact, full;
  std::unique_ptr<NpParams>& m = full_tables ? full : compact;
  if (!m) {
    const NpTrainingData& d = data();
    m = std::make_unique<NpParams>(fit_np_model(d.logits.data(), d.sims.data(), d.labels.data(), kFitRows, kClasses, 1,
                                               2000, std::nullopt, full_tables ? 0.0 : 1e-6));
  }
  return *m;
}

// Held-out patches (rows after the fit rows), the first `patches` of them.
const float* inputs(bool sims, int64_t patches) {
  const NpTrainingData& d = data();
  if (kFitRows + patches > d.n) return nullptr;
  return (sims ? d.sims.data() : d.logits.data()) + kFitRows * kClasses;
}

void score(benchmark::State& state, Scoring v, bool reference, bool full_tables) {
  const int64_t patches = state.range(0);
  const NpParams& m = model(full_tables);
  const NpScorer scorer(m);
  const float* l = inputs(false, patches);
  const float* s = inputs(true, patches);
  if (!l) {
    state.SkipWithError("not enough held-out patches");
    return;
  }
  std::vector<float> out(static_cast<size_t>(patches * kClasses));
  for (auto _ : state) {
    if (reference) {
      score_reference(m, v, l, s, patches, out.data());
    } else {
      scorer.score(v, l, s, patches, out.data());
    }
    benchmark::DoNotOptimize(out.data());
  }
  size_t points = 0;
  for (const CalibrationTable& t : m.tables) points += t.x.size();
  state.counters["table_points_per_class"] = static_cast<double>(points) / kClasses;
  state.counters["Mscores/s"] =
      benchmark::Counter(1e-6 * static_cast<double>(patches * kClasses), benchmark::Counter::kIsIterationInvariantRate);
}

void build_table(benchmark::State& state) {
  const NpParams& m = model(false);
  for (auto _ : state) {
    CalibrationTable t = build_calibration_table(m.classes[0], m.ood, m.lut.logit_max - 5, 2000);
    benchmark::DoNotOptimize(t.x.data());
  }
}

void compact(benchmark::State& state) {
  const NpParams& m = model(false);
  const CalibrationTable full = build_calibration_table(m.classes[0], m.ood, m.lut.logit_max - 5, 2000);
  size_t kept = 0;
  for (auto _ : state) {
    CalibrationTable t = compact_table(full, 1e-6);
    kept = t.x.size();
    benchmark::DoNotOptimize(t.x.data());
  }
  state.counters["full_points"] = static_cast<double>(full.x.size());
  state.counters["kept_points"] = static_cast<double>(kept);
}

#define PIXOOD_PATCHES ->Arg(990)->Arg(48510)->UseRealTime()->Unit(benchmark::kMillisecond)
BENCHMARK_CAPTURE(score, baseline, Scoring::Baseline, false, false) PIXOOD_PATCHES;
BENCHMARK_CAPTURE(score, exact, Scoring::Exact, false, false) PIXOOD_PATCHES;
BENCHMARK_CAPTURE(score, lut, Scoring::Lut, false, false) PIXOOD_PATCHES;
BENCHMARK_CAPTURE(score, baseline_reference, Scoring::Baseline, true, false) PIXOOD_PATCHES;
BENCHMARK_CAPTURE(score, exact_reference, Scoring::Exact, true, false) PIXOOD_PATCHES;
BENCHMARK_CAPTURE(score, lut_reference, Scoring::Lut, true, false) PIXOOD_PATCHES;
BENCHMARK_CAPTURE(score, baseline_full, Scoring::Baseline, false, true) PIXOOD_PATCHES;
BENCHMARK(build_table)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(compact)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace pixood

BENCHMARK_MAIN();
