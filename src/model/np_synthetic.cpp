// Synthetic N-P training data from pixood::Rng.
#include "model/np_synthetic.h"

#include <cmath>

#include "core/check.h"
#include "core/rng.h"

namespace pixood {

namespace {
double sigmoid(double v) { return 1.0 / (1.0 + std::exp(-v)); }
}  // namespace

NpTrainingData make_synthetic_np_training(int classes, int64_t per_class, uint64_t seed) {
  PIXOOD_CHECK(classes > 0 && classes < 255, "synthetic N-P data: classes must be in [1, 254], got {}", classes);
  PIXOOD_CHECK(per_class >= 2, "synthetic N-P data: per_class must be >= 2, got {}", per_class);
  Rng rng(seed);
  NpTrainingData d;
  d.classes = classes;
  const int64_t ignored = per_class * classes / 20;
  d.n = per_class * classes + ignored;
  d.labels.resize(static_cast<size_t>(d.n));
  for (int64_t i = 0; i < d.n; ++i)
    d.labels[static_cast<size_t>(i)] = i < per_class * classes ? static_cast<uint8_t>(i / per_class) : 255;
  for (int64_t i = d.n - 1; i > 0; --i) {  // Fisher-Yates
    const int64_t j = static_cast<int64_t>(rng.next() % static_cast<uint64_t>(i + 1));
    std::swap(d.labels[static_cast<size_t>(i)], d.labels[static_cast<size_t>(j)]);
  }
  std::vector<double> mu(classes), sd(classes), centre(classes), slope(classes);
  for (int c = 0; c < classes; ++c) {
    mu[c] = 8.0 + 7.0 * rng.uniform();
    sd[c] = 2.0 + 2.0 * rng.uniform();
    centre[c] = 0.5 + 0.8 * rng.uniform();
    slope[c] = 0.4 + 0.5 * rng.uniform();
  }
  d.logits.resize(static_cast<size_t>(d.n * classes));
  d.sims.resize(d.logits.size());
  for (int64_t i = 0; i < d.n; ++i) {
    const int label = d.labels[static_cast<size_t>(i)];
    for (int c = 0; c < classes; ++c) {
      const size_t k = static_cast<size_t>(i * classes + c);
      if (c == label) {
        const double z = rng.normal();
        d.logits[k] = static_cast<float>(mu[c] + sd[c] * z);
        d.sims[k] = static_cast<float>(0.3 + 0.65 * sigmoid(centre[c] + slope[c] * z + 0.6 * rng.normal()));
      } else {
        d.logits[k] = static_cast<float>(-1.5 + 2.5 * rng.normal());
        d.sims[k] = static_cast<float>(0.15 + 0.35 * sigmoid(rng.normal()));
      }
    }
  }
  return d;
}

}  // namespace pixood
