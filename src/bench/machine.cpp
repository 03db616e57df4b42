// Machine description for benchmark reports.
#include "bench/machine.h"

#include <sys/utsname.h>

#include <algorithm>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

namespace pixood::bench {

namespace {

// Extensions the CPU kernels (oneDNN, Highway) can use, in the order printed.
constexpr const char* kIsaOfInterest[] = {
    "sse4_2",   "avx",         "avx2",        "fma",      "f16c",     "avx512f",  "avx512bw", "avx512vl",
    "avx512_vnni", "avx512_bf16", "avx512_fp16", "avx_vnni", "amx_tile", "amx_bf16", "amx_int8",
    // ARM (the "Features" line)
    "asimd",    "fphp",        "asimdhp",     "asimddp",  "sve",      "sve2",     "bf16",     "i8mm"};

std::string trim(std::string s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  const auto e = s.find_last_not_of(" \t\r\n");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

std::string read_first_line(const std::string& path) {
  std::ifstream f(path);
  std::string s;
  if (!f || !std::getline(f, s)) return {};
  s.erase(std::remove(s.begin(), s.end(), '\0'), s.end());  // device-tree strings end in NUL
  return trim(s);
}

}  // namespace

MachineInfo parse_cpuinfo(const std::string& text) {
  MachineInfo m;
  std::istringstream in(text);
  std::string line, physical_id = "0", implementer, part;
  std::set<std::pair<std::string, std::string>> cores;
  std::set<std::string> flags;
  while (std::getline(in, line)) {
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    const std::string key = trim(line.substr(0, colon)), value = trim(line.substr(colon + 1));
    if (key == "processor") {
      ++m.logical_cpus;
    } else if (key == "model name" && m.cpu_model.empty()) {
      m.cpu_model = value;
    } else if (key == "physical id") {
      physical_id = value;
    } else if (key == "core id") {
      cores.emplace(physical_id, value);
    } else if ((key == "flags" || key == "Features") && flags.empty()) {
      std::istringstream f(value);
      for (std::string w; f >> w;) flags.insert(w);
    } else if (key == "CPU implementer" && implementer.empty()) {
      implementer = value;
    } else if (key == "CPU part" && part.empty()) {
      part = value;
    }
  }
  if (m.cpu_model.empty() && !implementer.empty()) m.cpu_model = "CPU implementer " + implementer + " part " + part;
  m.physical_cores = cores.empty() ? m.logical_cpus : static_cast<int>(cores.size());
  for (const char* f : kIsaOfInterest)
    if (flags.count(f)) m.isa.emplace_back(f);
  return m;
}

MachineInfo machine_info() {
  std::ifstream f("/proc/cpuinfo");
  std::stringstream ss;
  if (f) ss << f.rdbuf();
  MachineInfo m = parse_cpuinfo(ss.str());
  if (m.logical_cpus == 0) m.logical_cpus = static_cast<int>(std::thread::hardware_concurrency());
  if (m.physical_cores == 0) m.physical_cores = m.logical_cpus;
  m.board = read_first_line("/sys/firmware/devicetree/base/model");
  if (m.board.empty()) m.board = read_first_line("/sys/devices/virtual/dmi/id/product_name");
  if (m.cpu_model.empty() || m.cpu_model.rfind("CPU implementer", 0) == 0) {
    if (!m.board.empty()) m.cpu_model = m.board + (m.cpu_model.empty() ? "" : " (" + m.cpu_model + ")");
  }
  utsname u{};
  if (uname(&u) == 0) m.os = std::string(u.sysname) + " " + u.release + " " + u.machine;
  return m;
}

}  // namespace pixood::bench
