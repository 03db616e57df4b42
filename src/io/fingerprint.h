// A fast content fingerprint (not a digest: sha256.h is for integrity): the feature cache's key and a model's
// and backbone's identity in an export manifest.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/tensor.h"

namespace pixood {

// 64-bit FNV-1a over `size` bytes, eight bytes at a time, continuing from `h`.
uint64_t fnv1a(const void* data, size_t size, uint64_t h = 0xcbf29ce484222325ULL);
// fnv1a over a file's size, then its bytes (memory-mapped).
uint64_t file_fingerprint(const std::string& path);
// fnv1a over every tensor's name, dtype, shape and bytes, in name order: the same map, the same value.
uint64_t tensors_fingerprint(const TensorMap& tensors);

}  // namespace pixood
