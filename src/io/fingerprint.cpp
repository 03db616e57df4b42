// FNV-1a fingerprints of byte ranges and files.
#include "io/fingerprint.h"

#include <cstring>

#include "io/mapped_file.h"

namespace pixood {

uint64_t fnv1a(const void* data, size_t size, uint64_t h) {
  constexpr uint64_t kFnvPrime = 0x100000001b3ULL;
  const auto* p = static_cast<const unsigned char*>(data);
  size_t i = 0;
  for (; i + 8 <= size; i += 8) {
    uint64_t w = 0;
    std::memcpy(&w, p + i, 8);
    h = (h ^ w) * kFnvPrime;
  }
  for (; i < size; ++i) h = (h ^ p[i]) * kFnvPrime;
  return h;
}

uint64_t file_fingerprint(const std::string& path) {
  const auto file = MappedFile::open(path);
  const uint64_t size = file->size();
  return fnv1a(file->bytes().data(), file->size(), fnv1a(&size, sizeof size));
}

uint64_t tensors_fingerprint(const TensorMap& tensors) {
  uint64_t h = fnv1a(nullptr, 0);
  for (const auto& [name, t] : tensors) {
    h = fnv1a(name.data(), name.size(), h);
    const int dtype = static_cast<int>(t.dtype());
    h = fnv1a(&dtype, sizeof dtype, h);
    for (int64_t d : t.shape()) h = fnv1a(&d, sizeof d, h);
    h = fnv1a(t.data(), t.nbytes(), h);
  }
  return h;
}

}  // namespace pixood
