// The table the CUDA plugin (libpixood_cuda.so, built from backend/cuda/) hands the library that loads it
// (backend/cuda_plugin.cpp). The CUDA runtime and cuBLASLt live in the plugin only: a process that never uses the
// cuda backend never maps them (they cost ~255 MB RSS on load). No CUDA header here.
#pragma once
#include <memory>
#include <string>

namespace pixood {
class Backend;
}

namespace pixood::cuda {

// Raised whenever the table changes; the loader refuses a plugin of another ABI or another pixood version.
inline constexpr int kPluginAbi = 1;
inline constexpr const char* kPluginEntry = "pixood_cuda_plugin_api";

struct PluginApi {
  int abi;
  const char* version;  // PIXOOD_VERSION of the plugin's build
  int (*device_count)();
  std::string (*device_status)();
  std::shared_ptr<Backend> (*make_backend)();
  bool (*graphs_enabled)();
  void (*set_graphs_enabled)(bool);
};

}  // namespace pixood::cuda

extern "C" const pixood::cuda::PluginApi* pixood_cuda_plugin_api();
