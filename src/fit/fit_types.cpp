// Seeded shuffling for the fit.
#include "fit/fit_types.h"

#include <utility>

namespace pixood {

size_t seeded_index(Rng& rng, size_t n) { return static_cast<size_t>(rng.next() % static_cast<uint64_t>(n)); }

void seeded_shuffle(std::vector<size_t>& values, Rng& rng) {
  for (size_t i = values.size(); i > 1; --i) std::swap(values[i - 1], values[seeded_index(rng, i)]);
}

}  // namespace pixood
