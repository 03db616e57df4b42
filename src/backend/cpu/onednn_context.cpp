// The shared oneDNN engine/stream and bf16 staging.
#include "backend/cpu/onednn_context.h"

#include "backend/cpu/cpu_context.h"
#include "backend/cpu/scratch.h"

namespace pixood::cpu {

OneDnnContext& OneDnnContext::get() {
  static OneDnnContext ctx;
  return ctx;
}

CpuContext::CpuContext() : stream_(OneDnnContext::get().engine) {}

dnnl::primitive_attr user_scratchpad_attr() {
  dnnl::primitive_attr attr;
  attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);
  return attr;
}

dnnl::memory thread_scratchpad(size_t bytes) {
  float* p = scratch_floats(ScratchSlot::OneDnnScratchpad, (bytes + sizeof(float) - 1) / sizeof(float) + 1);
  return dnnl::memory(dnnl::memory::desc({static_cast<int64_t>(bytes)}, dnnl::memory::data_type::u8,
                                         dnnl::memory::format_tag::a),
                      OneDnnContext::get().engine, p);
}

}  // namespace pixood::cpu
