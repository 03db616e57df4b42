// The cuda backend as seen from the library: its descriptor (registered like every backend: backend/plugin_abi.h)
// with a cheap probe of the NVIDIA driver (dlopen of libcuda.so.1, no CUDA runtime), and the plugin
// libpixood_cuda.so (the CUDA runtime, cuBLASLt, the kernels), loaded by the generic loader only when a cuda
// backend is made. A process that runs on the CPU never maps the CUDA libraries. Compiled into the library (no
// CUDA header), PIXOOD_HAVE_CUDA defined for this file alone where the build has the plugin.
#pragma once
#include <memory>
#include <string>

namespace pixood {
class Backend;
}

namespace pixood::cuda_plugin {

// Whether this build has the CUDA backend (configured with nvcc; cmake/Cuda.cmake).
bool built();
// GPUs the backend can run on (compute capability 8.0 or newer, the fatbin's), found through the driver API; 0
// without a driver, a device, the plugin file, or a CUDA build. Probed once per process, on the first call.
int device_count();
// Why device_count() is 0, or GPU 0's name, capability and memory.
std::string device_status();
// Where the plugin is looked for: $PIXOOD_CUDA_PLUGIN, else libpixood_cuda.so beside the binary that holds this
// library (libpixood.so, the Python extension, or a static executable).
std::string plugin_path();
// The backend on GPU 0 (loads the plugin). Throws pixood::Error saying why where there is no usable GPU.
std::shared_ptr<Backend> make_backend();
// The plugin's own view of the devices (its CUDA runtime), loading it even without a driver: how the tests check
// on a machine without a GPU that the plugin loads and resolves all its symbols.
std::string plugin_device_status();
// Whether plans capture their frames as CUDA graphs (loads the plugin).
bool graphs_enabled();
void set_graphs_enabled(bool enabled);

}  // namespace pixood::cuda_plugin
