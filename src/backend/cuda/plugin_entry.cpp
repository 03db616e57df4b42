// The plugin's one exported symbol (backend/cuda/plugin.map hides every other): its descriptor
// (backend/plugin_abi.h). The same sources built against the emulation (PIXOOD_CUDA_EMU) are the backend cuda-emu.
#include "backend/backend.h"
#include "backend/cuda/capabilities.h"
#include "backend/cuda/cuda_backend.h"
#include "backend/descriptor.h"

extern "C" __attribute__((visibility("default"))) const PixoodBackendTable* pixood_backend_table(void) {
  using namespace pixood;
  static const PixoodBackendTable table{
      sizeof(PixoodBackendTable),
      PIXOOD_BACKEND_ABI,
#ifdef PIXOOD_CUDA_EMU
      "cuda-emu",
#else
      "cuda",
#endif
      PIXOOD_VERSION,
      cuda::precision_mask(),
      [] { return cuda::device_count(); },
      [](char* buf, size_t size) { return copy_c_string(cuda::device_status(), buf, size); },
      [](char* error, size_t size) { return make_backend_c([] { return cuda::make_backend(); }, error, size); },
      [](void* b) { delete static_cast<Backend*>(b); },
      [] { return cuda::graphs_enabled() ? 1 : 0; },
      [](int on) { cuda::set_graphs_enabled(on != 0); }};
  return &table;
}
