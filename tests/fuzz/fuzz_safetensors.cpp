// libFuzzer target: parse_safetensors on arbitrary bytes; only pixood::Error may escape the parser.
#include <cstddef>
#include <cstdint>
#include <span>

#include "io/file_format.h"
#include "io/safetensors.h"
#include "pixood/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::span<const std::byte> bytes(reinterpret_cast<const std::byte*>(data), size);
  (void)pixood::detect_format(bytes);
  try {
    const pixood::SafetensorsFile f = pixood::parse_safetensors(bytes, nullptr, "fuzz.safetensors");
    // Read every byte of every tensor so that ASan sees any view past the input.
    volatile uint8_t sink = 0;
    for (const auto& [key, t] : f.tensors) {
      const auto* p = static_cast<const uint8_t*>(t.data());
      for (size_t i = 0; i < t.nbytes(); ++i) sink = sink ^ p[i];
    }
  } catch (const pixood::Error&) {
  }
  return 0;
}
