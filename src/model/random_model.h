// Deterministic random PixOOD models: a random (or given) backbone with a random decoder and prototypes, and an
// N–P model fitted on synthetic (logit, sim) clouds. Numerically meaningless, structurally complete: for tests,
// benchmarks and timing runs (`pixood random-model`), where no trained model can be shipped.
#pragma once
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "model/arch.h"
#include "model/pixood_file.h"

namespace pixood {

inline constexpr int kMaxRandomPrototypes = 10000;  // per class (a fit keeps at most 1000)

// The sizes a random backbone may change in its named architecture; 0 keeps the architecture's.
struct ArchSizes {
  int depth = 0, embed_dim = 0, heads = 0, mlp = 0;
};
// The named architecture `base` with `sizes` applied (DINOv3 RoPE periods recomputed for the head width), checked:
// each size in range, the heads dividing the width, validate_arch and the random checkpoint's size. Errors start
// with `what` and name the option ("random model: --depth: ..."). Random models and random backbones share it.
ArchConfig random_arch(const std::string& base, const ArchSizes& sizes, const std::string& what);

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
PixoodFile make_random_model(const RandomModelSpec& spec);
// The checks make_random_model makes first (classes, prototypes, sizes, taps inside the depth), for the CLI to
// run before any work; errors name the option.
void check_random_model_spec(const RandomModelSpec& spec);


}  // namespace pixood
