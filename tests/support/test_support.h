// Helpers shared by the test programs: fixture paths, temporary folders, running the CLI, comparing arrays,
// capturing pixood::Error messages, random images.
#pragma once
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <concepts>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "pixood/error.h"
#include "pixood/image.h"

namespace pixood::test {

std::filesystem::path fixtures_dir();
std::filesystem::path fixture(const std::string& relative);
// A fresh, empty folder under the system temp dir, removed when the object dies.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

struct CliResult {
  int exit_code = -1;
  std::string out;  // stdout and stderr, interleaved
};
// Runs build/pixood with the given arguments (each passed as one argv entry), and `env` ("NAME=value") added to
// its environment.
CliResult run_cli(const std::vector<std::string>& args, const std::vector<std::string>& env = {});
// The same, killed after `seconds` (exit 137: a hang fails the test, not the suite); with `stderr_only` the output
// is stderr alone (what comes before pixood's own "error:" line).
CliResult run_cli_bounded(const std::vector<std::string>& args, const std::vector<std::string>& env, int seconds,
                          bool stderr_only = false);
// tmp/m.pixood: a 2-block DINOv3-S/16 random model, 3 classes × 8 prototypes, label 128, de-saturated so that its
// maps vary (support/varied.h: test::cli_model_spec()).
std::string make_cli_model(const TempDir& tmp);
// tmp/tiny.pixood: the same with 32-wide blocks, 3 classes x 4 prototypes, label 64 (CLI tests of whole runs).
std::string make_tiny_cli_model(const TempDir& tmp);
// A CLI run that failed cleanly: exit code 1, an "error: " line, and `needle` in the output.
void expect_error(const CliResult& r, const std::string& needle);

// The message of the pixood::Error that `f` throws; a test failure if it throws nothing.
template <std::invocable F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "no pixood::Error thrown";
  return {};
}

// `f` throws a pixood::Error whose message contains `needle`.
template <std::invocable F>
void expect_error(F&& f, const std::string& needle) {
  EXPECT_THAT(error_of(f), ::testing::HasSubstr(needle));
}

// A w × h float RGB image of uniform [0, 1) values (deterministic per seed).
Image random_image(int w, int h, uint64_t seed);

void write_file(const std::filesystem::path& path, std::span<const unsigned char> bytes);
std::vector<unsigned char> read_file(const std::filesystem::path& path);

// Largest and mean |a - b|, and largest |b|, over two equally long arrays.
struct Diff {
  double max_abs = 0;
  double ref_max_abs = 0;
  double mean_abs = 0;
};
Diff compare(std::span<const float> actual, std::span<const float> reference);

}  // namespace pixood::test
