// The CUDA backend's entry points, inside the plugin (plugin_entry.cpp hands them to the library through its
// descriptor, backend/plugin_abi.h; the library and the tests reach them through backend/cuda/probe.h). No CUDA
// header here.
#pragma once
#include <memory>
#include <string>

namespace pixood {
class Backend;
}

namespace pixood::cuda {

// GPUs this build can run on (compute capability 8.0 or newer: the fatbin holds sm_80 … sm_90); 0 without a
// driver or a device.
int device_count();
// Why device_count() is 0 ("no CUDA driver", "no CUDA device", "GPU 0 … has compute capability 7.5 …"), or the
// device's name and capability when there is one.
std::string device_status();
// The backend on device 0.
std::unique_ptr<Backend> make_backend();
// Whether plans capture their frames as CUDA graphs (default on; also PIXOOD_CUDA_GRAPHS=0).
bool graphs_enabled();
void set_graphs_enabled(bool enabled);

}  // namespace pixood::cuda
