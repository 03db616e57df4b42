// The shared oneDNN engine/stream and bf16 staging.
#include "backend/cpu/onednn_context.h"

#include "core/half.h"

namespace pixood::cpu {

OneDnnContext& OneDnnContext::get() {
  static OneDnnContext ctx;
  return ctx;
}

std::vector<uint16_t>& OneDnnContext::bf16_staging(size_t n) {
  thread_local std::vector<uint16_t> buffer;
  if (buffer.size() < n) buffer.resize(n);
  return buffer;
}

void to_bf16(const float* x, uint16_t* out, int64_t n) {
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < n; ++i) out[i] = f32_to_bf16(x[i]);
}

}  // namespace pixood::cpu
