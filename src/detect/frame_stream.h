// Detection over a stream of frames, the pipeline shared by video inputs (video/detect_video.h) and robot logs
// (robotlog/detect_mcap.h): a reader thread pulls frames from a FrameSource (decoding ahead into a bounded queue),
// the calling thread detects each with one Session and hands it to on_frame.
//
// live: frames are paced by their `time` (seconds on the source's clock: a file plays at its own rate) and the
// detector always takes the newest; a frame still waiting when a newer one arrives is dropped and counted.
// Otherwise nothing is dropped and the reader waits for the detector. A source that throws ends the stream: the
// frames before the error are detected first, then the error is returned in read_error (not thrown). An exception
// from on_frame or detect stops the reader and propagates; on_frame returning false ends the stream early.
#pragma once
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "pixood/session.h"
#include "detect/bounded_queue.h"

namespace pixood::detect {

// Frame: a movable type with `double time` and `ImageView view() const`.
template <class Frame>
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // The next frame to detect (runs in the reader thread); false at the end.
  virtual bool next(Frame& out) = 0;
};

struct StreamOptions {
  bool live = false;
  size_t queue = 8;  // frames decoded ahead (live: 1, the newest)
};

struct StreamResult {
  int64_t detected = 0;
  int64_t dropped = 0;     // by live
  std::string read_error;  // what ended the source early, after every frame before it was detected
};

template <class Frame>
StreamResult detect_stream(Session& session, FrameSource<Frame>& source, const StreamOptions& o,
                           const std::function<bool(Frame&, const Detection&)>& on_frame) {
  using Clock = std::chrono::steady_clock;
  struct Item {
    Frame frame;
    std::optional<std::string> error;
  };
  BoundedQueue<Item> frames(o.live ? 1 : o.queue);
  std::mutex stop_mutex;
  std::condition_variable stop_cv;
  bool stop = false;
  std::thread reader([&] {
    try {
      std::optional<double> first;
      const auto wall0 = Clock::now();
      for (;;) {
        Frame f;
        if (!source.next(f)) break;
        if (!o.live) {
          if (!frames.push({std::move(f), {}})) return;
          continue;
        }
        if (!first) first = f.time;
        // Waits for the frame's time on the source's clock, or until the consumer stops (a long gap in a log).
        const auto due = wall0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(
                                     std::max(0.0, f.time - *first)));
        {
          std::unique_lock lock(stop_mutex);
          if (stop_cv.wait_until(lock, due, [&] { return stop; })) return;
        }
        if (!frames.push_latest({std::move(f), {}})) return;
      }
    } catch (const std::exception& e) {
      frames.push({Frame{}, std::string(e.what())});
    }
    frames.close();
  });
  // Whatever ends the loop (an exception included), the reader is stopped and joined before the queue goes.
  struct Join {
    BoundedQueue<Item>& frames;
    std::thread& reader;
    std::mutex& m;
    std::condition_variable& cv;
    bool& stop;
    void now() {
      {
        std::lock_guard lock(m);
        stop = true;
      }
      cv.notify_all();
      frames.close();
      if (reader.joinable()) reader.join();
    }
    ~Join() { now(); }
  } join{frames, reader, stop_mutex, stop_cv, stop};

  StreamResult r;
  Detection d;
  while (std::optional<Item> item = frames.pop()) {
    if (item->error) {
      r.read_error = *item->error;
      break;
    }
    session.detect(item->frame.view(), d);
    ++r.detected;
    if (!on_frame(item->frame, d)) break;
  }
  join.now();
  r.dropped = frames.dropped();
  return r;
}

}  // namespace pixood::detect
