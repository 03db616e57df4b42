// Per-thread scratch buffers that grow to the largest size asked for and are then reused: kernels call this
// instead of allocating, so frames after the first of a size allocate nothing.
#pragma once
#include <hwy/aligned_allocator.h>

#include <array>
#include <cstddef>

namespace pixood::cpu {

enum class ScratchSlot : int {
  AttentionPacked,
  AttentionScores,
  AttentionRow,
  PrototypeRunning,
  PrototypeNorms,
  PrototypePartial,
  PrototypePackedRows,
  Bf16Staging,
  OneDnnScratchpad,
  Int8Rows,
  Int8Products,
  Int8Scales,
  LinearPartial,
  kCount
};

// 64-byte aligned floats for the calling thread; contents are unspecified.
inline float* scratch_floats(ScratchSlot slot, size_t n) {
  struct Buffer {
    hwy::AlignedFreeUniquePtr<float[]> data;
    size_t capacity = 0;
  };
  static thread_local std::array<Buffer, static_cast<size_t>(ScratchSlot::kCount)> buffers;
  Buffer& b = buffers[static_cast<size_t>(slot)];
  if (b.capacity < n) {
    b.data = hwy::AllocateAligned<float>(n);
    b.capacity = n;
  }
  return b.data.get();
}

}  // namespace pixood::cpu
