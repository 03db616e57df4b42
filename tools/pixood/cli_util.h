// Small helpers shared by the CLI's subcommands: list parsing, medians, enum options.
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "pixood/detector.h"
#include "pixood/options.h"
#include "stages/preprocess.h"

namespace pixood::cli {

// "2,5,8,11" → {2, 5, 8, 11}; errors name the option.
std::vector<int> parse_int_list(const std::string& text, const std::string& option);
double median(std::vector<double> values);
// The process's peak resident set size so far (VmHWM), in MiB.
double peak_rss_mb();
Rounding parse_rounding(const std::string& name);
std::string join_ints(const std::vector<int>& values);

// The image itself, or the PNG/JPEG files in a folder and its subfolders, sorted by path; an error if there are none
// or if two share a file stem (their outputs would collide).
std::vector<std::filesystem::path> list_images(const std::string& path);

// The typed options as CLI flags: the valid names in the help (backends: those this build registered), the flag's
// own wording in errors.
CLI::Option* add_backend_option(CLI::App* cmd, BackendKind& target, const std::string& help = "Compute backend");
CLI::Option* add_precision_option(CLI::App* cmd, Precision& target, const std::string& help = "Arithmetic precision");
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
