// NVIDIA GPU power through NVML, loaded at run time (dlopen "libnvidia-ml.so.1": no build dependency). Board power
// (nvmlDeviceGetPowerUsage, mW) is sampled on a background thread; the total-energy counter
// (nvmlDeviceGetTotalEnergyConsumption, mJ, Volta and newer) is read at both ends of the window where supported.
// The function table is injectable so that the sampling and integration are tested without a GPU.
#pragma once
#include <memory>
#include <optional>
#include <string>

#include "bench/energy/sensor.h"

namespace pixood::bench {

// The NVML entry points used, with NVML's C signatures (nvmlReturn_t = int, 0 = NVML_SUCCESS; nvmlDevice_t is an
// opaque pointer).
struct NvmlApi {
  using Device = void*;
  int (*init)() = nullptr;                                      // nvmlInit_v2
  int (*shutdown)() = nullptr;                                  // nvmlShutdown
  int (*device_count)(unsigned*) = nullptr;                     // nvmlDeviceGetCount_v2
  int (*handle_by_index)(unsigned, Device*) = nullptr;          // nvmlDeviceGetHandleByIndex_v2
  int (*name)(Device, char*, unsigned) = nullptr;               // nvmlDeviceGetName
  int (*power_usage)(Device, unsigned*) = nullptr;              // nvmlDeviceGetPowerUsage (mW)
  int (*total_energy)(Device, unsigned long long*) = nullptr;   // nvmlDeviceGetTotalEnergyConsumption (mJ); optional
  const char* (*error_string)(int) = nullptr;                   // nvmlErrorString; optional
  std::shared_ptr<void> library;                                // keeps the dlopen handle (dlclose at the end)
};

inline constexpr int kNvmlSuccess = 0;

// dlopen + dlsym of every entry point; nullopt with `reason` (dlerror's text, or the missing symbol) on failure.
std::optional<NvmlApi> load_nvml(const std::string& library_path, std::string* reason);
// Initialises NVML and opens GPU `gpu_index`; null with `reason` when that fails (no driver, no such GPU, power
// readings not supported).
std::unique_ptr<EnergySensor> make_nvml_sensor(NvmlApi api, int gpu_index, int interval_ms, std::string* reason);

}  // namespace pixood::bench
