// Energy sensors behind one interface: NVIDIA GPUs (NVML, loaded at run time), Jetson (tegrastats rails) and the
// CPU package (Linux powercap / RAPL). A sensor measures a window (start … stop); the caller turns that into energy
// per frame. Where no sensor is readable there is no reading and a reason for each sensor tried: never a figure.
#pragma once
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace pixood::bench {

struct EnergyReading {
  std::string sensor;       // "nvml" | "tegrastats" | "rapl"
  std::string description;  // what was measured, e.g. "NVML board power, GPU 0 (NVIDIA H100 80GB HBM3)"
  double duration_s = 0;    // the window
  size_t samples = 0;       // readings inside the window
  std::optional<double> mean_power_w;      // mean over the window's readings
  std::optional<double> counter_energy_j;  // Δ of a hardware energy counter over the window
  std::string total_rail;                  // tegrastats: the module input rail (VDD_IN, POM_5V_IN, or a sum)
  std::optional<double> total_mean_power_w;
  std::vector<std::string> notes;          // caveats (failed reads, what the rail covers)
};

class EnergySensor {
 public:
  virtual ~EnergySensor() = default;
  virtual std::string name() const = 0;         // "nvml" | "tegrastats" | "rapl"
  virtual std::string description() const = 0;  // the device / rail it reads
  virtual void start() = 0;
  // The window's reading; nullopt (with `reason` set) when nothing usable was read in it.
  virtual std::optional<EnergyReading> stop(std::string* reason) = 0;
};

struct EnergyOptions {
  std::string mode = "auto";  // auto | none | nvml | tegrastats | rapl
  std::string tegrastats_log;                       // read this log (appended to during the run) instead of spawning
  std::string tegrastats_program = "tegrastats";    // spawned as PROGRAM --interval MS (found on PATH)
  std::string nvml_library = "libnvidia-ml.so.1";   // dlopen()ed at run time
  std::string powercap_root = "/sys/class/powercap";
  int interval_ms = 100;
  int gpu_index = 0;
  // Whether the benchmarked pipeline computes on an NVIDIA GPU. auto mode skips NVML otherwise: a GPU's board
  // power says nothing about a CPU pipeline.
  bool pipeline_on_gpu = false;
};

struct SensorChoice {
  std::unique_ptr<EnergySensor> sensor;  // null: none available
  std::vector<std::string> unavailable;  // "nvml: <reason>" for each sensor tried and not used
};

// auto: tegrastats (a Jetson: the paper's VDD_GPU_SOC), else RAPL, else NVML when the pipeline runs on the GPU.
// A named mode tries only that sensor; none tries nothing. Throws only for an unknown mode.
SensorChoice open_energy_sensor(const EnergyOptions& options);

// Sensor factories (each returns null and sets *reason when its sensor is not readable here).
std::unique_ptr<EnergySensor> open_rapl_sensor(const EnergyOptions& options, std::string* reason);
std::unique_ptr<EnergySensor> open_tegrastats_sensor(const EnergyOptions& options, std::string* reason);
std::unique_ptr<EnergySensor> open_nvml_sensor(const EnergyOptions& options, std::string* reason);

}  // namespace pixood::bench
