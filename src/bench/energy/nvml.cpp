// NVML power sensor.
#include "bench/energy/nvml.h"

#include <dlfcn.h>
#include <fmt/format.h>

#include <cstring>

#include "bench/energy/sampler.h"

namespace pixood::bench {

namespace {

std::string nvml_error(const NvmlApi& api, int code) {
  if (api.error_string) {
    const char* s = api.error_string(code);
    if (s) return fmt::format("{} (NVML error {})", s, code);
  }
  return fmt::format("NVML error {}", code);
}

class NvmlSensor : public EnergySensor {
 public:
  NvmlSensor(NvmlApi api, NvmlApi::Device device, int index, std::string gpu_name, bool has_counter, int interval_ms)
      : api_(std::move(api)), device_(device), index_(index), gpu_name_(std::move(gpu_name)), has_counter_(has_counter),
        sampler_([this]() -> std::optional<std::vector<double>> {
          unsigned mw = 0;
          if (api_.power_usage(device_, &mw) != kNvmlSuccess) return std::nullopt;
          return std::vector<double>{mw * 1e-3};
        }, std::chrono::milliseconds(interval_ms)) {}
  ~NvmlSensor() override {
    if (sampler_.active()) sampler_.stop();
    api_.shutdown();
  }

  std::string name() const override { return "nvml"; }
  std::string description() const override {
    return fmt::format("NVML board power, GPU {} ({}): GPU die, memory and on-board regulators", index_, gpu_name_);
  }
  void start() override {
    counter_start_ = read_counter();
    sampler_.start();
  }
  std::optional<EnergyReading> stop(std::string* reason) override {
    const std::vector<Sample> samples = sampler_.stop();
    const std::optional<unsigned long long> counter_end = read_counter();
    if (samples.empty()) {
      *reason = fmt::format("every nvmlDeviceGetPowerUsage call in the window failed ({})", sampler_.failed_reads());
      return std::nullopt;
    }
    EnergyReading r;
    r.sensor = name();
    r.description = description();
    r.duration_s = sampler_.elapsed_s();
    r.samples = samples.size();
    r.mean_power_w = mean_value(samples);
    if (counter_start_ && counter_end && *counter_end >= *counter_start_) {
      r.counter_energy_j = static_cast<double>(*counter_end - *counter_start_) * 1e-3;
    } else if (!has_counter_) {
      r.notes.push_back("no total-energy counter on this GPU (pre-Volta): power samples only");
    }
    if (sampler_.failed_reads() > 0) r.notes.push_back(fmt::format("{} failed power reading(s)", sampler_.failed_reads()));
    return r;
  }

 private:
  std::optional<unsigned long long> read_counter() const {
    if (!has_counter_) return std::nullopt;
    unsigned long long mj = 0;
    if (api_.total_energy(device_, &mj) != kNvmlSuccess) return std::nullopt;
    return mj;
  }

  NvmlApi api_;
  NvmlApi::Device device_;
  int index_;
  std::string gpu_name_;
  bool has_counter_;
  std::optional<unsigned long long> counter_start_;
  PeriodicSampler sampler_;
};

template <class Fn>
bool bind(void* lib, const char* symbol, Fn& fn, std::string* missing) {
  void* p = dlsym(lib, symbol);
  if (!p) {
    *missing = symbol;
    return false;
  }
  static_assert(sizeof(fn) == sizeof(p));
  std::memcpy(&fn, &p, sizeof(p));  // POSIX: a dlsym'd object pointer converts to the function it names
  return true;
}

}  // namespace

std::optional<NvmlApi> load_nvml(const std::string& path, std::string* reason) {
  void* lib = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!lib) {
    const char* e = dlerror();
    *reason = fmt::format("cannot load {} ({}): no NVIDIA driver here", path, e ? e : "dlopen failed");
    return std::nullopt;
  }
  NvmlApi api;
  api.library = std::shared_ptr<void>(lib, [](void* h) { dlclose(h); });
  std::string missing;
  if (!bind(lib, "nvmlInit_v2", api.init, &missing) || !bind(lib, "nvmlShutdown", api.shutdown, &missing) ||
      !bind(lib, "nvmlDeviceGetCount_v2", api.device_count, &missing) ||
      !bind(lib, "nvmlDeviceGetHandleByIndex_v2", api.handle_by_index, &missing) ||
      !bind(lib, "nvmlDeviceGetName", api.name, &missing) ||
      !bind(lib, "nvmlDeviceGetPowerUsage", api.power_usage, &missing)) {
    *reason = fmt::format("{} lacks {}: not a usable NVML library", path, missing);
    return std::nullopt;
  }
  bind(lib, "nvmlDeviceGetTotalEnergyConsumption", api.total_energy, &missing);
  bind(lib, "nvmlErrorString", api.error_string, &missing);
  return api;
}

std::unique_ptr<EnergySensor> make_nvml_sensor(NvmlApi api, int gpu_index, int interval_ms, std::string* reason) {
  int rc = api.init();
  if (rc != kNvmlSuccess) {
    *reason = "nvmlInit failed: " + nvml_error(api, rc);
    return nullptr;
  }
  auto fail = [&](std::string why) -> std::unique_ptr<EnergySensor> {
    api.shutdown();
    *reason = std::move(why);
    return nullptr;
  };
  unsigned count = 0;
  rc = api.device_count(&count);
  if (rc != kNvmlSuccess) return fail("nvmlDeviceGetCount failed: " + nvml_error(api, rc));
  if (count == 0) return fail("NVML sees no GPU");
  if (gpu_index < 0 || static_cast<unsigned>(gpu_index) >= count)
    return fail(fmt::format("GPU {} does not exist (NVML sees {})", gpu_index, count));
  NvmlApi::Device dev = nullptr;
  rc = api.handle_by_index(static_cast<unsigned>(gpu_index), &dev);
  if (rc != kNvmlSuccess) return fail(fmt::format("nvmlDeviceGetHandleByIndex({}) failed: {}", gpu_index, nvml_error(api, rc)));
  char name[96] = {};
  rc = api.name(dev, name, sizeof(name));
  const std::string gpu_name = rc == kNvmlSuccess ? std::string(name) : std::string("unnamed GPU");
  unsigned mw = 0;
  rc = api.power_usage(dev, &mw);
  if (rc != kNvmlSuccess) return fail(fmt::format("{}: power readings not available: {}", gpu_name, nvml_error(api, rc)));
  unsigned long long mj = 0;
  const bool counter = api.total_energy && api.total_energy(dev, &mj) == kNvmlSuccess;
  return std::make_unique<NvmlSensor>(std::move(api), dev, gpu_index, gpu_name, counter, interval_ms);
}

std::unique_ptr<EnergySensor> open_nvml_sensor(const EnergyOptions& options, std::string* reason) {
  std::optional<NvmlApi> api = load_nvml(options.nvml_library, reason);
  if (!api) return nullptr;
  return make_nvml_sensor(std::move(*api), options.gpu_index, options.interval_ms, reason);
}

}  // namespace pixood::bench
