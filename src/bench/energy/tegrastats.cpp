// tegrastats parsing and the Jetson sensors.
#include "bench/energy/tegrastats.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

namespace pixood::bench {

namespace {

using Clock = std::chrono::steady_clock;

// "1234", "1234mW", "12.5mW" → value and whether it carried the unit.
std::optional<std::pair<double, bool>> parse_mw(std::string_view s) {
  bool unit = false;
  if (s.size() > 2 && s.substr(s.size() - 2) == "mW") {
    s.remove_suffix(2);
    unit = true;
  }
  if (s.empty() || s.front() == '.' || s.back() == '.') return std::nullopt;
  int dots = 0;
  for (char c : s) {
    if (c == '.') ++dots;
    else if (c < '0' || c > '9') return std::nullopt;
  }
  if (dots > 1) return std::nullopt;
  return std::make_pair(std::stod(std::string(s)), unit);
}

bool is_rail_name(std::string_view s) {
  if (s.empty()) return false;
  bool letter = false;
  for (char c : s) {
    if (c >= 'A' && c <= 'Z') letter = true;
    else if (!(c >= '0' && c <= '9') && c != '_') return false;
  }
  return letter;
}

constexpr std::array<const char*, 5> kGpuRails = {"VDD_GPU_SOC", "VDD_CPU_GPU_CV", "VDD_SYS_GPU", "POM_5V_GPU", "GPU"};
constexpr std::array<const char*, 2> kTotalRails = {"VDD_IN", "POM_5V_IN"};

}  // namespace

std::vector<TegraRail> parse_tegrastats_rails(std::string_view line) {
  std::vector<std::string_view> tokens;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r' || line[i] == '\n')) ++i;
    const size_t b = i;
    while (i < line.size() && !(line[i] == ' ' || line[i] == '\t' || line[i] == '\r' || line[i] == '\n')) ++i;
    if (i > b) tokens.push_back(line.substr(b, i - b));
  }
  std::vector<TegraRail> rails;
  for (size_t k = 1; k < tokens.size(); ++k) {
    const std::string_view v = tokens[k];
    const size_t slash = v.find('/');
    if (slash == std::string_view::npos || !is_rail_name(tokens[k - 1])) continue;
    const auto cur = parse_mw(v.substr(0, slash)), avg = parse_mw(v.substr(slash + 1));
    if (!cur || !avg || cur->second != avg->second) continue;
    rails.push_back({std::string(tokens[k - 1]), cur->first, avg->first});
  }
  return rails;
}

std::optional<TegraPower> tegra_power(const std::vector<TegraRail>& rails) {
  auto find = [&](const char* name) -> const TegraRail* {
    for (const TegraRail& r : rails)
      if (r.name == name) return &r;
    return nullptr;
  };
  TegraPower p;
  for (const char* g : kGpuRails) {
    if (const TegraRail* r = find(g)) {
      p.gpu_rail = r->name;
      p.gpu_mw = r->current_mw;
      break;
    }
  }
  if (p.gpu_rail.empty()) return std::nullopt;
  for (const char* t : kTotalRails) {
    if (const TegraRail* r = find(t)) {
      p.total_rail = r->name;
      p.total_mw = r->current_mw;
      break;
    }
  }
  if (p.total_rail.empty()) {
    std::string names;
    for (const TegraRail& r : rails) {
      if (r.name == "NC") continue;  // not connected
      names += (names.empty() ? "" : "+") + r.name;
      p.total_mw += r.current_mw;
    }
    p.total_rail = "sum of " + names;
  }
  return p;
}

