// Energy sensors: tegrastats parsing on recorded-format fixtures (every Jetson generation), the log and live
// (fake program) tegrastats sensors, RAPL on powercap trees built in a temp dir (wrap-around included), NVML
// through a fake function table, the periodic sampler and the integrations, and sensor selection.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "bench/energy/nvml.h"
#include "bench/energy/rapl.h"
#include "bench/energy/sampler.h"
#include "bench/energy/sensor.h"
#include "bench/energy/tegrastats.h"
#include "pixood/error.h"
#include "support/test_support.h"

namespace pixood::bench {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

std::vector<std::string> lines_of(const fs::path& p) {
  std::ifstream f(p);
  std::vector<std::string> out;
  for (std::string l; std::getline(f, l);) out.push_back(l);
  return out;
}

std::vector<std::string> fixture_lines(const std::string& name) { return lines_of(test::fixture("energy/" + name)); }

void write_text(const fs::path& p, const std::string& text) {
  const fs::path tmp = p.string() + ".tmp";
  {
    std::ofstream f(tmp);
    f << text;
  }
  fs::rename(tmp, p);  // atomic: a sampler never reads a half-written value
}

// ---- tegrastats ----

TEST(Tegrastats, ParsesRailsOfEveryGeneration) {
  const auto orin5 = parse_tegrastats_rails(fixture_lines("tegrastats_agx_orin_jp5.log")[0]);
  ASSERT_EQ(orin5.size(), 6u);  // VDD_GPU_SOC VDD_CPU_CV VIN_SYS_5V0 NC VDDQ_VDD2_1V8AO NC
  EXPECT_EQ(orin5[0].name, "VDD_GPU_SOC");
  EXPECT_DOUBLE_EQ(orin5[0].current_mw, 32944);
  EXPECT_DOUBLE_EQ(orin5[0].average_mw, 31202);
  EXPECT_EQ(orin5[4].name, "VDDQ_VDD2_1V8AO");

  const auto nx = parse_tegrastats_rails(fixture_lines("tegrastats_xavier_nx_l4t32.log")[0]);  // bare numbers
  ASSERT_EQ(nx.size(), 3u);
  EXPECT_EQ(nx[0].name, "VDD_IN");
  EXPECT_DOUBLE_EQ(nx[0].current_mw, 9312);
  EXPECT_DOUBLE_EQ(nx[0].average_mw, 8874);

  const auto nano = parse_tegrastats_rails(fixture_lines("tegrastats_nano_l4t32.log")[0]);  // IRAM 0/252kB skipped
  ASSERT_EQ(nano.size(), 3u);
  EXPECT_EQ(nano[1].name, "POM_5V_GPU");
  EXPECT_DOUBLE_EQ(nano[1].current_mw, 3178);
}

TEST(Tegrastats, SkipsWhatIsNotARail) {
  EXPECT_TRUE(parse_tegrastats_rails("RAM 2448/30536MB (lfb 6359x4MB) SWAP 0/15268MB (cached 0MB)").empty());
  EXPECT_TRUE(parse_tegrastats_rails("IRAM 0/252kB(lfb 252kB) EMC_FREQ 0%@3199 GR3D_FREQ 0%@[0,0]").empty());
  EXPECT_TRUE(parse_tegrastats_rails("VDD_IN 1234mW/1300 VDD_GPU 12/x").empty());  // mixed units, not a number
  EXPECT_TRUE(parse_tegrastats_rails("").empty());
  EXPECT_TRUE(parse_tegrastats_rails("vdd_gpu 100/100 VDD_GPU_SOC .5mW/1mW").empty());
  const auto r = parse_tegrastats_rails("VDD_GPU_SOC 1234mW/1300mW\r\n");
  ASSERT_EQ(r.size(), 1u);
  EXPECT_DOUBLE_EQ(r[0].current_mw, 1234);
}

struct RailCase {
  const char* file;
  const char* gpu_rail;
  const char* total_rail;
  double gpu_mean_mw, total_mean_mw;
  size_t lines_with_rails;
};

TEST(Tegrastats, MeansOverEachFixture) {
  // Means computed by hand from the fixtures (see tests/fixtures/energy/README.md).
  const RailCase cases[] = {
      {"tegrastats_agx_orin_jp5.log", "VDD_GPU_SOC", "sum of VDD_GPU_SOC+VDD_CPU_CV+VIN_SYS_5V0+VDDQ_VDD2_1V8AO", 33000, 45150, 5},
      {"tegrastats_agx_orin_jp6.log", "VDD_GPU_SOC", "sum of VDD_GPU_SOC+VDD_CPU_CV+VIN_SYS_5V0", 30000, 39600, 4},
      {"tegrastats_orin_nano_jp6.log", "VDD_CPU_GPU_CV", "VDD_IN", 4850, 11800, 3},
      {"tegrastats_agx_xavier_jp5.log", "GPU", "sum of GPU+CPU+SOC+CV+VDDRQ+SYS5V", 18000, 29200, 3},
      {"tegrastats_xavier_nx_l4t32.log", "VDD_CPU_GPU_CV", "VDD_IN", 4600, 9300, 4},
      {"tegrastats_nano_l4t32.log", "POM_5V_GPU", "POM_5V_IN", 3150, 6850, 4},
  };
  for (const RailCase& c : cases) {
    SCOPED_TRACE(c.file);
    const auto lines = fixture_lines(c.file);
    const auto p = tegra_power(parse_tegrastats_rails(lines[0]));
    ASSERT_TRUE(p.has_value());
    EXPECT_EQ(p->gpu_rail, c.gpu_rail);
    EXPECT_EQ(p->total_rail, c.total_rail);
    std::string reason;
    const auto r = tegra_reading(lines, 0.5, c.file, &reason);
    ASSERT_TRUE(r.has_value()) << reason;
    EXPECT_EQ(r->sensor, "tegrastats");
    EXPECT_EQ(r->samples, c.lines_with_rails);
    EXPECT_NEAR(*r->mean_power_w, c.gpu_mean_mw * 1e-3, 1e-9);
    EXPECT_NEAR(*r->total_mean_power_w, c.total_mean_mw * 1e-3, 1e-9);
    EXPECT_EQ(r->total_rail, c.total_rail);
    EXPECT_THAT(r->description, HasSubstr(c.gpu_rail));
  }
}

TEST(Tegrastats, NoGpuRailIsNoReading) {
  std::string reason;
  EXPECT_FALSE(tegra_reading({}, 0.05, "x", &reason).has_value());
  EXPECT_THAT(reason, HasSubstr("no tegrastats line"));
  EXPECT_FALSE(tegra_reading({"RAM 1/2MB", "VDD_SOC 100mW/100mW"}, 1, "x", &reason).has_value());
  EXPECT_THAT(reason, HasSubstr("none of the 2"));
}

TEST(Tegrastats, LogSensorReadsOnlyLinesAppendedInTheWindow) {
  test::TempDir tmp;
  const fs::path log = tmp / "tegrastats.log";
  // An old line with another value: it was written before the window and must not count.
  write_text(log, "RAM 1/2MB VDD_GPU_SOC 99999mW/99999mW\n");
  EnergyOptions o;
  o.mode = "tegrastats";
  o.tegrastats_log = log.string();
  SensorChoice c = open_energy_sensor(o);
  ASSERT_TRUE(c.sensor) << ::testing::PrintToString(c.unavailable);
  c.sensor->start();
  {
    std::ofstream f(log, std::ios::app);
    for (const std::string& l : fixture_lines("tegrastats_agx_orin_jp5.log")) f << l << "\n";
    f << "RAM 1/2MB VDD_GPU_SOC 77777mW/77";  // a half-written last line is left for the next window
  }
  std::string reason;
  const auto r = c.sensor->stop(&reason);
  ASSERT_TRUE(r.has_value()) << reason;
  EXPECT_EQ(r->samples, 5u);
  EXPECT_NEAR(*r->mean_power_w, 33.0, 1e-9);
  EXPECT_THAT(r->description, HasSubstr("VDD_GPU_SOC"));
  c.sensor->start();  // nothing appended now
  EXPECT_FALSE(c.sensor->stop(&reason).has_value());
  EXPECT_THAT(reason, HasSubstr("no line was appended"));
}

// A stand-in for tegrastats: checks its arguments, then prints the fixture's lines every 20 ms.
fs::path fake_tegrastats(const test::TempDir& tmp, const std::string& fixture_name, const std::string& body = {}) {
  const fs::path p = tmp / "tegrastats";
  std::ofstream f(p);
  f << "#!/bin/sh\n";
  if (!body.empty()) {
    f << body;
  } else {
    f << "[ \"$1\" = --interval ] && [ \"$2\" = 100 ] || { echo \"bad args: $*\"; exit 3; }\n"
      << "while true; do while IFS= read -r l; do printf '%s\\n' \"$l\"; sleep 0.02; done < '"
      << test::fixture("energy/" + fixture_name).string() << "'; done\n";
  }
  f.close();
  fs::permissions(p, fs::perms::owner_all);
  return p;
}

TEST(Tegrastats, LiveSensorSpawnsTheProgram) {
  test::TempDir tmp;
  EnergyOptions o;
  o.mode = "tegrastats";
  o.tegrastats_program = fake_tegrastats(tmp, "tegrastats_orin_nano_jp6.log").string();
  SensorChoice c = open_energy_sensor(o);
  ASSERT_TRUE(c.sensor) << ::testing::PrintToString(c.unavailable);
  EXPECT_EQ(c.sensor->name(), "tegrastats");
  c.sensor->start();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  std::string reason;
  const auto r = c.sensor->stop(&reason);
  ASSERT_TRUE(r.has_value()) << reason;
  EXPECT_GE(r->samples, 3u);
  // Whatever lines fell in the window: each VDD_CPU_GPU_CV value is 4830..4870 mW, VDD_IN 11794..11806.
  EXPECT_GE(*r->mean_power_w, 4.830);
  EXPECT_LE(*r->mean_power_w, 4.870);
  EXPECT_GE(*r->total_mean_power_w, 11.794);
  EXPECT_LE(*r->total_mean_power_w, 11.806);
  EXPECT_EQ(r->total_rail, "VDD_IN");
  EXPECT_GE(r->duration_s, 0.29);
}

TEST(Tegrastats, LiveSensorFailures) {
  test::TempDir tmp;
  EnergyOptions o;
  o.tegrastats_program = (tmp / "no-such-tegrastats").string();
  std::string reason;
  EXPECT_FALSE(open_tegrastats_sensor(o, &reason));
  EXPECT_THAT(reason, HasSubstr("not found"));
  o.tegrastats_program = fake_tegrastats(tmp, "", "echo 'tegrastats: permission denied'\nexit 1\n").string();
  EXPECT_FALSE(open_tegrastats_sensor(o, &reason));
  EXPECT_THAT(reason, HasSubstr("exited without a line with a GPU rail"));
  EXPECT_THAT(reason, HasSubstr("permission denied"));
}

// ---- RAPL ----

void make_zone(const fs::path& dir, const std::string& name, const std::string& energy, const std::string& range) {
  fs::create_directories(dir);
  write_text(dir / "name", name + "\n");
  write_text(dir / "energy_uj", energy + "\n");
  write_text(dir / "max_energy_range_uj", range + "\n");
}

TEST(Rapl, FindsPackagesOnly) {
  test::TempDir tmp;
  make_zone(tmp / "intel-rapl:0", "package-0", "1000", "262143328850");
  make_zone(tmp / "intel-rapl:0" / "intel-rapl:0:0", "core", "500", "262143328850");
  make_zone(tmp / "intel-rapl:0:1", "uncore", "10", "262143328850");  // flat sub-zone link
  make_zone(tmp / "intel-rapl:1", "psys", "9000", "262143328850");
  make_zone(tmp / "intel-rapl:2", "package-1", "2000", "65532610987");
  std::string reason;
  const auto zones = find_rapl_zones(tmp.path().string(), &reason);
  ASSERT_EQ(zones.size(), 2u) << reason;
  EXPECT_EQ(zones[0].name, "package-0");
  EXPECT_EQ(zones[1].name, "package-1");
  EXPECT_DOUBLE_EQ(zones[1].max_range_uj, 65532610987.0);
  EXPECT_DOUBLE_EQ(*read_energy_uj(zones[0]), 1000.0);
}

TEST(Rapl, NotAvailableWithAReason) {
  test::TempDir tmp;
  std::string reason;
  EXPECT_TRUE(find_rapl_zones((tmp / "missing").string(), &reason).empty());
  EXPECT_THAT(reason, HasSubstr("does not exist"));
  fs::create_directories(tmp / "intel-rapl-mmio:0");
  EXPECT_TRUE(find_rapl_zones(tmp.path().string(), &reason).empty());
  EXPECT_THAT(reason, HasSubstr("no intel-rapl:N zone"));
  make_zone(tmp / "intel-rapl:0", "package-0", "1000", "262143328850");
  fs::remove(tmp / "intel-rapl:0" / "energy_uj");
  EXPECT_TRUE(find_rapl_zones(tmp.path().string(), &reason).empty());
  EXPECT_THAT(reason, HasSubstr("energy_uj is not readable"));
  make_zone(tmp / "intel-rapl:0", "package-0", "12abc", "262143328850");
  EXPECT_TRUE(find_rapl_zones(tmp.path().string(), &reason).empty());
  EXPECT_THAT(reason, HasSubstr("not a number"));
  // One readable package and one not: nothing (a partial sum would understate the energy).
  make_zone(tmp / "intel-rapl:0", "package-0", "1000", "262143328850");
  make_zone(tmp / "intel-rapl:1", "package-1", "1000", "0");
  EXPECT_TRUE(find_rapl_zones(tmp.path().string(), &reason).empty());
  EXPECT_THAT(reason, HasSubstr("max_energy_range_uj"));
}

TEST(Rapl, SensorIntegratesTheCounterAcrossAWrap) {
  test::TempDir tmp;
  const fs::path zone = tmp / "intel-rapl:0";
  make_zone(zone, "package-0", "262143000000", "262143328850");
  EnergyOptions o;
  o.mode = "rapl";
  o.powercap_root = tmp.path().string();
  o.interval_ms = 10;
  SensorChoice c = open_energy_sensor(o);
  ASSERT_TRUE(c.sensor) << ::testing::PrintToString(c.unavailable);
  EXPECT_THAT(c.sensor->description(), HasSubstr("package-0"));
  c.sensor->start();
  std::this_thread::sleep_for(std::chrono::milliseconds(40));
  write_text(zone / "energy_uj", "262143300000\n");
  std::this_thread::sleep_for(std::chrono::milliseconds(40));
  write_text(zone / "energy_uj", "671150\n");  // wrapped: 328850 µJ to the top, then 671150
  std::this_thread::sleep_for(std::chrono::milliseconds(40));
  std::string reason;
  const auto r = c.sensor->stop(&reason);
  ASSERT_TRUE(r.has_value()) << reason;
  EXPECT_NEAR(*r->counter_energy_j, 1.0, 1e-9);
  EXPECT_GT(r->samples, 3u);
  EXPECT_NEAR(*r->mean_power_w, 1.0 / r->duration_s, 1e-9);
}

TEST(Sampler, Integrations) {
  const std::vector<Sample> s = {{0.0, {10}}, {1.0, {20}}, {2.0, {30}}};
  EXPECT_DOUBLE_EQ(mean_value(s), 20.0);
  EXPECT_DOUBLE_EQ(trapezoid_integral(s), 40.0);  // 15 + 25
  EXPECT_DOUBLE_EQ(counter_increase(std::vector<double>{10, 20, 5}, 30), 25.0);
  EXPECT_DOUBLE_EQ(counter_increase(std::vector<double>{7}, 30), 0.0);
  EXPECT_THROW(mean_value(std::vector<Sample>{}), Error);
}

TEST(Sampler, SamplesAtTheIntervalAndAtBothEnds) {
  std::atomic<int> calls{0};
  PeriodicSampler sampler(
      [&]() -> std::optional<std::vector<double>> {
        if (++calls % 3 == 0) return std::nullopt;  // every third read fails
        return std::vector<double>{50.0};
      },
      std::chrono::milliseconds(5));
  sampler.start();
  EXPECT_TRUE(sampler.active());
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  const auto s = sampler.stop();
  EXPECT_FALSE(sampler.active());
  EXPECT_GE(s.size(), 4u);
  EXPECT_GT(sampler.failed_reads(), 0u);
  EXPECT_EQ(s.size() + sampler.failed_reads(), static_cast<size_t>(calls.load()));
  for (size_t i = 1; i < s.size(); ++i) EXPECT_GE(s[i].t_s, s[i - 1].t_s);
  EXPECT_DOUBLE_EQ(mean_value(s), 50.0);
  EXPECT_GE(sampler.elapsed_s(), 0.055);
  EXPECT_THROW(PeriodicSampler([] { return std::optional<std::vector<double>>(); }, std::chrono::milliseconds(0)), Error);
}

// ---- NVML through a fake function table ----

struct FakeNvml {
  int init_rc = 0, count_rc = 0, power_rc = 0;
  unsigned count = 1;
  bool energy = true;
  std::vector<unsigned> trace;  // replayed power readings (mW)
  std::mutex mutex;
  std::vector<unsigned> served;
  size_t next = 0;
  unsigned long long energy_mj = 1000;
  int inits = 0, shutdowns = 0;
};
FakeNvml* g_fake = nullptr;
int fake_dummy_device = 0;

NvmlApi fake_api(bool with_energy) {
  NvmlApi a;
  a.init = [] {
    ++g_fake->inits;
    return g_fake->init_rc;
  };
  a.shutdown = [] {
    ++g_fake->shutdowns;
    return 0;
  };
  a.device_count = [](unsigned* n) {
    *n = g_fake->count;
    return g_fake->count_rc;
  };
  a.handle_by_index = [](unsigned, NvmlApi::Device* d) {
    *d = &fake_dummy_device;
    return 0;
  };
  a.name = [](NvmlApi::Device, char* out, unsigned n) {
    std::snprintf(out, n, "Fake GeForce RTX 4060");
    return 0;
  };
  a.power_usage = [](NvmlApi::Device d, unsigned* mw) {
    if (d != &fake_dummy_device) return 2;
    if (g_fake->power_rc != 0) return g_fake->power_rc;
    std::lock_guard<std::mutex> lock(g_fake->mutex);
    *mw = g_fake->trace[g_fake->next++ % g_fake->trace.size()];
    g_fake->served.push_back(*mw);
    return 0;
  };
  if (with_energy) {
    a.total_energy = [](NvmlApi::Device, unsigned long long* mj) {
      *mj = g_fake->energy_mj;
      g_fake->energy_mj += 2500;  // 2.5 J between successive reads
      return 0;
    };
  }
  a.error_string = [](int rc) { return rc == 3 ? "Not Supported" : "Unknown Error"; };
  return a;
}

std::vector<unsigned> nvml_trace() {
  std::vector<unsigned> v;
  for (const std::string& l : fixture_lines("nvml_rtx4060_power_mw.txt"))
    if (!l.empty() && l[0] != '#') v.push_back(static_cast<unsigned>(std::stoul(l)));
  return v;
}

TEST(Nvml, SamplesBoardPowerAndTheEnergyCounter) {
  FakeNvml fake;
  fake.trace = nvml_trace();
  ASSERT_EQ(fake.trace.size(), 8u);
  g_fake = &fake;
  {
    std::string reason;
    auto s = make_nvml_sensor(fake_api(true), 0, 5, &reason);
    ASSERT_TRUE(s) << reason;
    EXPECT_THAT(s->description(), HasSubstr("Fake GeForce RTX 4060"));
    {
      std::lock_guard<std::mutex> lock(fake.mutex);
      fake.served.clear();  // the probe read at open
    }
    s->start();
    std::this_thread::sleep_for(std::chrono::milliseconds(60));
    const auto r = s->stop(&reason);
    ASSERT_TRUE(r.has_value()) << reason;
    std::lock_guard<std::mutex> lock(fake.mutex);
    ASSERT_EQ(r->samples, fake.served.size());
    double sum = 0;
    for (unsigned mw : fake.served) sum += mw * 1e-3;
    EXPECT_NEAR(*r->mean_power_w, sum / static_cast<double>(fake.served.size()), 1e-9);
    EXPECT_GE(*r->mean_power_w, 97.25);
    EXPECT_LE(*r->mean_power_w, 102.5);
    EXPECT_NEAR(*r->counter_energy_j, 2.5, 1e-12);
  }
  EXPECT_EQ(fake.inits, 1);
  EXPECT_EQ(fake.shutdowns, 1);
  g_fake = nullptr;
}

TEST(Nvml, AFullTraceAveragesToItsMean) {
  FakeNvml fake;
  fake.trace = nvml_trace();
  g_fake = &fake;
  std::string reason;
  auto s = make_nvml_sensor(fake_api(false), 0, 1000, &reason);  // samples only at start and stop
  ASSERT_TRUE(s) << reason;
  fake.next = 0;
  fake.trace = {fake.trace[0], fake.trace[6]};  // 101250 and 97250 mW
  s->start();
  const auto r = s->stop(&reason);
  ASSERT_TRUE(r.has_value()) << reason;
  EXPECT_EQ(r->samples, 2u);
  EXPECT_NEAR(*r->mean_power_w, 99.25, 1e-9);
  EXPECT_FALSE(r->counter_energy_j.has_value());
  EXPECT_THAT(r->notes.at(0), HasSubstr("no total-energy counter"));
  s.reset();
  g_fake = nullptr;
}

TEST(Nvml, NotAvailableWithAReason) {
  FakeNvml fake;
  fake.trace = {1000};
  g_fake = &fake;
  std::string reason;
  fake.init_rc = 9;
  EXPECT_FALSE(make_nvml_sensor(fake_api(true), 0, 100, &reason));
  EXPECT_THAT(reason, HasSubstr("nvmlInit failed"));
  fake.init_rc = 0;
  fake.count = 0;
  EXPECT_FALSE(make_nvml_sensor(fake_api(true), 0, 100, &reason));
  EXPECT_THAT(reason, HasSubstr("sees no GPU"));
  fake.count = 1;
  EXPECT_FALSE(make_nvml_sensor(fake_api(true), 3, 100, &reason));
  EXPECT_THAT(reason, HasSubstr("GPU 3 does not exist"));
  fake.power_rc = 3;
  EXPECT_FALSE(make_nvml_sensor(fake_api(true), 0, 100, &reason));
  EXPECT_THAT(reason, HasSubstr("Not Supported"));
  EXPECT_EQ(fake.shutdowns, fake.inits - 1);  // every init after the failed one was shut down
  g_fake = nullptr;

  EXPECT_FALSE(load_nvml("/nonexistent/libnvidia-ml.so.1", &reason).has_value());
  EXPECT_THAT(reason, HasSubstr("cannot load /nonexistent/libnvidia-ml.so.1"));
  EXPECT_FALSE(load_nvml("libm.so.6", &reason).has_value());  // a real library without NVML's symbols
  EXPECT_THAT(reason, HasSubstr("lacks nvmlInit_v2"));
}

// ---- choosing ----

TEST(EnergySensors, Selection) {
  test::TempDir tmp;
  EnergyOptions o;
  o.tegrastats_program = (tmp / "none").string();
  o.powercap_root = (tmp / "no-powercap").string();
  o.nvml_library = (tmp / "libnvidia-ml.so.1").string();
  SensorChoice c = open_energy_sensor(o);  // auto, nothing readable
  EXPECT_FALSE(c.sensor);
  ASSERT_EQ(c.unavailable.size(), 3u);
  EXPECT_THAT(c.unavailable[0], HasSubstr("tegrastats: "));
  EXPECT_THAT(c.unavailable[1], HasSubstr("rapl: "));
  EXPECT_THAT(c.unavailable[2], HasSubstr("nvml: not used in auto mode"));
  o.pipeline_on_gpu = true;
  c = open_energy_sensor(o);
  ASSERT_EQ(c.unavailable.size(), 3u);
  EXPECT_THAT(c.unavailable[2], HasSubstr("nvml: cannot load"));
  o.mode = "nvml";
  c = open_energy_sensor(o);
  ASSERT_EQ(c.unavailable.size(), 1u);
  o.mode = "none";
  c = open_energy_sensor(o);
  EXPECT_FALSE(c.sensor);
  EXPECT_THAT(c.unavailable.at(0), HasSubstr("--energy none"));
  make_zone(tmp / "no-powercap" / "intel-rapl:0", "package-0", "5", "100");
  o.mode = "auto";
  c = open_energy_sensor(o);
  ASSERT_TRUE(c.sensor);
  EXPECT_EQ(c.sensor->name(), "rapl");
  o.mode = "joules";
  EXPECT_THROW(open_energy_sensor(o), Error);
}

}  // namespace
}  // namespace pixood::bench
