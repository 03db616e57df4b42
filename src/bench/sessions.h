// `pixood bench --sessions N`: throughput of N Sessions on one Model, each in its own thread, beside one Session
// using all their threads; and what each extra Session costs in memory (the weights are shared).
#pragma once
#include <cstdint>
#include <functional>

#include "bench/stats.h"
#include "pixood/image.h"
#include "pixood/model.h"

namespace pixood::bench {

struct SessionsResult {
  int sessions = 0;
  int threads_per_session = 0;
  int frames_per_session = 0;
  double one_session_fps = 0;   // one Session with sessions × threads_per_session threads, frames in a row
  LatencyStats one_session;
  double all_sessions_fps = 0;  // N Sessions at once: N · frames / wall time
  LatencyStats per_frame;       // every frame of every Session
  // Resident memory (bytes) after the Model is open, after the first Session's warm-up and after all Sessions'.
  int64_t rss_model = 0, rss_one_session = 0, rss_all_sessions = 0;
  size_t weights_bytes = 0;     // Model::prepared_bytes(): held once, whatever the number of Sessions
};

using SessionsProgress = std::function<void(int64_t done, int64_t total)>;

// `options.threads` is the threads of each Session (0 = the cores divided among the Sessions).
SessionsResult run_sessions(const Model& model, SessionOptions options, int sessions, int frames, int warmup,
                            const Image& frame, const SessionsProgress& progress = {});

}  // namespace pixood::bench
