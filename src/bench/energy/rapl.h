// CPU package energy from Linux powercap (RAPL): /sys/class/powercap/intel-rapl:N/energy_uj, a µJ counter that
// wraps at max_energy_range_uj. Often root-only (mode 0400 since the 2020 PLATYPUS fix); then not available.
#pragma once
#include <optional>
#include <string>
#include <vector>

namespace pixood::bench {

struct RaplZone {
  std::string dir;          // the zone's folder
  std::string name;         // its "name" file: package-0, package-1, psys …
  double max_range_uj = 0;  // max_energy_range_uj
};

// The package zones under `root`: top-level intel-rapl:N named package-N (sub-zones core/uncore/dram are parts of
// a package and psys overlaps them, so they are left out). Empty with `reason` set when there is none, or when
// any package's energy_uj or max_energy_range_uj is unreadable (a partial sum would understate the energy).
std::vector<RaplZone> find_rapl_zones(const std::string& root, std::string* reason);
// energy_uj of a zone in µJ; nullopt when unreadable or malformed.
std::optional<double> read_energy_uj(const RaplZone& zone);

}  // namespace pixood::bench
