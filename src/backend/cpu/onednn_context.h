// The process-wide oneDNN CPU engine and stream, plus reusable bf16 staging buffers.
#pragma once
#include <dnnl.hpp>

#include <cstdint>
#include <vector>

namespace pixood::cpu {

struct OneDnnContext {
  dnnl::engine engine{dnnl::engine::kind::cpu, 0};
  dnnl::stream stream{engine};
  static OneDnnContext& get();
  // A buffer of at least `n` bf16 values, reused across calls on this thread.
  std::vector<uint16_t>& bf16_staging(size_t n);
};

// f32 -> bf16, round to nearest even (vectorised where the CPU allows).
void to_bf16(const float* x, uint16_t* out, int64_t n);

}  // namespace pixood::cpu
