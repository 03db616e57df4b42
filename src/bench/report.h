// `pixood bench` results as JSON (--json) and as text: per-stage tables, the two end-to-end figures, energy, and
// the baseline comparison laid out like Table 3 of the paper.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

#include "bench/runner.h"

namespace pixood::bench {

nlohmann::json report_json(const BenchReport& report);
std::string report_text(const BenchReport& report);
// Writes report_json to `path` (atomically).
void write_report_json(const std::string& path, const BenchReport& report);

}  // namespace pixood::bench