std::optional<EnergyReading> tegra_reading(const std::vector<std::string>& lines, double duration_s,
                                           const std::string& source, std::string* reason) {
  std::vector<TegraPower> powers;
  for (const std::string& l : lines) {
    if (auto p = tegra_power(parse_tegrastats_rails(l))) powers.push_back(*p);
  }
  if (powers.empty()) {
    *reason = lines.empty() ? fmt::format("no tegrastats line from {} in the {:.3f} s window", source, duration_s)
                            : fmt::format("none of the {} tegrastats line(s) from {} has a GPU rail ({})", lines.size(),
                                          source, fmt::join(kGpuRails, ", "));
    return std::nullopt;
  }
  EnergyReading r;
  r.sensor = "tegrastats";
  r.duration_s = duration_s;
  r.samples = powers.size();
  double gpu = 0, total = 0;
  for (const TegraPower& p : powers) {
    gpu += p.gpu_mw;
    total += p.total_mw;
  }
  const double n = static_cast<double>(powers.size());
  r.mean_power_w = gpu / n * 1e-3;
  r.total_mean_power_w = total / n * 1e-3;
  r.total_rail = powers.front().total_rail;
  r.description = fmt::format("tegrastats {} rail ({}; chip level, as the paper)", powers.front().gpu_rail, source);
  return r;
}

namespace {

// The path execv() would run for `program` (searched on PATH when it has no '/'); empty when not executable.
std::string find_program(const std::string& program) {
  if (program.find('/') != std::string::npos) return access(program.c_str(), X_OK) == 0 ? program : std::string();
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "/usr/bin:/bin");
  for (std::string d; std::getline(dirs, d, ':');) {
    const std::string p = (d.empty() ? "." : d) + "/" + program;
    struct stat st {};
    if (stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode) && access(p.c_str(), X_OK) == 0) return p;
  }
  return {};
}

class TegraLiveSensor : public EnergySensor {
 public:
  ~TegraLiveSensor() override {
    if (pid_ > 0) {
      kill(-pid_, SIGTERM);  // its own process group: the program and anything it started
      int status = 0;
      for (int i = 0; i < 100 && waitpid(pid_, &status, WNOHANG) == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
      if (waitpid(pid_, &status, WNOHANG) == 0) {
        kill(-pid_, SIGKILL);
        waitpid(pid_, &status, 0);
      }
    }
    if (reader_.joinable()) reader_.join();
    if (fd_ >= 0) close(fd_);
  }

  // Spawns the program and waits (up to 3 s) for its first line with a GPU rail.
  bool launch(const std::string& path, int interval_ms, std::string* reason) {
    program_ = path;
    int fds[2];
    if (pipe(fds) != 0) {
      *reason = fmt::format("pipe() failed: {}", std::strerror(errno));
      return false;
    }
    const std::string interval = std::to_string(interval_ms);
    std::vector<char*> argv = {const_cast<char*>(path.c_str()), const_cast<char*>("--interval"),
                               const_cast<char*>(interval.c_str()), nullptr};
    pid_ = fork();
    if (pid_ < 0) {
      *reason = fmt::format("fork() failed: {}", std::strerror(errno));
      close(fds[0]);
      close(fds[1]);
      return false;
    }
    if (pid_ == 0) {  // child: only async-signal-safe calls
      setpgid(0, 0);
      dup2(fds[1], STDOUT_FILENO);
      close(fds[0]);
      close(fds[1]);
      execv(argv[0], argv.data());
      _exit(127);
    }
    setpgid(pid_, pid_);
    close(fds[1]);
    fd_ = fds[0];
    reader_ = std::thread([this] { read_lines(); });
    std::unique_lock<std::mutex> lock(mutex_);
    const bool ok = cv_.wait_for(lock, std::chrono::seconds(3), [this] { return first_rail_ || eof_; });
    if (first_rail_) return true;
    *reason = !ok ? fmt::format("{} printed no line with a GPU rail within 3 s", path)
                  : fmt::format("{} exited without a line with a GPU rail{}", path,
                                lines_.empty() ? std::string() : " (first line: '" + lines_.front().second.substr(0, 120) + "')");
    return false;
  }

  std::string name() const override { return "tegrastats"; }
  std::string description() const override { return fmt::format("tegrastats (spawned: {} --interval)", program_); }
  void start() override {
    std::lock_guard<std::mutex> lock(mutex_);
    start_ = Clock::now();
    lines_.clear();
  }
  std::optional<EnergyReading> stop(std::string* reason) override {
    std::vector<std::string> window;
    const auto stop = Clock::now();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (const auto& [t, l] : lines_)
        if (t > start_ && t <= stop) window.push_back(l);
    }
    return tegra_reading(window, std::chrono::duration<double>(stop - start_).count(), "spawned " + program_, reason);
  }

