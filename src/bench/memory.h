// Peak memory of this process: the kernel's high-water mark of resident memory (VmHWM in /proc/self/status,
// falling back to getrusage's ru_maxrss), and the current resident size.
#pragma once
#include <cstdint>
#include <string>

namespace pixood::bench {

struct MemoryUsage {
  int64_t peak_rss_bytes = 0;     // VmHWM, else ru_maxrss
  int64_t current_rss_bytes = 0;  // VmRSS (0 when /proc is not readable)
  std::string source;             // "/proc/self/status VmHWM" | "getrusage ru_maxrss"
};

MemoryUsage memory_usage();

// A "Key:   1234 kB" line's value in bytes from /proc/<pid>/status text; -1 when the key is absent or malformed.
int64_t parse_status_kb(const std::string& status_text, const std::string& key);

}  // namespace pixood::bench
