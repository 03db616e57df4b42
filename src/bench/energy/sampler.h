// A background thread that takes a reading at a fixed interval (power in W, or raw energy counters), plus the
// integrations the sensors share (mean power, trapezoidal energy, counter deltas with wrap-around).
#pragma once
#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <optional>
#include <span>
#include <thread>
#include <vector>

namespace pixood::bench {

struct Sample {
  double t_s = 0;              // seconds since start()
  std::vector<double> values;  // one reading (e.g. {watts}, or one counter per package)
};

class PeriodicSampler {
 public:
  // `read` returns nullopt when a reading fails (counted, not stored). It runs on the sampler thread.
  using ReadFn = std::function<std::optional<std::vector<double>>()>;
  PeriodicSampler(ReadFn read, std::chrono::milliseconds interval);
  ~PeriodicSampler();
  PeriodicSampler(const PeriodicSampler&) = delete;
  PeriodicSampler& operator=(const PeriodicSampler&) = delete;

  // Reads once now, then every interval on a background thread until stop(), which reads a last time.
  void start();
  std::vector<Sample> stop();
  bool active() const { return thread_.joinable(); }  // between start() and stop()
  double elapsed_s() const;  // start() to stop()
  size_t failed_reads() const { return failed_; }

 private:
  void take(std::chrono::steady_clock::time_point now);

  ReadFn read_;
  std::chrono::milliseconds interval_;
  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool running_ = false;
  std::chrono::steady_clock::time_point start_, stop_;
  std::vector<Sample> samples_;
  size_t failed_ = 0;
};

// Arithmetic mean of values[index] over the samples (uniform in time: the paper's "mean power draw").
double mean_value(std::span<const Sample> samples, size_t index = 0);
// ∫ value dt by the trapezoid rule over the sample times (J when values are W).
double trapezoid_integral(std::span<const Sample> samples, size_t index = 0);
// Σ of the increments of a counter read at successive times; a decrease means one wrap at `max_range`
// (a counter that wraps more than once between two readings cannot be told apart: sample often enough).
double counter_increase(std::span<const double> readings, double max_range);

}  // namespace pixood::bench
