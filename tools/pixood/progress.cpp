// Progress bar.
#include "progress.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>

namespace pixood::cli {

namespace {

std::string clock_text(double seconds) {
  const int s = static_cast<int>(seconds + 0.5);
  return s >= 3600 ? fmt::format("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60) : fmt::format("{:02}:{:02}", s / 60, s % 60);
}

}  // namespace

Progress::Progress(std::string label, int64_t total)
    : label_(std::move(label)), total_(std::max<int64_t>(total, 1)), tty_(isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()), last_print_(start_) {}

Progress::~Progress() { finish(); }

void Progress::tick(int64_t done, const std::string& note) {
  const auto now = std::chrono::steady_clock::now();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const bool last = done >= total_;
  if (last && printed_ >= total_) return;  // the end is drawn once (a caller may tick it again when it finishes)
  if (!tty_ && !last && std::chrono::duration<double>(now - last_print_).count() < 5.0) return;
  last_print_ = now;
  printed_ = done;
  const double frac = static_cast<double>(done) / static_cast<double>(total_);
  const double eta = done > 0 ? elapsed * (1.0 - frac) / frac : 0.0;
  constexpr int kWidth = 30;
  const int filled = static_cast<int>(frac * kWidth);
  const std::string bar = std::string(static_cast<size_t>(filled), '#') + std::string(static_cast<size_t>(kWidth - filled), '.');
  const std::string line = fmt::format("{} [{}] {}/{} {:3.0f}%  elapsed {}  eta {}{}{}", label_, bar, done, total_,
                                       100.0 * frac, clock_text(elapsed), clock_text(eta), note.empty() ? "" : "  ", note);
  if (tty_) {
    fmt::print(stderr, "\r{}\x1b[K", line);
  } else {
    fmt::print(stderr, "{}\n", line);
  }
  std::fflush(stderr);
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  if (tty_) fmt::print(stderr, "\n");
}

void PhaseProgress::tick(const std::string& phase, int64_t done, int64_t total, const std::string& note) {
  if (!bar_ || phase != phase_) {
    finish();
    bar_ = std::make_unique<Progress>(phase, total);
    phase_ = phase;
  }
  bar_->tick(done, note);
}

void PhaseProgress::finish() {
  if (bar_) bar_->finish();
  bar_.reset();
}

std::function<void(const std::string&, int64_t, int64_t, const std::string&)> PhaseProgress::callback() {
  return [this](const std::string& phase, int64_t done, int64_t total, const std::string& note) {
    tick(phase, done, total, note);
  };
}

}  // namespace pixood::cli
