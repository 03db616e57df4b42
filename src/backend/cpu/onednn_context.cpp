// The shared oneDNN engine, user scratchpads and the bf16 path probe.
#include "backend/cpu/onednn_context.h"

#include <atomic>

#include "backend/cpu/cpu_context.h"
#include "backend/cpu/scratch.h"
#include "core/check.h"

namespace pixood::cpu {

OneDnnContext& OneDnnContext::get() {
  static OneDnnContext ctx;
  return ctx;
}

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

dnnl::stream& thread_stream() {
  static thread_local dnnl::stream stream(OneDnnContext::get().engine);
  return stream;
}

namespace {

bool probe_bf16_matmul() {
  using dnnl::memory;
  const auto& ctx = OneDnnContext::get();
  try {
    const memory::desc src({64, 64}, memory::data_type::bf16, memory::format_tag::ab);
    const memory::desc wei({64, 64}, memory::data_type::bf16, memory::format_tag::any);
    const memory::desc dst({64, 64}, memory::data_type::f32, memory::format_tag::ab);
    dnnl::matmul::primitive_desc(dnnl::matmul::desc(src, wei, dst), ctx.engine);
    return true;
  } catch (const dnnl::error&) {
    return false;  // "could not create a primitive descriptor iterator": no bf16 kernel for this ISA
  }
}

std::atomic<int> forced_path{-1};

}  // namespace

bool bf16_native_available() {
  static const bool available = probe_bf16_matmul();
  return available;
}

Bf16Path bf16_path() {
  const int forced = forced_path.load(std::memory_order_relaxed);
  if (forced >= 0) return static_cast<Bf16Path>(forced);
  return bf16_native_available() ? Bf16Path::Native : Bf16Path::Fp32Kernels;
}

std::string_view bf16_path_name(Bf16Path path) {
  return path == Bf16Path::Native ? "native oneDNN bf16 matmul" : "fp32 kernels on bf16-rounded operands";
}

void set_bf16_path_for_testing(std::optional<Bf16Path> path) {
  PIXOOD_CHECK(!(path == Bf16Path::Native && !bf16_native_available()),
               "the native bf16 path is not available on this CPU");
  forced_path.store(path ? static_cast<int>(*path) : -1, std::memory_order_relaxed);
}

}  // namespace pixood::cpu
