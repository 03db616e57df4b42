#include "bench/soak.h"

#include <time.h>

#include <algorithm>

#include "bench/memory.h"
#include "core/check.h"
#include "core/stopwatch.h"

namespace pixood::bench {

namespace {

Image crop(const Image& f, int w, int h) {
  Image c;
  c.width = w;
  c.height = h;
  c.planes.resize(static_cast<size_t>(3) * w * h);
  for (int ch = 0; ch < 3; ++ch)
    for (int y = 0; y < h; ++y)
      std::copy_n(f.planes.data() + (static_cast<size_t>(ch) * f.height + y) * f.width, w,
                  c.planes.data() + (static_cast<size_t>(ch) * h + y) * w);
  return c;
}

double process_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

}  // namespace

std::vector<Image> soak_frames(const Image& frame) {
  PIXOOD_CHECK(frame.width >= 32 && frame.height >= 32, "soak frame {}x{} is too small (at least 32x32)", frame.width,
               frame.height);
  return {frame, crop(frame, frame.width, frame.height * 3 / 4), crop(frame, frame.width * 3 / 4, frame.height / 2)};
}

SoakResult run_soak(Session& session, const std::vector<Image>& frames, int count, int window, int warmup,
                    const SoakProgress& progress) {
  PIXOOD_CHECK(!frames.empty(), "soak: no frames");
  PIXOOD_CHECK(count >= 1, "--soak must be at least 1 frame, got {}", count);
  PIXOOD_CHECK(window >= 1, "--soak-window must be at least 1 frame, got {}", window);
  SoakResult r;
  r.frames = count;
  for (const Image& f : frames) r.sizes.emplace_back(f.width, f.height);
  Detection d;
  // Every size once per warm-up pass: the plans, the allocator's pools and the page cache settle.
  for (int p = 0; p < std::max(1, warmup); ++p)
    for (const Image& f : frames) session.detect(f, d);
  r.warmup_frames = std::max(1, warmup) * static_cast<int>(frames.size());
  r.rss_after_warmup = memory_usage().current_rss_bytes;
  r.rss_max = r.rss_after_warmup;

  std::vector<double> ms, cpu_ms;
  ms.reserve(static_cast<size_t>(window));
  cpu_ms.reserve(static_cast<size_t>(window));
  for (int i = 0; i < count; ++i) {
    const double c0 = process_cpu_ms();
    const auto t0 = Clock::now();
    session.detect(frames[static_cast<size_t>(i) % frames.size()], d);
    ms.push_back(ms_between(t0, Clock::now()));
    cpu_ms.push_back(std::max(0.0, process_cpu_ms() - c0));
    if (static_cast<int>(ms.size()) == window || i + 1 == count) {
      SoakWindow w;
      w.first_frame = i + 1 - static_cast<int>(ms.size());
      w.stats = latency_stats(ms);
      w.cpu = latency_stats(cpu_ms);
      w.rss_end = memory_usage().current_rss_bytes;
      r.rss_max = std::max(r.rss_max, w.rss_end);
      r.windows.push_back(w);
      ms.clear();
      cpu_ms.clear();
    }
    if (progress) progress(i + 1, count);
  }
  r.rss_end = r.windows.back().rss_end;
  return r;
}

}  // namespace pixood::bench
