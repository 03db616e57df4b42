// Helpers shared by the test programs: fixture paths, temporary folders, running the CLI, comparing arrays.
#pragma once
#include <filesystem>
#include <span>
#include <string>
#include <vector>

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
// Runs build/pixood with the given arguments (each passed as one argv entry).
CliResult run_cli(const std::vector<std::string>& args);

void write_file(const std::filesystem::path& path, std::span<const unsigned char> bytes);
std::vector<unsigned char> read_file(const std::filesystem::path& path);

// Largest |a - b| and largest |b| over two equally long arrays.
struct Diff {
  double max_abs = 0;
  double ref_max_abs = 0;
};
Diff compare(std::span<const float> actual, std::span<const float> reference);

}  // namespace pixood::test
