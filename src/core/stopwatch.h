// Wall-clock milliseconds for stage timings (steady clock).
#pragma once
#include <chrono>

namespace pixood {

using Clock = std::chrono::steady_clock;

inline double ms_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

// Milliseconds since `t`, and moves `t` to now: consecutive calls time consecutive stages.
inline double ms_since(Clock::time_point& t) {
  const auto now = Clock::now();
  const double ms = ms_between(t, now);
  t = now;
  return ms;
}

}  // namespace pixood
