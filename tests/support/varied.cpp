// The varied test model and the vacuity guard.
#include "support/varied.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <vector>

#include <fmt/format.h>

#include "bench/baseline.h"
#include "pixood/detector.h"
#include "support/test_support.h"

namespace pixood::test {

::testing::AssertionResult varied(std::span<const float> values, const Spread& spread) {
  if (values.empty()) return ::testing::AssertionFailure() << "vacuous comparison: no values";
  std::vector<float> v(values.begin(), values.end());
  std::sort(v.begin(), v.end());
  const size_t distinct = static_cast<size_t>(std::unique(v.begin(), v.end()) - v.begin());
  const float lo = v.front(), hi = v[distinct - 1];
  size_t extreme = 0;
  for (float x : values) extreme += x == lo || x == hi ? 1 : 0;
  const double share = static_cast<double>(extreme) / static_cast<double>(values.size());
  const double span = static_cast<double>(hi) - static_cast<double>(lo);
  if (std::isfinite(span) && span >= spread.min_span && distinct >= spread.min_distinct &&
      share <= spread.max_extreme_share)
    return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << "vacuous comparison: " << values.size() << " values span [" << lo << ", " << hi << "] (" << span
         << ", need >= " << spread.min_span << ") with " << distinct << " distinct (need >= " << spread.min_distinct
         << "), " << 100 * share << " % at an extreme (at most " << 100 * spread.max_extreme_share
         << " %): constant or saturated outputs agree whatever the code does";
}

::testing::AssertionResult varied_labels(std::span<const uint8_t> labels, int min_labels, double min_share) {
  std::map<int, size_t> count;
  for (uint8_t l : labels) ++count[l];
  int big = 0;
  for (const auto& [label, n] : count)
    big += static_cast<double>(n) >= min_share * static_cast<double>(labels.size()) ? 1 : 0;
  if (!labels.empty() && big >= min_labels) return ::testing::AssertionSuccess();
  auto failure = ::testing::AssertionFailure();
  failure << "vacuous comparison: " << big << " label(s) cover " << 100 * min_share << " % of " << labels.size()
          << " pixels each (need " << min_labels << "); counts:";
  for (const auto& [label, n] : count) failure << " " << label << ":" << n;
  return failure;
}

::testing::AssertionResult close_and_varied(std::span<const float> actual, std::span<const float> reference,
                                            double tol, const Spread& spread) {
  if (actual.size() != reference.size())
    return ::testing::AssertionFailure() << "sizes differ: " << actual.size() << " vs " << reference.size();
  ::testing::AssertionResult v = varied(reference, spread);
  if (!v) return v;
  const Diff d = compare(actual, reference);
  if (d.max_abs <= tol) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "max |actual - reference| " << d.max_abs << " > " << tol;
}

namespace {

PixoodFile calibrated(const RandomModelSpec& spec) {
  PixoodFile m = make_random_model(spec);
  // Calibration: the random model's logits and nearest-prototype distances on a noise image and a smooth one.
  const TempDir tmp;
  const std::string path = (tmp / "calibrate.pixood").string();
  write_model(path, m);
  DetectorOptions o;
  o.threads = 1;
  bench::BaselinePipeline pipeline(path, o);
  const int64_t C = static_cast<int64_t>(m.classes.size());
  std::vector<std::vector<double>> logits(static_cast<size_t>(C));
  std::vector<double> dist;
  const int side = std::max(spec.label, 32);
  Image smooth = random_image(side, side, spec.seed + 1);
  for (int c = 0; c < 3; ++c)
    for (int y = 0; y < side; ++y)
      for (int x = 0; x < side; ++x)
        smooth.planes[static_cast<size_t>((c * side + y) * side + x)] =
            static_cast<float>(0.5 + 0.4 * std::sin(0.05 * (c + 1) * x + 0.07 * y));
  for (const Image& img : {random_image(side, side, spec.seed), smooth}) {
    bench::StageOutputs out;
    pipeline.run(img, out);
    const size_t P = out.logits.size() / static_cast<size_t>(C);
    for (size_t p = 0; p < P; ++p)
      for (int64_t c = 0; c < C; ++c) {
        logits[static_cast<size_t>(c)].push_back(out.logits[p * static_cast<size_t>(C) + static_cast<size_t>(c)]);
        dist.push_back((1.0 / out.sims[p * static_cast<size_t>(C) + static_cast<size_t>(c)] - 1.0) / m.sim_slope);
      }
  }
  // Each class's logits to the mean and standard deviation of its own N–P Gaussian, so no class wins everywhere
  // and the scores spread over (0, 1).
  DecoderLayer& last = m.decoder.back();
  std::vector<float> w = last.weight.to_f32_vector(), b = last.bias.to_f32_vector();
  const int64_t in = last.weight.shape()[1];
  for (int64_t c = 0; c < C; ++c) {
    const std::vector<double>& l = logits[static_cast<size_t>(c)];
    double mean = 0, sq = 0;
    for (double v : l) mean += v;
    mean /= static_cast<double>(l.size());
    for (double v : l) sq += (v - mean) * (v - mean);
    const Gaussian2& g = m.np.classes[static_cast<size_t>(c)];
    const double scale = 2 * std::sqrt(g.cov[0][0]) / std::max(std::sqrt(sq / static_cast<double>(l.size())), 1e-6);
    for (int64_t i = 0; i < in; ++i) w[static_cast<size_t>(c * in + i)] *= static_cast<float>(scale);
    b[static_cast<size_t>(c)] = static_cast<float>(scale * (b[static_cast<size_t>(c)] - mean) + g.mean[0]);
  }
  last.weight = Tensor::from_f32(last.weight.shape(), w);
  last.bias = Tensor::from_f32(last.bias.shape(), b);
  // The median distance to the classes' mean similarity.
  double sim = 0;
  for (const Gaussian2& g : m.np.classes) sim += g.mean[1] / static_cast<double>(m.np.classes.size());
  std::nth_element(dist.begin(), dist.begin() + static_cast<int64_t>(dist.size() / 2), dist.end());
  m.sim_slope = (1.0 / sim - 1.0) / std::max(dist[dist.size() / 2], 1e-6);
  m.provenance["note"] = "random weights, de-saturated for tests (tests/support/varied.h)";
  return m;
}

}  // namespace

PixoodFile make_varied_model(const RandomModelSpec& spec) {
  // Made once per spec and process: the calibration runs the backbone twice.
  static std::mutex mutex;
  static std::map<std::string, PixoodFile> made;
  std::string key = fmt::format("{} {} {} {} {} {} {} {} {} {}", spec.arch, spec.depth, spec.embed_dim, spec.heads,
                                spec.mlp, spec.classes, spec.prototypes_per_class, spec.label, spec.np_grid, spec.seed);
  for (int t : spec.taps) key += " " + std::to_string(t);
  const std::lock_guard<std::mutex> lock(mutex);
  auto it = made.find(key);
  if (it == made.end()) it = made.emplace(key, calibrated(spec)).first;
  return it->second;
}

RandomModelSpec small_varied_spec(int depth) {
  RandomModelSpec s;
  s.arch = "dinov2_vits14";
  s.depth = depth;
  s.classes = 4;
  s.prototypes_per_class = 40;
  s.np_grid = 200;
  s.label = 112;
  return s;
}

RandomModelSpec cli_model_spec() {
  RandomModelSpec s;
  s.arch = "dinov3_vits16";
  s.depth = 2;
  s.classes = 3;
  s.prototypes_per_class = 8;
  s.label = 128;
  return s;
}

RandomModelSpec tiny_cli_model_spec() {
  RandomModelSpec s = cli_model_spec();
  s.embed_dim = 32;
  s.heads = 2;
  s.mlp = 64;
  s.prototypes_per_class = 4;
  s.label = 64;
  return s;
}

std::string write_varied_model(const TempDir& tmp, const std::string& name, const RandomModelSpec& spec,
                               int eval_scale_factor) {
  PixoodFile m = make_varied_model(spec);
  m.eval_scale_factor = eval_scale_factor;
  const std::string path = (tmp / name).string();
  write_model(path, m);
  return path;
}

}  // namespace pixood::test
