// A progress bar with ETA on stderr: redrawn in place on a terminal, a line every few seconds otherwise.
#pragma once
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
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
  int64_t printed_ = -1;  // `done` of the last line drawn: a repeated final tick draws nothing
  std::chrono::steady_clock::time_point start_, last_print_;
};

// Bars for work reported by phase (the library's progress callbacks): a new phase finishes the previous bar.
class PhaseProgress {
 public:
  void tick(const std::string& phase, int64_t done, int64_t total, const std::string& note = {});
  void finish();
  // A callback for the library, drawing into this object (which must outlive it).
  std::function<void(const std::string&, int64_t, int64_t, const std::string&)> callback();

 private:
  std::unique_ptr<Progress> bar_;
  std::string phase_;
};

}  // namespace pixood::cli
