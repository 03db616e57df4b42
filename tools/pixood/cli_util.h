// Small helpers shared by the CLI's subcommands: medians, enum, number and list options (lists: pixood::split_list).
#pragma once
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include <fmt/format.h>

#include <CLI/CLI.hpp>

#include "pixood/detector.h"
#include "pixood/error.h"
#include "pixood/numbers.h"
#include "pixood/options.h"

namespace pixood::cli {

// The CLI's own errors: a pixood::Error with a formatted message (main prints "error: ..." and exits 1).
template <class... Args>
[[noreturn]] void fail(fmt::format_string<Args...> f, Args&&... args) {
  throw Error(fmt::format(f, std::forward<Args>(args)...));
}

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

// A library error's message in the CLI's words: the library names its options ("option mask_map", "option label",
// "SessionOptions::plans.max_frame_bytes"), the CLI the flags that set them ("--mask-map", "--size",
// "--max-frame-mib"). docs/errors.md's rows check the result.
std::string cli_words(std::string message);

// The names of an enum's values (name()), for CLI11's IsMember checks.
template <class E>
std::vector<std::string> names_of(const std::vector<E>& values) {
  std::vector<std::string> out;
  for (E v : values) out.emplace_back(name(v));
  return out;
}

// The typed options as CLI flags: the valid names in the help (backends: those this build registered), the flag's
// own wording in errors.
CLI::Option* add_backend_option(CLI::App* cmd, BackendKind& target, const std::string& help = "Compute backend");
CLI::Option* add_precision_option(CLI::App* cmd, Precision& target, const std::string& help = kPrecisionHelp);
CLI::Option* add_scoring_option(CLI::App* cmd, Scoring& target);
CLI::Option* add_attention_option(CLI::App* cmd, AttentionKernel& target);
CLI::Option* add_classes_option(CLI::App* cmd, ClassSelection& target, const std::string& flag = "--classes");

// A number option, parsed by pixood::parse_number within [lo, hi] (default: the target type's whole range): decimal
// only, nothing wrapped, truncated or reinterpreted ("0x10", " 4", "1e3" or 2^40 for an int are refused; CLI11's own
// conversion takes the first two and reads "010" as 8). A bad value is a usage error naming the flag and the range
// (exit 2). The library checks the bounds it owns again, naming the option. The help shows the type and range.
template <class T>
CLI::Option* add_number_option(CLI::App* cmd, const std::string& flag, T& target, const std::string& help,
                               std::type_identity_t<T> lo = std::numeric_limits<T>::lowest(),
                               std::type_identity_t<T> hi = std::numeric_limits<T>::max()) {
  const char* kind = std::is_floating_point_v<T> ? "FLOAT" : std::is_unsigned_v<T> ? "UINT" : "INT";
  std::string range;
  if (hi != std::numeric_limits<T>::max()) range = fmt::format(" {}..{}", lo, hi);
  else if (lo != std::numeric_limits<T>::lowest()) range = fmt::format(" >= {}", lo);
  const std::string name = flag.substr(0, flag.find(','));  // "--num-classes,--classes": messages use the first
  return cmd
      ->add_option_function<std::string>(
          flag,
          [&target, name, lo, hi](const std::string& text) {
            try {
              target = parse_number<T>(text, name, lo, hi);
            } catch (const Error& e) {
              throw CLI::ValidationError(e.what());
            }
          },
          help)
      ->type_name(kind + range);
}
// A thread count: 0 (the default) .. max_threads().
CLI::Option* add_threads_option(CLI::App* cmd, int& target, const std::string& help = "Threads (default: all cores)");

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
