// Small helpers shared by the CLI's subcommands: list parsing, medians, enum options.
#pragma once
#include <string>
#include <vector>

#include "stages/preprocess.h"

namespace pixood::cli {

// "2,5,8,11" → {2, 5, 8, 11}; errors name the option.
std::vector<int> parse_int_list(const std::string& text, const std::string& option);
double median(std::vector<double> values);
Rounding parse_rounding(const std::string& name);

}  // namespace pixood::cli
