// CLI helpers.
#include "cli_util.h"

#include <fmt/format.h>

#include <algorithm>
#include <fstream>
#include <cctype>

#include "core/check.h"

namespace pixood::cli {

std::vector<int> parse_int_list(const std::string& text, const std::string& option) {
  std::vector<int> out;
  size_t pos = 0;
  while (pos <= text.size()) {
    const size_t comma = text.find(',', pos);
    const std::string item = text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    size_t used = 0;
    int v = 0;
    try {
      v = std::stoi(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    PIXOOD_CHECK(!item.empty() && used == item.size(), "{}: '{}' is not a comma-separated list of integers", option,
                 text);
    out.push_back(v);
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return out;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double peak_rss_mb() {
  // VmHWM, not getrusage's ru_maxrss: the latter survives execve, so a child of a big process would report its
  // parent's peak.
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;  // kB
  }
  return 0.0;
}

Rounding parse_rounding(const std::string& name) {
  if (name == "paper") return Rounding::Paper;
  if (name == "original") return Rounding::Original;
  fail("--rounding: '{}' is neither paper nor original", name);
}

std::string join_ints(const std::vector<int>& values) {
  std::string s;
  for (int v : values) {
    if (!s.empty()) s += ',';
    s += std::to_string(v);
  }
  return s;
}

std::string StageSeries::summary() const {
  auto med = [&](double StageTimes::*field) {
    std::vector<double> v;
    for (const StageTimes& t : times_) v.push_back(t.*field);
    return median(v);
  };
  return fmt::format(
      "median ms over {} frame(s): preprocess {:.2f} | backbone {:.2f} | decoder {:.2f} | prototypes {:.2f} | "
      "scoring {:.2f} | upsample {:.2f} | total {:.2f}",
      times_.size(), med(&StageTimes::preprocess_ms), med(&StageTimes::backbone_ms), med(&StageTimes::decoder_ms),
      med(&StageTimes::prototypes_ms), med(&StageTimes::scoring_ms), med(&StageTimes::upsample_ms),
      med(&StageTimes::total_ms));
}

}  // namespace pixood::cli
