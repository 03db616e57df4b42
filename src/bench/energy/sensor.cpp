// Choosing an energy sensor.
#include "bench/energy/sensor.h"

#include "core/check.h"

namespace pixood::bench {

SensorChoice open_energy_sensor(const EnergyOptions& o) {
  SensorChoice c;
  const std::string& m = o.mode;
  PIXOOD_CHECK(m == "auto" || m == "none" || m == "nvml" || m == "tegrastats" || m == "rapl",
               "--energy: '{}' is none of auto, none, nvml, tegrastats, rapl", m);
  if (m == "none") {
    c.unavailable.push_back("energy measurement switched off (--energy none)");
    return c;
  }
  auto attempt = [&](const std::string& name, auto open) {
    if (c.sensor) return;
    std::string reason;
    c.sensor = open(o, &reason);
    if (!c.sensor) c.unavailable.push_back(name + ": " + reason);
  };
  if (m == "auto" || m == "tegrastats") attempt("tegrastats", open_tegrastats_sensor);
  if (m == "auto" || m == "rapl") attempt("rapl", open_rapl_sensor);
  if (m == "nvml") attempt("nvml", open_nvml_sensor);
  if (m == "auto" && !c.sensor) {
    if (o.pipeline_on_gpu) {
      attempt("nvml", open_nvml_sensor);
    } else {
      c.unavailable.push_back("nvml: not used in auto mode: the pipeline runs on the CPU, so a GPU's board power "
                              "is not its energy (ask for it with --energy nvml)");
    }
  }
  return c;
}

}  // namespace pixood::bench
