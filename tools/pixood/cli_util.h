// Small helpers shared by the CLI's subcommands: list parsing, medians, enum options.
#pragma once
#include <string>
#include <vector>

#include "pixood/detector.h"
#include "stages/preprocess.h"

namespace pixood::cli {

// "2,5,8,11" → {2, 5, 8, 11}; errors name the option.
std::vector<int> parse_int_list(const std::string& text, const std::string& option);
double median(std::vector<double> values);
// The process's peak resident set size so far (VmHWM), in MiB.
double peak_rss_mb();
Rounding parse_rounding(const std::string& name);
std::string join_ints(const std::vector<int>& values);

// Per-stage times of many frames, summarised by their medians.
class StageSeries {
 public:
  void add(const StageTimes& t) { times_.push_back(t); }
  size_t size() const { return times_.size(); }
  std::string summary() const;

 private:
  std::vector<StageTimes> times_;
};

}  // namespace pixood::cli
