// Latency statistics over a timing series: mean, min/max, percentiles (NumPy's default "linear") and FPS.
#pragma once
#include <span>
#include <string>
#include <vector>

namespace pixood::bench {

// Percentile q ∈ [0, 100] of `values` as NumPy's np.percentile(values, q) with its default method "linear"
// (Hyndman–Fan type 7): sorted x[0..n−1], h = (n − 1)·q/100, x[⌊h⌋] + (h − ⌊h⌋)·(x[⌊h⌋+1] − x[⌊h⌋]).
// Throws for an empty series or q outside [0, 100].
double percentile(std::span<const double> values, double q);
// The same on an already sorted series (ascending).
double percentile_sorted(std::span<const double> sorted, double q);

struct LatencyStats {
  size_t count = 0;
  double mean_ms = 0, min_ms = 0, p50_ms = 0, p90_ms = 0, p99_ms = 0, max_ms = 0;
  double stddev_ms = 0;  // sample standard deviation (n − 1); 0 for one value
  double fps = 0;        // 1000 / mean_ms (0 when mean_ms is 0)
};

// Throws for an empty series or a non-finite or negative value.
LatencyStats latency_stats(std::span<const double> ms);

// What `percentile` computes, in words, for reports.
inline constexpr const char* kPercentileDefinition =
    "linear interpolation between order statistics (NumPy's default np.percentile method, Hyndman-Fan type 7)";

}  // namespace pixood::bench
