// Deterministic synthetic N-P training data (realistic logit/similarity clouds): for tests, benchmarks and demos,
// since no trained decoder/prototypes ship with the project.
#pragma once
#include <cstdint>
#include <vector>

namespace pixood {

struct NpTrainingData {
  int classes = 0;
  int64_t n = 0;
  std::vector<float> logits, sims;  // [n, classes] f32
  std::vector<uint8_t> labels;      // [n], 255 = ignore
};

// Per class c: in-class logit ~ N(mu_c, sd_c), mu_c in [8, 15], sd_c in [2, 4]; in-class sim in (0.3, 0.95),
// a sigmoid of the standardised logit plus noise (correlated); off-class logit ~ N(-1.5, 2.5), sim in
// (0.15, 0.5). `per_class` patches per class, plus 5 % ignored (label 255), shuffled. Same bytes everywhere.
NpTrainingData make_synthetic_np_training(int classes, int64_t per_class, uint64_t seed);

}  // namespace pixood
