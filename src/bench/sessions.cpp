#include "bench/sessions.h"

#include <algorithm>
#include <atomic>
#include <thread>
#include <vector>

#include "bench/memory.h"
#include "core/check.h"
#include "core/stopwatch.h"
#include "pixood/runtime.h"

namespace pixood::bench {

namespace {

LatencyStats timed(Session& s, const Image& frame, int frames, std::vector<double>& ms, std::atomic<int64_t>& done,
                   const SessionsProgress& progress, int64_t total) {
  Detection d;
  for (int i = 0; i < frames; ++i) {
    const auto t0 = Clock::now();
    s.detect(frame, d);
    ms.push_back(ms_between(t0, Clock::now()));
    const int64_t n = ++done;
    if (progress) progress(n, total);
  }
  return latency_stats(ms);
}

}  // namespace

SessionsResult run_sessions(const Model& model, SessionOptions options, int sessions, int frames, int warmup,
                            const Image& frame, const SessionsProgress& progress) {
  PIXOOD_CHECK(sessions >= 1, "sessions must be at least 1, got {}", sessions);
  PIXOOD_CHECK(frames >= 1, "frames per session must be at least 1, got {}", frames);
  SessionsResult r;
  r.sessions = sessions;
  r.frames_per_session = frames;
  r.threads_per_session = options.threads > 0 ? options.threads : std::max(1, default_threads() / sessions);
  r.rss_model = memory_usage().current_rss_bytes;
  const int64_t total = static_cast<int64_t>(frames) * (sessions + 1);
  std::atomic<int64_t> done{0};

  // One Session with every thread: the latency mode a single camera gets.
  {
    SessionOptions one = options;
    one.threads = r.threads_per_session * sessions;
    Session s = model.session(one);
    Detection d;
    for (int i = 0; i < std::max(1, warmup); ++i) s.detect(frame, d);
    std::vector<double> ms;
    const auto t0 = Clock::now();
    r.one_session = timed(s, frame, frames, ms, done, progress, total);
    r.one_session_fps = frames / (ms_between(t0, Clock::now()) * 1e-3);
  }

  options.threads = r.threads_per_session;
  std::vector<Session> all;
  for (int k = 0; k < sessions; ++k) {
    all.push_back(model.session(options));
    Detection d;
    for (int i = 0; i < std::max(1, warmup); ++i) all.back().detect(frame, d);
    if (k == 0) r.rss_one_session = memory_usage().current_rss_bytes;
  }
  r.rss_all_sessions = memory_usage().current_rss_bytes;
  r.weights_bytes = model.prepared_bytes();

  std::vector<std::vector<double>> ms(static_cast<size_t>(sessions));
  std::vector<std::thread> threads;
  std::vector<std::exception_ptr> errors(static_cast<size_t>(sessions));
  const auto t0 = Clock::now();
  for (int k = 0; k < sessions; ++k) {
    threads.emplace_back([&, k] {
      try {
        timed(all[static_cast<size_t>(k)], frame, frames, ms[static_cast<size_t>(k)], done, progress, total);
      } catch (...) {
        errors[static_cast<size_t>(k)] = std::current_exception();
      }
    });
  }
  for (std::thread& t : threads) t.join();
  const double wall_s = ms_between(t0, Clock::now()) * 1e-3;
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);
  std::vector<double> every;
  for (const auto& v : ms) every.insert(every.end(), v.begin(), v.end());
  r.per_frame = latency_stats(every);
  r.all_sessions_fps = static_cast<double>(every.size()) / wall_s;
  return r;
}

}  // namespace pixood::bench