 private:
  void read_lines() {
    std::string pending;
    char buf[4096];
    for (;;) {
      const ssize_t n = read(fd_, buf, sizeof(buf));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;
      pending.append(buf, static_cast<size_t>(n));
      size_t nl;
      while ((nl = pending.find('\n')) != std::string::npos) {
        std::string line = pending.substr(0, nl);
        pending.erase(0, nl + 1);
        const bool rail = tegra_power(parse_tegrastats_rails(line)).has_value();
        std::lock_guard<std::mutex> lock(mutex_);
        lines_.emplace_back(Clock::now(), std::move(line));
        if (rail && !first_rail_) {
          first_rail_ = true;
          cv_.notify_all();
        }
        // Outside a window only the latest lines matter: keep the buffer short.
        if (start_ == Clock::time_point{} && lines_.size() > 64) lines_.erase(lines_.begin(), lines_.begin() + 32);
      }
    }
    std::lock_guard<std::mutex> lock(mutex_);
    eof_ = true;
    cv_.notify_all();
  }

  std::string program_;
  pid_t pid_ = -1;
  int fd_ = -1;
  std::thread reader_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool first_rail_ = false, eof_ = false;
  Clock::time_point start_{};
  std::vector<std::pair<Clock::time_point, std::string>> lines_;
};

class TegraLogSensor : public EnergySensor {
 public:
  explicit TegraLogSensor(std::string path) : path_(std::move(path)) {}
  std::string name() const override { return "tegrastats"; }
  std::string description() const override { return fmt::format("tegrastats log {}", path_); }
  void start() override {
    std::error_code ec;
    offset_ = std::filesystem::file_size(path_, ec);
    if (ec) offset_ = 0;
    start_ = Clock::now();
  }
  std::optional<EnergyReading> stop(std::string* reason) override {
    const double duration = std::chrono::duration<double>(Clock::now() - start_).count();
    std::ifstream f(path_, std::ios::binary);
    if (!f) {
      *reason = fmt::format("cannot read the tegrastats log {}", path_);
      return std::nullopt;
    }
    f.seekg(static_cast<std::streamoff>(offset_));
    std::vector<std::string> lines;
    std::string l;
    // Only complete lines written during the window: the last one may still be half-written.
    while (std::getline(f, l))
      if (!f.eof()) lines.push_back(l);
    if (lines.empty()) {
      *reason = fmt::format("no line was appended to {} during the {:.3f} s window (run `tegrastats --interval 100 "
                            "--logfile {}` alongside)", path_, duration, path_);
      return std::nullopt;
    }
    return tegra_reading(lines, duration, "log " + path_, reason);
  }

 private:
  std::string path_;
  uintmax_t offset_ = 0;
  Clock::time_point start_;
};

}  // namespace

std::unique_ptr<EnergySensor> open_tegrastats_sensor(const EnergyOptions& o, std::string* reason) {
  if (!o.tegrastats_log.empty()) {
    std::ifstream f(o.tegrastats_log);
    if (!f) {
      *reason = fmt::format("cannot read --tegrastats-log {}: {}", o.tegrastats_log, std::strerror(errno));
      return nullptr;
    }
    return std::make_unique<TegraLogSensor>(o.tegrastats_log);
  }
  const std::string path = find_program(o.tegrastats_program);
  if (path.empty()) {
    *reason = fmt::format("{} not found on PATH (not a Jetson)", o.tegrastats_program);
    return nullptr;
  }
  auto s = std::make_unique<TegraLiveSensor>();
  if (!s->launch(path, o.interval_ms, reason)) return nullptr;
  return s;
}

}  // namespace pixood::bench
