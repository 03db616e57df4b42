// The one deterministic generator of pixood (same numbers on every platform): random checkpoints and models,
// the N–P model's OOD reference draws, fit's shuffles, the synthetic scenes.
#pragma once
#include <cstdint>

namespace pixood {

// splitmix64-based generator; normal() by Box–Muller in double.
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed) {}
  uint64_t next();
  double uniform();  // [0, 1)
  double normal();

 private:
  uint64_t state_;
};

}  // namespace pixood
