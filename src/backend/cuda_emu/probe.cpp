// cuda-emu's descriptor in the library (probe.h).
#include "backend/cuda_emu/probe.h"

#include <cstdlib>
#include <filesystem>

#include "backend/backend.h"
#include "backend/cuda/capabilities.h"
#include "backend/cuda_emu/emu_api.h"
#include "backend/descriptor.h"
#include "backend/plugin_loader.h"
#include "core/check.h"

#ifndef PIXOOD_CUDA_EMU_PLUGIN_FILE  // the plugin's file name (src/CMakeLists.txt)
#define PIXOOD_CUDA_EMU_PLUGIN_FILE "libpixood_cuda_emu.so"
#endif

namespace pixood::cuda_plugin {

namespace {

const PixoodBackendTable& emu_plugin() {
  PIXOOD_CHECK(emu_built(),
               "this build has no cuda-emu (configure where the CUDA toolkit's headers and Boost.Context are: "
               "cmake/CudaEmu.cmake)");
  return load_backend_plugin(emu_plugin_path());
}

}  // namespace

bool emu_built() {
#ifdef PIXOOD_HAVE_CUDA_EMU
  return true;
#else
  return false;
#endif
}

std::string emu_plugin_path() { return plugin_file("PIXOOD_CUDA_EMU_PLUGIN", PIXOOD_CUDA_EMU_PLUGIN_FILE); }

std::string emu_status() {
  if (!emu_built()) return "this build has no cuda-emu (cmake/CudaEmu.cmake: the CUDA headers and Boost.Context)";
  const char* env = std::getenv("PIXOOD_CUDA_EMU");
  if (env == nullptr || std::string(env) != "1") return "cuda-emu is offered only with PIXOOD_CUDA_EMU=1 in the environment";
  if (!std::filesystem::exists(emu_plugin_path())) return "the cuda-emu plugin " + emu_plugin_path() + " is missing";
  return "";
}

bool emu_enabled() { return emu_status().empty(); }

bool emu_present() { return emu_built() && std::filesystem::exists(emu_plugin_path()); }

std::shared_ptr<Backend> make_emu_backend() {
  PIXOOD_CHECK(emu_present(), "the cuda-emu backend is not available: {}", emu_status());
  return make_with(emu_plugin());
}

const emu::EmuApi& emu_control() {
  emu_plugin();
  static const emu::EmuApi* api = [] {
    const auto entry =
        reinterpret_cast<const emu::EmuApi* (*)()>(backend_plugin_symbol(emu_plugin_path(), emu::kEmuApiEntry));
    return entry ? entry() : nullptr;
  }();
  PIXOOD_CHECK(api != nullptr && api->abi == emu::kEmuApiAbi, "the cuda-emu plugin {} has no control table {} of ABI {}",
               emu_plugin_path(), emu::kEmuApiEntry, emu::kEmuApiAbi);
  return *api;
}

void set_emu_graphs_enabled(bool enabled) { set_plugin_graphs_enabled(emu_plugin(), enabled, emu_plugin_path()); }

}  // namespace pixood::cuda_plugin

// The descriptor the library registers (src/CMakeLists.txt lists it): offered with PIXOOD_CUDA_EMU=1, made by the
// plugin.
extern "C" const PixoodBackendTable* pixood_backend_cuda_emu(void) {
  using namespace pixood;
  static const PixoodBackendTable table = forwarding_table<cuda_plugin::emu_plugin>(
      "cuda-emu", cuda::precision_mask(), [] { return cuda_plugin::emu_enabled() ? 1 : 0; },
      [](char* buf, size_t size) { return copy_c_string(cuda_plugin::emu_status(), buf, size); });
  return &table;
}
