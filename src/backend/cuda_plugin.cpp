// The driver probe and the plugin loader (cuda_plugin.h). PIXOOD_HAVE_CUDA is defined for this file alone where
// the build has the plugin (src/CMakeLists.txt).
#include "backend/cuda_plugin.h"

#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <mutex>

#include "backend/backend.h"
#include "backend/cuda/plugin_api.h"
#include "backend/cuda_emu/emu_api.h"
#include "core/check.h"

namespace pixood::cuda_plugin {

namespace {

// The driver API's few entry points the probe needs (stable C ABI of libcuda.so.1; no CUDA header at build time).
using CuResult = int;
constexpr int kAttrCapabilityMajor = 75;  // CU_DEVICE_ATTRIBUTE_COMPUTE_CAPABILITY_MAJOR
constexpr int kAttrCapabilityMinor = 76;  // CU_DEVICE_ATTRIBUTE_COMPUTE_CAPABILITY_MINOR

struct Probe {
  int usable = 0;
  std::string status;
};

template <typename F>
F symbol(void* lib, const char* name) {
  return reinterpret_cast<F>(dlsym(lib, name));
}

Probe probe_driver() {
  Probe p;
  if (!built()) {
    p.status = "this build has no CUDA backend (configure with -DPIXOOD_CUDA=ON where nvcc is installed)";
    return p;
  }
  // The driver stays loaded: the plugin's CUDA runtime uses it.
  void* lib = dlopen("libcuda.so.1", RTLD_NOW | RTLD_LOCAL);
  if (lib == nullptr) {
    const char* why = dlerror();
    p.status = std::string("no NVIDIA driver (libcuda.so.1 could not be loaded: ") + (why ? why : "?") + ")";
    return p;
  }
  const auto init = symbol<CuResult (*)(unsigned)>(lib, "cuInit");
  const auto count = symbol<CuResult (*)(int*)>(lib, "cuDeviceGetCount");
  const auto get = symbol<CuResult (*)(int*, int)>(lib, "cuDeviceGet");
  const auto name = symbol<CuResult (*)(char*, int, int)>(lib, "cuDeviceGetName");
  const auto attr = symbol<CuResult (*)(int*, int, int)>(lib, "cuDeviceGetAttribute");
  const auto mem = symbol<CuResult (*)(size_t*, int)>(lib, "cuDeviceTotalMem_v2");
  const auto error_string = symbol<CuResult (*)(CuResult, const char**)>(lib, "cuGetErrorString");
  if (!init || !count || !get || !name || !attr || !mem) {
    p.status = "the NVIDIA driver's libcuda.so.1 lacks the driver API entry points (driver too old?)";
    return p;
  }
  const auto failed = [&](const char* call, CuResult e) {
    const char* s = nullptr;
    if (error_string) error_string(e, &s);
    return std::string("no usable CUDA driver or device (") + call + ": " + (s ? s : std::to_string(e)) + ")";
  };
  if (CuResult e = init(0); e != 0) {
    p.status = failed("cuInit", e);
    return p;
  }
  int n = 0;
  if (CuResult e = count(&n); e != 0 || n == 0) {
    p.status = e != 0 ? failed("cuDeviceGetCount", e) : "no CUDA device is visible";
    return p;
  }
  int dev = 0, major = 0, minor = 0;
  char device_name[256] = {};
  size_t bytes = 0;
  if (get(&dev, 0) != 0 || name(device_name, sizeof device_name, dev) != 0 ||
      attr(&major, kAttrCapabilityMajor, dev) != 0 || attr(&minor, kAttrCapabilityMinor, dev) != 0 ||
      mem(&bytes, dev) != 0) {
    p.status = "the driver could not describe GPU 0";
    return p;
  }
  p.status = std::string("GPU 0: ") + device_name + ", compute capability " + std::to_string(major) + "." +
             std::to_string(minor) + ", " + std::to_string(bytes >> 20) + " MiB";
  if (major < 8) {
    p.status += " (this build needs compute capability 8.0 or newer)";
    return p;
  }
  if (!std::filesystem::exists(plugin_path())) {
    p.status += ", but the CUDA plugin " + plugin_path() + " is missing (install it beside the library)";
    return p;
  }
  p.usable = n;
  return p;
}

const Probe& probe() {
  static const Probe p = probe_driver();
  return p;
}

// A plugin file, loaded once; a failure is remembered and rethrown with the same message.
struct Plugin {
  std::once_flag once;
  void* lib = nullptr;
  const cuda::PluginApi* api = nullptr;
  std::string error;
};

// `what` names it in errors ("CUDA plugin"); `unbuilt` is the error when this build has no such plugin.
const cuda::PluginApi& load(Plugin& p, const std::string& path, const char* what, bool is_built,
                            const std::string& unbuilt) {
  std::call_once(p.once, [&] {
    if (!is_built) {
      p.error = unbuilt;
      return;
    }
    p.lib = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (p.lib == nullptr) {
      const char* why = dlerror();
      p.error = std::string("the ") + what + " " + path + " could not be loaded: " + (why ? why : "?");
      return;
    }
    const auto entry = reinterpret_cast<const cuda::PluginApi* (*)()>(dlsym(p.lib, cuda::kPluginEntry));
    const cuda::PluginApi* a = entry ? entry() : nullptr;
    if (a == nullptr) {
      p.error = std::string("the ") + what + " " + path + " has no " + cuda::kPluginEntry + " (not a pixood plugin?)";
    } else if (a->abi != cuda::kPluginAbi || std::string(a->version) != PIXOOD_VERSION) {
      p.error = std::string("the ") + what + " " + path + " is of pixood " + a->version + " (plugin ABI " +
                std::to_string(a->abi) + "), this library is " + PIXOOD_VERSION + " (ABI " +
                std::to_string(cuda::kPluginAbi) + "): install the plugin of the same build";
    } else {
      p.api = a;
    }
  });
  if (p.api == nullptr) fail("{}", p.error);
  return *p.api;
}

const cuda::PluginApi& plugin() {
  static Plugin p;
  return load(p, plugin_path(), "CUDA plugin", built(), probe().status);
}

Plugin& emu_plugin_state() {
  static Plugin p;
  return p;
}

const cuda::PluginApi& emu_plugin() {
  return load(emu_plugin_state(), emu_plugin_path(), "cuda-emu plugin", emu_built(),
              "this build has no cuda-emu (configure where the CUDA toolkit's headers and Boost.Context are: "
              "cmake/CudaEmu.cmake)");
}

std::string beside_library(const char* file) {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&plugin_path), &info) != 0 && info.dli_fname != nullptr) {
    const std::filesystem::path self = std::filesystem::absolute(info.dli_fname);
    return (self.parent_path() / file).string();
  }
  return file;
}

}  // namespace

