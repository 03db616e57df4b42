// The CPU backend's packed prototype sets (shared by the prototype kernel and its preparation).
#pragma once
#include <hwy/aligned_allocator.h>

#include <vector>

#include "backend/backend.h"

namespace pixood::cpu {

class CpuPrototypes : public PreparedPrototypes {
 public:
  static constexpr int64_t kBlock = 32;  // prototypes per packed block
  hwy::AlignedFreeUniquePtr<float[]> packed;  // [blocks, D, 32]
  hwy::AlignedFreeUniquePtr<float[]> norms;   // [blocks, 32], +inf for padding columns
  std::vector<int64_t> first_block, blocks;   // per class
};

// The fp32 kernel on packed prototypes, whatever their `precision` says (bf16 on fp32 kernels packs rounded
// prototypes and passes rounded rows).
void min_sq_distance_packed(const CpuPrototypes& prototypes, const float* e, int64_t rows, int64_t e_stride,
                            float* out);

}  // namespace pixood::cpu
