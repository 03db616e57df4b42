// Jetson power rails from tegrastats: the parser (every known output style) and two sensors: a live one that
// spawns `tegrastats --interval MS` and reads its lines, and one that reads the lines appended to a log file
// (`tegrastats --interval 100 --logfile FILE`, often run as root) during the window.
#pragma once
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "bench/energy/sensor.h"

namespace pixood::bench {

struct TegraRail {
  std::string name;       // VDD_GPU_SOC, VDD_IN, POM_5V_IN, GPU …
  double current_mw = 0;  // the reading at print time
  double average_mw = 0;  // tegrastats' running average since it started
};

// The rails of one tegrastats line: every "NAME cur/avg" pair with both numbers bare (L4T 32: "POM_5V_IN 2167/2167")
// or in mW (L4T 34+: "VDD_GPU_SOC 1234mW/1300mW"). RAM/SWAP/IRAM ("…/…MB", "…kB") and the rest are skipped.
// Empty when the line has no rail.
std::vector<TegraRail> parse_tegrastats_rails(std::string_view line);

struct TegraPower {
  std::string gpu_rail;  // VDD_GPU_SOC (Orin) | VDD_CPU_GPU_CV (Orin NX/Nano, Xavier NX) | VDD_SYS_GPU (TX2) |
                         // POM_5V_GPU (Nano) | GPU (AGX Xavier)
  double gpu_mw = 0;
  std::string total_rail;  // VDD_IN | POM_5V_IN | "sum of A+B+…" (boards without an input rail, e.g. AGX Orin)
  double total_mw = 0;
};
// The GPU rail (the paper's VDD_GPU_SOC where present) and the total; nullopt when the line has no GPU rail.
std::optional<TegraPower> tegra_power(const std::vector<TegraRail>& rails);

// Means over a window's lines (current values), as an EnergyReading; nullopt with `reason` when none has a GPU
// rail. `source` names where the lines came from.
std::optional<EnergyReading> tegra_reading(const std::vector<std::string>& lines, double duration_s,
                                           const std::string& source, std::string* reason);

}  // namespace pixood::bench