std::vector<Precision> precisions() { return {Precision::FP32, Precision::BF16, Precision::FP16}; }

bool built() {
#ifdef PIXOOD_HAVE_CUDA
  return true;
#else
  return false;
#endif
}

int device_count() { return probe().usable; }
std::string device_status() { return probe().status; }

std::string plugin_path() {
  if (const char* env = std::getenv("PIXOOD_CUDA_PLUGIN"); env != nullptr && *env != '\0') return env;
  return beside_library("libpixood_cuda.so");
}

std::shared_ptr<Backend> make_backend() {
  PIXOOD_CHECK(device_count() > 0, "the cuda backend has no device: {}", device_status());
  return plugin().make_backend();
}

std::string plugin_device_status() { return plugin().device_status(); }
bool graphs_enabled() { return plugin().graphs_enabled(); }
void set_graphs_enabled(bool enabled) { plugin().set_graphs_enabled(enabled); }

bool emu_built() {
#ifdef PIXOOD_HAVE_CUDA_EMU
  return true;
#else
  return false;
#endif
}

std::string emu_plugin_path() {
  if (const char* env = std::getenv("PIXOOD_CUDA_EMU_PLUGIN"); env != nullptr && *env != '\0') return env;
  return beside_library("libpixood_cuda_emu.so");
}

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
  return emu_plugin().make_backend();
}

const emu::EmuApi& emu_control() {
  emu_plugin();
  static const emu::EmuApi* api = [] {
    const auto entry = reinterpret_cast<const emu::EmuApi* (*)()>(dlsym(emu_plugin_state().lib, emu::kEmuApiEntry));
    return entry ? entry() : nullptr;
  }();
  PIXOOD_CHECK(api != nullptr && api->abi == emu::kEmuApiAbi, "the cuda-emu plugin {} has no control table {} of ABI {}",
               emu_plugin_path(), emu::kEmuApiEntry, emu::kEmuApiAbi);
  return *api;
}

void set_emu_graphs_enabled(bool enabled) { emu_plugin().set_graphs_enabled(enabled); }

}  // namespace pixood::cuda_plugin
