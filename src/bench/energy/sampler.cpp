// Periodic sampling thread and integrations.
#include "bench/energy/sampler.h"

#include "core/check.h"

namespace pixood::bench {

PeriodicSampler::PeriodicSampler(ReadFn read, std::chrono::milliseconds interval)
    : read_(std::move(read)), interval_(interval) {
  PIXOOD_CHECK(interval_.count() > 0, "sampling interval must be positive, got {} ms", interval_.count());
}

PeriodicSampler::~PeriodicSampler() {
  if (thread_.joinable()) stop();
}

void PeriodicSampler::take(std::chrono::steady_clock::time_point now) {
  std::optional<std::vector<double>> v = read_();
  std::lock_guard<std::mutex> lock(mutex_);
  if (!v) {
    ++failed_;
    return;
  }
  samples_.push_back({std::chrono::duration<double>(now - start_).count(), std::move(*v)});
}

void PeriodicSampler::start() {
  PIXOOD_CHECK(!thread_.joinable(), "sampler started twice");
  samples_.clear();
  failed_ = 0;
  start_ = std::chrono::steady_clock::now();
  take(start_);
  running_ = true;
  thread_ = std::thread([this] {
    auto next = start_ + interval_;
    std::unique_lock<std::mutex> lock(mutex_);
    while (running_) {
      if (wake_.wait_until(lock, next, [this] { return !running_; })) break;
      lock.unlock();
      take(std::chrono::steady_clock::now());
      lock.lock();
      next += interval_;
    }
  });
}

std::vector<Sample> PeriodicSampler::stop() {
  PIXOOD_CHECK(thread_.joinable(), "sampler stopped before it was started");
  {
    std::lock_guard<std::mutex> lock(mutex_);
    running_ = false;
  }
  wake_.notify_all();
  thread_.join();
  stop_ = std::chrono::steady_clock::now();
  take(stop_);
  return samples_;
}

double PeriodicSampler::elapsed_s() const { return std::chrono::duration<double>(stop_ - start_).count(); }

double mean_value(std::span<const Sample> samples, size_t index) {
  PIXOOD_CHECK(!samples.empty(), "mean of no samples");
  double sum = 0;
  for (const Sample& s : samples) sum += s.values.at(index);
  return sum / static_cast<double>(samples.size());
}

double trapezoid_integral(std::span<const Sample> samples, size_t index) {
  double e = 0;
  for (size_t i = 1; i < samples.size(); ++i)
    e += 0.5 * (samples[i].values.at(index) + samples[i - 1].values.at(index)) * (samples[i].t_s - samples[i - 1].t_s);
  return e;
}

double counter_increase(std::span<const double> readings, double max_range) {
  double total = 0;
  for (size_t i = 1; i < readings.size(); ++i) {
    double d = readings[i] - readings[i - 1];
    if (d < 0) d += max_range;
    total += d;
  }
  return total;
}

}  // namespace pixood::bench
