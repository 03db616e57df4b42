// libFuzzer target: parse_npy on arbitrary bytes; only pixood::Error may escape the parser.
#include <cstddef>
#include <cstdint>
#include <span>

#include "io/npy.h"
#include "pixood/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::span<const std::byte> bytes(reinterpret_cast<const std::byte*>(data), size);
  try {
    const pixood::Tensor t = pixood::parse_npy(bytes, nullptr, "fuzz.npy");
    volatile uint8_t sink = 0;
    const auto* p = static_cast<const uint8_t*>(t.data());
    for (size_t i = 0; i < t.nbytes(); ++i) sink = sink ^ p[i];
  } catch (const pixood::Error&) {
  }
  return 0;
}
