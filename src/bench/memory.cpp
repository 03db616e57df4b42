// Peak resident memory.
#include "bench/memory.h"

#include <sys/resource.h>

#include <cctype>
#include <fstream>
#include <sstream>

namespace pixood::bench {

int64_t parse_status_kb(const std::string& text, const std::string& key) {
  std::istringstream in(text);
  std::string line;
  const std::string prefix = key + ":";
  while (std::getline(in, line)) {
    if (line.compare(0, prefix.size(), prefix) != 0) continue;
    size_t i = prefix.size();
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    int64_t v = 0;
    size_t digits = 0;
    for (; i < line.size() && std::isdigit(static_cast<unsigned char>(line[i])); ++i, ++digits) v = v * 10 + (line[i] - '0');
    if (digits == 0 || line.find("kB", i) == std::string::npos) return -1;
    return v * 1024;
  }
  return -1;
}

MemoryUsage memory_usage() {
  MemoryUsage m;
  std::ifstream f("/proc/self/status");
  if (f) {
    std::stringstream ss;
    ss << f.rdbuf();
    const std::string text = ss.str();
    const int64_t hwm = parse_status_kb(text, "VmHWM");
    const int64_t rss = parse_status_kb(text, "VmRSS");
    if (rss > 0) m.current_rss_bytes = rss;
    if (hwm > 0) {
      m.peak_rss_bytes = hwm;
      m.source = "/proc/self/status VmHWM";
      return m;
    }
  }
  rusage u{};
  if (getrusage(RUSAGE_SELF, &u) == 0) {
    m.peak_rss_bytes = static_cast<int64_t>(u.ru_maxrss) * 1024;  // kilobytes on Linux
    m.source = "getrusage ru_maxrss";
  }
  return m;
}

}  // namespace pixood::bench
