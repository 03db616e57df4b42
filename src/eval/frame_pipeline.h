// Ordered parallel map over frames: produce(i) on worker threads, consume(i) on the caller in index order.
#pragma once
#include <condition_variable>
#include <cstddef>
#include <exception>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <utility>
#include <vector>

namespace pixood::eval {

// Runs produce(i) for i in [begin, end) on `threads` workers (inline on the caller when threads <= 0), at most
// `window` results ahead of the consumer (bounded memory), and consume(i, result) on the calling thread in
// index order, so results merge deterministically. consume returning false stops the pipeline. An exception from
// produce(i) is rethrown on the calling thread when i's turn comes, so the first failing frame in order is named.
template <class T>
void ordered_pipeline(size_t begin, size_t end, int threads, size_t window, const std::function<T(size_t)>& produce,
                      const std::function<bool(size_t, T&)>& consume) {
  if (threads <= 0) {
    for (size_t i = begin; i < end; ++i) {
      T r = produce(i);
      if (!consume(i, r)) return;
    }
    return;
  }
  struct Slot {
    std::optional<T> value;
    std::exception_ptr error;
  };
  std::mutex mu;
  std::condition_variable cv;
  std::map<size_t, Slot> done;
  size_t next = begin, consumed = begin;
  bool stop = false;
  if (window < static_cast<size_t>(threads)) window = static_cast<size_t>(threads);
  auto worker = [&] {
    for (;;) {
      size_t i;
      {
        std::unique_lock<std::mutex> lock(mu);
        cv.wait(lock, [&] { return stop || next >= end || next < consumed + window; });
        if (stop || next >= end) return;
        i = next++;
      }
      Slot s;
      try {
        s.value.emplace(produce(i));
      } catch (...) {
        s.error = std::current_exception();
      }
      {
        std::lock_guard<std::mutex> lock(mu);
        done.emplace(i, std::move(s));
      }
      cv.notify_all();
    }
  };
  std::vector<std::thread> pool;
  struct Joiner {
    std::vector<std::thread>& pool;
    std::mutex& mu;
    std::condition_variable& cv;
    bool& stop;
    ~Joiner() {
      {
        std::lock_guard<std::mutex> lock(mu);
        stop = true;
      }
      cv.notify_all();
      for (std::thread& t : pool) t.join();
    }
  } joiner{pool, mu, cv, stop};
  for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (size_t i = begin; i < end; ++i) {
    Slot s;
    {
      std::unique_lock<std::mutex> lock(mu);
      cv.wait(lock, [&] { return done.count(i) > 0; });
      s = std::move(done.at(i));
      done.erase(i);
      consumed = i + 1;
    }
    cv.notify_all();
    if (s.error) std::rethrow_exception(s.error);
    if (!consume(i, *s.value)) return;
  }
}

}  // namespace pixood::eval
