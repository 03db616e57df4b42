// `pixood bench --soak N`: N frames through one Session, cycling over a small set of frame sizes, watching the
// resident memory and the latency over time (docs/security.md "Soak"): a leak or a cache that grows shows as RSS
// growth after the warm-up, a slowdown as a later window's p99 above the first's. Each frame's process CPU time is
// recorded beside its wall time: preemption by other processes or the host lengthens the wall time only, so the CPU
// time's windows tell pixood's own slowdown apart from the machine's noise.
#pragma once
#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

#include "bench/stats.h"
#include "pixood/image.h"
#include "pixood/session.h"

namespace pixood::bench {

struct SoakWindow {
  int first_frame = 0;
  LatencyStats stats;  // wall time per frame
  LatencyStats cpu;    // process CPU time per frame (all threads)
  int64_t rss_end = 0;  // resident bytes at the window's end
};

struct SoakResult {
  int frames = 0;                            // timed, after the warm-up
  std::vector<std::pair<int, int>> sizes;    // width, height of the frames cycled over
  int warmup_frames = 0;
  int64_t rss_after_warmup = 0, rss_end = 0, rss_max = 0;  // rss_max: the largest of the windows' ends
  std::vector<SoakWindow> windows;
  // The largest growth of RSS after the warm-up (max over windows − after warm-up), the figure the 1 MB bound is on.
  int64_t rss_growth() const { return rss_max - rss_after_warmup; }
};

using SoakProgress = std::function<void(int64_t done, int64_t total)>;

// The frame sizes of a soak on `frame`: the whole frame and two crops of other aspect ratios (each its own plan:
// another patch grid and other upsample tables). Crops are at least 16 × 16.
std::vector<Image> soak_frames(const Image& frame);

// Runs `warmup` passes over every frame (at least one), then `frames` frames cycling over them, in windows of
// `window` frames.
SoakResult run_soak(Session& session, const std::vector<Image>& frames, int count, int window, int warmup,
                    const SoakProgress& progress = {});

}  // namespace pixood::bench
