// Deterministic random PixOOD models: a random (or given) backbone with a random decoder and prototypes, and an
// N–P model fitted on synthetic (logit, sim) clouds. Numerically meaningless, structurally complete: for tests,
// benchmarks and timing runs (`pixood random-model`), where no trained model can be shipped.
#pragma once
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "model/pixood_model.h"

namespace pixood {

inline constexpr int kMaxRandomPrototypes = 10000;  // per class (a fit keeps at most 1000)

struct RandomModelSpec {
  std::string arch = "dinov2_vits14";  // named architecture of the random backbone
  int depth = 0;                       // 0 = the architecture's depth
  int embed_dim = 0, heads = 0, mlp = 0;  // 0 = the architecture's (tiny models for tests)
  int classes = 19;
  int prototypes_per_class = 1000;
  std::vector<int> taps;               // empty = the last block of each quarter
  int label = 640;
  int np_grid = 400;                   // calibration grid (the original uses 2000)
  uint64_t seed = 1;
};

// The backbone is embedded (random, original layout).
PixoodModel make_random_model(const RandomModelSpec& spec);
// The checks make_random_model makes first (classes, prototypes, sizes, taps inside the depth), for the CLI to
// run before any work; errors name the option.
void check_random_model_spec(const RandomModelSpec& spec);


}  // namespace pixood
