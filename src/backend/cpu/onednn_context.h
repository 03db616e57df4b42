// The process-wide oneDNN CPU engine (thread-safe; streams belong to execution contexts), user scratchpads and the
// f32 → bf16 conversion the bf16 paths feed it with.
#pragma once
#include <dnnl.hpp>

#include <cstdint>

#include "backend/cpu/bf16_path.h"

namespace pixood::cpu {

struct OneDnnContext {
  dnnl::engine engine{dnnl::engine::kind::cpu, 0};
  static OneDnnContext& get();
};

// Every pixood primitive uses a user-managed scratchpad: oneDNN's primitive cache hands the same primitive to
// identical layers and to other sessions, and its library-managed scratchpad is not safe to share between
// concurrent executions. These are the attributes to create them with, and the calling thread's scratchpad.
dnnl::primitive_attr user_scratchpad_attr();
dnnl::memory thread_scratchpad(size_t bytes);
// The calling thread's own stream, for primitives run inside a parallel region (a stream is not shared by concurrent
// executions).
dnnl::stream& thread_stream();

// f32 -> bf16, round to nearest even, NaN stays NaN (backend/cpu/convert.cpp).
void to_bf16(const float* x, uint16_t* out, int64_t n);
// The same rounding, the result kept as f32 (low 16 bits zero); out may be x.
void round_to_bf16(const float* x, float* out, int64_t n);

}  // namespace pixood::cpu
