// The cuda backend as seen from the library: a cheap probe of the NVIDIA driver (dlopen of libcuda.so.1, no CUDA
// runtime), and the plugin libpixood_cuda.so (the CUDA runtime, cuBLASLt, the kernels), loaded only when a cuda
// backend is made. A process that runs on the CPU never maps the CUDA libraries.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "pixood/options.h"

namespace pixood {
class Backend;
}
namespace pixood::emu {
struct EmuApi;
}

namespace pixood::cuda_plugin {

// The precisions the cuda and cuda-emu backends offer: the floating ones (int8 runs on the CPU backends).
std::vector<Precision> precisions();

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

// cuda-emu: the same backend built against the CPU emulation of the GPU (cmake/CudaEmu.cmake), a second plugin,
// libpixood_cuda_emu.so beside the first (or $PIXOOD_CUDA_EMU_PLUGIN). Registered as the backend `cuda-emu` only
// where the environment has PIXOOD_CUDA_EMU=1 (the test suites and the device check's dry runs set it) and the
// plugin file exists; it loads only when the backend is made.
bool emu_built();
// Built and its file found (what make_emu_backend needs); enabled: present and PIXOOD_CUDA_EMU=1.
bool emu_present();
bool emu_enabled();
// Why emu_enabled() is false ("" when it is true).
std::string emu_status();
std::string emu_plugin_path();
std::shared_ptr<Backend> make_emu_backend();
// The emulation's control table (seed, statistics, test switches); loads the plugin.
const emu::EmuApi& emu_control();
// The emulated plugin's own graph switch (each plugin has its own).
void set_emu_graphs_enabled(bool enabled);

}  // namespace pixood::cuda_plugin
