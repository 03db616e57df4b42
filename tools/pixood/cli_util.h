// Small helpers shared by the CLI's subcommands: list parsing, medians, enum options.
#pragma once
#include <string>
#include <vector>

#include <fmt/format.h>

#include <CLI/CLI.hpp>

#include "pixood/detector.h"
#include "pixood/error.h"
#include "pixood/options.h"

namespace pixood::cli {

// The CLI's own errors: a pixood::Error with a formatted message (main prints "error: ..." and exits 1).
template <class... Args>
[[noreturn]] void fail(fmt::format_string<Args...> f, Args&&... args) {
  throw Error(fmt::format(f, std::forward<Args>(args)...));
}

// "2,5,8,11" → {2, 5, 8, 11}; errors name the option.
std::vector<int> parse_int_list(const std::string& text, const std::string& option);
double median(std::vector<double> values);
std::string join_ints(const std::vector<int>& values);
// --precision's help text (every command that takes it).
inline constexpr const char* kPrecisionHelp =
    "Arithmetic precision (bf16: operands rounded to bf16, fp32 accumulation; native bf16 GEMMs on CPUs with "
    "AVX-512 BF16 or AMX; on AVX2-only CPUs fp32 kernels on the rounded operands, at about fp32 speed; fp16: GPU "
    "backends)";

// The typed options as CLI flags: the valid names in the help (backends: those this build registered), the flag's
// own wording in errors.
CLI::Option* add_backend_option(CLI::App* cmd, BackendKind& target, const std::string& help = "Compute backend");
CLI::Option* add_precision_option(CLI::App* cmd, Precision& target, const std::string& help = kPrecisionHelp);
CLI::Option* add_scoring_option(CLI::App* cmd, Scoring& target);
CLI::Option* add_classes_option(CLI::App* cmd, ClassSelection& target, const std::string& flag = "--classes");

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
