// The cuda backend's descriptor in the library and the driver probe (probe.h).
#include "backend/cuda/probe.h"

#include <dlfcn.h>

#include <filesystem>

#include "backend/backend.h"
#include "backend/cuda/capabilities.h"
#include "backend/descriptor.h"
#include "backend/plugin_loader.h"
#include "core/check.h"

#ifndef PIXOOD_CUDA_PLUGIN_FILE  // the plugin's file name (src/CMakeLists.txt)
#define PIXOOD_CUDA_PLUGIN_FILE "libpixood_cuda.so"
#endif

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

const PixoodBackendTable& plugin() {
  PIXOOD_CHECK(built(), "{}", probe().status);
  return load_backend_plugin(plugin_path());
}

// Why the registry cannot offer cuda, or what GPU 0 is.
std::string registry_status() {
  if (!built()) return "this build has no CUDA: configure with -DPIXOOD_CUDA=ON";
  if (device_count() == 0) return "built with CUDA, but no usable GPU: " + device_status();
  return device_status();
}

}  // namespace

bool built() {
#ifdef PIXOOD_HAVE_CUDA
  return true;
#else
  return false;
#endif
}

int device_count() { return probe().usable; }
std::string device_status() { return probe().status; }
std::string plugin_path() { return plugin_file("PIXOOD_CUDA_PLUGIN", PIXOOD_CUDA_PLUGIN_FILE); }

std::shared_ptr<Backend> make_backend() {
  PIXOOD_CHECK(device_count() > 0, "the cuda backend has no device: {}", device_status());
  return make_with(plugin());
}

std::string plugin_device_status() {
  const PixoodBackendTable& t = plugin();
  char buf[1024] = {};
  t.status(buf, sizeof buf);
  return buf;
}

bool graphs_enabled() { return plugin_graphs_enabled(plugin(), plugin_path()); }
void set_graphs_enabled(bool enabled) { set_plugin_graphs_enabled(plugin(), enabled, plugin_path()); }

}  // namespace pixood::cuda_plugin

// The descriptor the library registers (src/CMakeLists.txt lists it): probed here, made by the plugin.
extern "C" const PixoodBackendTable* pixood_backend_cuda(void) {
  using namespace pixood;
  static const PixoodBackendTable table = forwarding_table<cuda_plugin::plugin>(
      "cuda", cuda::precision_mask(), [] { return cuda_plugin::device_count(); },
      [](char* buf, size_t size) { return copy_c_string(cuda_plugin::registry_status(), buf, size); });
  return &table;
}
