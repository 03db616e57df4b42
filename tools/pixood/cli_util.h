// Small helpers shared by the CLI's subcommands: list parsing, medians, enum options.
#pragma once
#include <CLI/CLI.hpp>
#include <filesystem>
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

// The image itself, or the PNG/JPEG files in a folder and its subfolders, sorted by path; an error if there are none
// or if two share a file stem (their outputs would collide).
std::vector<std::filesystem::path> list_images(const std::string& path);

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
