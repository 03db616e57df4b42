// The process-wide oneDNN CPU engine and stream, and the f32 → bf16 conversion the bf16 paths feed it with.
#pragma once
#include <dnnl.hpp>

#include <cstdint>

namespace pixood::cpu {

struct OneDnnContext {
  dnnl::engine engine{dnnl::engine::kind::cpu, 0};
  dnnl::stream stream{engine};
  static OneDnnContext& get();
};

// f32 -> bf16, round to nearest even, NaN stays NaN (backend/cpu/convert.cpp).
void to_bf16(const float* x, uint16_t* out, int64_t n);

}  // namespace pixood::cpu
