// cuda-emu as seen from the library: the cuda backend's sources built against the CPU emulation of the GPU
// (cmake/CudaEmu.cmake), a second plugin, libpixood_cuda_emu.so beside the first (or $PIXOOD_CUDA_EMU_PLUGIN).
// Its descriptor (compiled into the library, PIXOOD_HAVE_CUDA_EMU for this file alone) offers the backend
// `cuda-emu` only where the environment has PIXOOD_CUDA_EMU=1 (the test suites and the device check's dry runs set
// it) and the plugin file exists; the generic loader loads it only when the backend is made.
#pragma once
#include <memory>
#include <string>

namespace pixood {
class Backend;
}
namespace pixood::emu {
struct EmuApi;
}

namespace pixood::cuda_plugin {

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
