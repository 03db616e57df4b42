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
    "backends; int8: CPU backends, int8 linear layers with per-channel weight and per-token activation scales, "
    "int32 products, attention and prototypes in bf16, docs/int8.md)";

// An enum option by its names (pixood::name of each value): help lists them and the default, a wrong value is
// an error naming the flag and the valid names.
template <class E>
CLI::Option* add_enum_option(CLI::App* cmd, const std::string& flag, E& target, const std::vector<E>& values,
                             const std::string& help) {
  std::string list, bar;
  for (E v : values) {
    list += (list.empty() ? "" : ", ") + std::string(name(v));
    bar += (bar.empty() ? "" : "|") + std::string(name(v));
  }
  return cmd
      ->add_option_function<std::string>(
          flag,
          [&target, values, flag, list](const std::string& text) {
            for (E v : values)
              if (text == name(v)) {
                target = v;
                return;
              }
            throw CLI::ValidationError(flag, fmt::format("'{}' is not one of {}", text, list));
          },
          fmt::format("{} (default {})", help, name(target)))
      ->option_text(bar);
}

// The typed options as CLI flags: the valid names in the help (backends: those this build registered), the flag's
// own wording in errors.
CLI::Option* add_backend_option(CLI::App* cmd, BackendKind& target, const std::string& help = "Compute backend");
CLI::Option* add_precision_option(CLI::App* cmd, Precision& target, const std::string& help = kPrecisionHelp);
CLI::Option* add_scoring_option(CLI::App* cmd, Scoring& target);
CLI::Option* add_attention_option(CLI::App* cmd, AttentionKernel& target);
CLI::Option* add_classes_option(CLI::App* cmd, ClassSelection& target, const std::string& flag = "--classes");

// Option validators with plain messages ("--size: 0 is not a positive number"); CLI11's PositiveNumber prints its
// bounds with 300 digits and lets NaN through. All refuse NaN and infinities.
CLI::Validator positive();
CLI::Validator non_negative();
CLI::Validator between(double lo, double hi);

// Checks made before any work starts, so that a bad path fails in a second rather than after an hour.
// A file to write: not a folder, its folder exists and is writable.
void check_output_file(const std::string& path, const std::string& option);
// A folder to write into (created if missing): not a file; it, or its nearest existing ancestor, is a writable folder.
void check_output_folder(const std::string& path, const std::string& option);
// An output file that is the input (the same file by device and inode, whatever the names) would overwrite it.
void check_not_an_input(const std::string& output, const std::string& input, const std::string& option);
// Set by the option-parsing fuzz target: commands check their options, then return without doing any work.
bool& checks_only();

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
