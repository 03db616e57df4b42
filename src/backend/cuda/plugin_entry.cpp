// The plugin's one exported symbol (backend/cuda/plugin.map hides every other): the table of entry points.
#include "backend/cuda/cuda_backend.h"
#include "backend/cuda/plugin_api.h"

extern "C" __attribute__((visibility("default"))) const pixood::cuda::PluginApi* pixood_cuda_plugin_api() {
  using namespace pixood::cuda;
  static const PluginApi api{kPluginAbi,     PIXOOD_VERSION,    &device_count,      &device_status,
                             &make_backend,  &graphs_enabled,   &set_graphs_enabled};
  return &api;
}
