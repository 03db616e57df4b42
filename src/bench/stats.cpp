// Latency statistics.
#include "bench/stats.h"

#include <algorithm>
#include <cmath>

#include "core/check.h"

namespace pixood::bench {

double percentile_sorted(std::span<const double> sorted, double q) {
  PIXOOD_CHECK(!sorted.empty(), "percentile of an empty series");
  PIXOOD_CHECK(q >= 0 && q <= 100, "percentile {} is outside [0, 100]", q);
  const double h = static_cast<double>(sorted.size() - 1) * q / 100.0;
  const size_t lo = static_cast<size_t>(std::floor(h));
  if (lo + 1 >= sorted.size()) return sorted.back();
  const double frac = h - static_cast<double>(lo);
  return sorted[lo] + frac * (sorted[lo + 1] - sorted[lo]);
}

double percentile(std::span<const double> values, double q) {
  std::vector<double> v(values.begin(), values.end());
  std::sort(v.begin(), v.end());
  return percentile_sorted(v, q);
}

LatencyStats latency_stats(std::span<const double> ms) {
  PIXOOD_CHECK(!ms.empty(), "latency statistics of an empty series");
  std::vector<double> v(ms.begin(), ms.end());
  for (double x : v) PIXOOD_CHECK(std::isfinite(x) && x >= 0, "latency series holds {}, not a time", x);
  std::sort(v.begin(), v.end());
  LatencyStats s;
  s.count = v.size();
  double sum = 0;
  for (double x : v) sum += x;
  s.mean_ms = sum / static_cast<double>(v.size());
  double ss = 0;
  for (double x : v) ss += (x - s.mean_ms) * (x - s.mean_ms);
  s.stddev_ms = v.size() > 1 ? std::sqrt(ss / static_cast<double>(v.size() - 1)) : 0.0;
  s.min_ms = v.front();
  s.max_ms = v.back();
  s.p50_ms = percentile_sorted(v, 50);
  s.p90_ms = percentile_sorted(v, 90);
  s.p99_ms = percentile_sorted(v, 99);
  s.fps = s.mean_ms > 0 ? 1000.0 / s.mean_ms : 0.0;
  return s;
}

}  // namespace pixood::bench
