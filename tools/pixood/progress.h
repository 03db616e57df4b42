// A progress bar with ETA on stderr: redrawn in place on a terminal, a line every few seconds otherwise.
#pragma once
#include <chrono>
#include <string>

namespace pixood::cli {

class Progress {
 public:
  Progress(std::string label, int64_t total);
  ~Progress();
  void tick(int64_t done, const std::string& note = {});
  void finish();

 private:
  std::string label_;
  int64_t total_;
  bool tty_;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_, last_print_;
};

}  // namespace pixood::cli
