// libFuzzer target: the same bytes as a torch.save zip (parse_pth) and as a bare pickle (unpickle).
#include <cstddef>
#include <cstdint>
#include <span>
#include <unordered_set>

#include "io/pickle.h"
#include "io/pth.h"
#include "pixood/error.h"

namespace {

volatile uint64_t sink = 0;

// Touches every node once (values may be shared, so a plain tree walk could take exponential time).
void walk(const pixood::PickleValue& v, std::unordered_set<const pixood::PickleValue*>& seen) {
  if (!seen.insert(&v).second) return;
  sink = sink + static_cast<uint64_t>(v.i) + v.s.size() + v.tensor.size.size();
  for (const auto& x : v.items) walk(*x, seen);
  for (const auto& [k, x] : v.entries) {
    walk(*k, seen);
    walk(*x, seen);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::span<const std::byte> bytes(reinterpret_cast<const std::byte*>(data), size);
  try {
    const pixood::TensorMap m = pixood::parse_pth(bytes, "fuzz.pth");
    for (const auto& [key, t] : m) {
      const auto* p = static_cast<const uint8_t*>(t.data());
      for (size_t i = 0; i < t.nbytes(); ++i) sink = sink + p[i];
    }
  } catch (const pixood::Error&) {
  }
  try {
    const auto v = pixood::unpickle(bytes, "fuzz.pkl");
    std::unordered_set<const pixood::PickleValue*> seen;
    walk(*v, seen);
  } catch (const pixood::Error&) {
  }
  return 0;
}
