// The machine a benchmark ran on: CPU model, cores, the instruction-set extensions that matter for the kernels,
// the board (device-tree model, e.g. a Jetson), the OS.
#pragma once
#include <string>
#include <vector>

namespace pixood::bench {

struct MachineInfo {
  std::string cpu_model;          // "model name" (x86), else the device-tree model / "CPU implementer/part" (ARM)
  int physical_cores = 0;         // distinct (physical id, core id) pairs; the logical count when not listed
  int logical_cpus = 0;           // processors listed in /proc/cpuinfo (or hardware_concurrency)
  std::vector<std::string> isa;   // the relevant extensions present (avx2, avx512f, avx512_bf16, amx_bf16, asimd, sve…)
  std::string board;              // /sys/firmware/devicetree/base/model or /sys/devices/virtual/dmi/id/product_name
  std::string os;                 // uname: sysname release machine
};

// Fields read from /proc/cpuinfo text (cpu_model, physical_cores, logical_cpus, isa).
MachineInfo parse_cpuinfo(const std::string& cpuinfo);
// This machine (/proc/cpuinfo, /sys, uname).
MachineInfo machine_info();

}  // namespace pixood::bench
