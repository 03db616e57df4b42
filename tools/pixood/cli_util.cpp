// CLI helpers.
#include "cli_util.h"

#include <algorithm>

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

Rounding parse_rounding(const std::string& name) {
  if (name == "paper") return Rounding::Paper;
  if (name == "original") return Rounding::Original;
  fail("--rounding: '{}' is neither paper nor original", name);
}

}  // namespace pixood::cli
