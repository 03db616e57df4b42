// RAPL package energy through powercap.
#include "bench/energy/rapl.h"

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>

#include "bench/energy/sampler.h"
#include "bench/energy/sensor.h"

namespace pixood::bench {

namespace {

namespace fs = std::filesystem;

// The whole file as one unsigned decimal number; sets *error to what went wrong.
std::optional<double> read_number(const std::string& path, std::string* error = nullptr) {
  std::ifstream f(path);
  if (!f) {
    const int e = errno;
    if (error) *error = fmt::format("{}{}", std::strerror(e), e == EACCES ? "; root-only on most kernels since 2020" : "");
    return std::nullopt;
  }
  std::string s;
  f >> s;
  if (s.empty() || !std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    if (error) *error = "not a number";
    return std::nullopt;
  }
  return std::stod(s);
}

bool is_package_zone(const std::string& name) {
  const std::string prefix = "intel-rapl:";
  if (name.rfind(prefix, 0) != 0 || name.size() == prefix.size()) return false;
  return std::all_of(name.begin() + static_cast<long>(prefix.size()), name.end(), [](char c) { return c >= '0' && c <= '9'; });
}

class RaplSensor : public EnergySensor {
 public:
  RaplSensor(std::vector<RaplZone> zones, int interval_ms)
      : zones_(std::move(zones)),
        sampler_([this]() -> std::optional<std::vector<double>> {
          std::vector<double> v;
          for (const RaplZone& z : zones_) {
            const auto e = read_energy_uj(z);
            if (!e) return std::nullopt;
            v.push_back(*e);
          }
          return v;
        }, std::chrono::milliseconds(interval_ms)) {}

  std::string name() const override { return "rapl"; }
  std::string description() const override {
    std::string names;
    for (const RaplZone& z : zones_) names += (names.empty() ? "" : " + ") + z.name;
    return fmt::format("RAPL CPU energy counter via powercap ({}: package incl. cores, caches, uncore; not DRAM)", names);
  }
  void start() override { sampler_.start(); }
  std::optional<EnergyReading> stop(std::string* reason) override {
    const std::vector<Sample> samples = sampler_.stop();
    if (samples.size() < 2) {
      *reason = fmt::format("fewer than two readable energy_uj readings in the window ({} failed)", sampler_.failed_reads());
      return std::nullopt;
    }
    EnergyReading r;
    r.sensor = name();
    r.description = description();
    r.duration_s = samples.back().t_s - samples.front().t_s;
    r.samples = samples.size();
    double uj = 0;
    for (size_t z = 0; z < zones_.size(); ++z) {
      std::vector<double> counter;
      for (const Sample& s : samples) counter.push_back(s.values[z]);
      uj += counter_increase(counter, zones_[z].max_range_uj);
    }
    r.counter_energy_j = uj * 1e-6;
    if (r.duration_s > 0) r.mean_power_w = *r.counter_energy_j / r.duration_s;
    if (sampler_.failed_reads() > 0) r.notes.push_back(fmt::format("{} failed reading(s)", sampler_.failed_reads()));
    return r;
  }

 private:
  std::vector<RaplZone> zones_;
  PeriodicSampler sampler_;
};

}  // namespace

std::optional<double> read_energy_uj(const RaplZone& zone) { return read_number(zone.dir + "/energy_uj"); }

std::vector<RaplZone> find_rapl_zones(const std::string& root, std::string* reason) {
  std::vector<RaplZone> zones;
  std::error_code ec;
  if (!fs::is_directory(root, ec)) {
    *reason = fmt::format("{} does not exist (no powercap in this kernel or container)", root);
    return zones;
  }
  std::vector<std::string> dirs;
  for (const auto& e : fs::directory_iterator(root, ec)) {
    if (is_package_zone(e.path().filename().string())) dirs.push_back(e.path().string());
  }
  std::sort(dirs.begin(), dirs.end());
  if (dirs.empty()) {
    *reason = fmt::format("no intel-rapl:N zone under {} (no RAPL driver: not an x86 CPU, or a VM without it)", root);
    return zones;
  }
  std::vector<std::string> problems;
  for (const std::string& d : dirs) {
    std::ifstream nf(d + "/name");
    std::string name;
    if (!(nf >> name)) name = fs::path(d).filename().string();
    // psys (the whole platform, on some laptops) overlaps the packages: summing it would count twice.
    if (name.rfind("package", 0) != 0 && name.rfind("intel-rapl", 0) != 0) continue;
    std::string error;
    if (!read_number(d + "/energy_uj", &error)) {
      problems.push_back(fmt::format("{}/energy_uj is not readable ({})", d, error));
      continue;
    }
    const auto range = read_number(d + "/max_energy_range_uj");
    if (!range || *range <= 0) {
      problems.push_back(fmt::format("{}/max_energy_range_uj is missing or not positive", d));
      continue;
    }
    zones.push_back({d, name, *range});
  }
  if (zones.empty() && problems.empty()) {
    *reason = fmt::format("no package zone under {} (only {})", root, fs::path(dirs.front()).filename().string());
    return zones;
  }
  // A partial sum would understate the energy: all packages or nothing.
  if (!problems.empty()) {
    zones.clear();
    *reason = problems.front();
    for (size_t i = 1; i < problems.size(); ++i) *reason += "; " + problems[i];
  }
  return zones;
}

std::unique_ptr<EnergySensor> open_rapl_sensor(const EnergyOptions& options, std::string* reason) {
  std::vector<RaplZone> zones = find_rapl_zones(options.powercap_root, reason);
  if (zones.empty()) return nullptr;
  return std::make_unique<RaplSensor>(std::move(zones), options.interval_ms);
}

}  // namespace pixood::bench
