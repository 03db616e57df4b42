// What the stand-alone benchmark programs (bench_video, bench_mcap) share: wall time, medians, "--key value" options.
#pragma once
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <string>
#include <vector>

namespace pixood::bench_program {

using Clock = std::chrono::steady_clock;

inline double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

// "--key value" pairs into `options` (whose keys, with their defaults, are the ones accepted); false (with a
// message naming `program`) for an unknown key.
inline bool parse_options(int argc, char** argv, const char* program, std::map<std::string, std::string>& options) {
  for (int i = 1; i + 1 < argc; i += 2) {
    const auto it = options.find(argv[i]);
    if (it == options.end()) {
      fmt::print(stderr, "{}: unknown option {}\n", program, argv[i]);
      return false;
    }
    it->second = argv[i + 1];
  }
  return true;
}

}  // namespace pixood::bench_program
