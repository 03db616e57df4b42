// The pool behind parallel_for (core/thread_pool.h). One process-wide set of workers, started when a region
// first asks for them, and a fixed set of region slots (several host threads may run regions at once), each
// region taking up to its thread count − 1 helpers.
//
// A slot is never freed, so a helper that arrives late may still look at it: it claims chunks only by a
// compare-and-swap on (generation, next chunk), which fails once its region has ended (every chunk handed out) or
// the slot holds a newer region. The caller waits for the count of finished chunks, never for a helper that holds
// none.
#include "core/thread_pool.h"

#ifdef _OPENMP
#include <omp.h>
#endif
#include <pthread.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdlib>
#include <exception>
#include <limits>
#include <mutex>
#include <thread>

#include "core/threads.h"

namespace pixood {

namespace {

constexpr int kMaxThreads = 1024;
constexpr int64_t kMaxChunks = std::numeric_limits<uint32_t>::max() / 2;

thread_local bool t_in_task = false;

struct Slot {
  std::atomic<uint64_t> word{0};  // generation << 32 | next chunk
  std::atomic<uint32_t> done{0};  // chunks finished (or skipped after an exception)
  std::atomic<uint32_t> chunks{0};
  detail::ChunkBody body{};  // read only by a thread holding one of its chunks
  std::atomic<bool> failed{false};
  std::exception_ptr error;  // written by the thread that set `failed`, before its chunk counts as done
  // Under Pool::mu_:
  bool open = false;
  uint32_t generation = 0;
  int helpers_wanted = 0, helpers_joined = 0;
};

// Claims the next chunk of the slot's region `generation`; false once none is left or the region has ended.
bool claim(Slot& s, uint32_t generation, uint32_t& chunk) {
  uint64_t w = s.word.load(std::memory_order_acquire);
  for (;;) {
    if (static_cast<uint32_t>(w >> 32) != generation) return false;
    const auto next = static_cast<uint32_t>(w);
    if (next >= s.chunks.load(std::memory_order_relaxed)) return false;
    if (s.word.compare_exchange_weak(w, w + 1, std::memory_order_acq_rel, std::memory_order_acquire)) {
      chunk = next;
      return true;
    }
  }
}

void run_chunks(Slot& s, uint32_t generation) {
  uint32_t c = 0;
  while (claim(s, generation, c)) {
    if (!s.failed.load(std::memory_order_relaxed)) {
      try {
        s.body.call(s.body.object, c);
      } catch (...) {
        if (!s.failed.exchange(true)) s.error = std::current_exception();
      }
    }
    const uint32_t chunks = s.chunks.load(std::memory_order_relaxed);
    // The caller may end the region as soon as the count is full: the slot itself stays.
    if (s.done.fetch_add(1, std::memory_order_acq_rel) + 1 == chunks) s.done.notify_all();
  }
}

// Inside a chunk OpenMP regions (oneDNN's included) stay on their thread: the pool already shares out the work.
class TaskScope {
 public:
  TaskScope() : was_(t_in_task) {
    t_in_task = true;
#ifdef _OPENMP
    omp_threads_ = omp_get_max_threads();
    if (omp_threads_ != 1) omp_set_num_threads(1);
#endif
  }
  ~TaskScope() {
    t_in_task = was_;
#ifdef _OPENMP
    if (omp_threads_ != 1) omp_set_num_threads(omp_threads_);
#endif
  }
  TaskScope(const TaskScope&) = delete;
  TaskScope& operator=(const TaskScope&) = delete;

 private:
  bool was_;
  int omp_threads_ = 1;
};

class Pool {
 public:
  // Runs the region on the caller and up to helpers workers; false when every slot is taken (run it inline).
  bool run(int64_t chunks, int helpers, detail::ChunkBody body) {
    Slot* s = nullptr;
    uint32_t generation = 0;
    {
      const std::lock_guard lock(mu_);
      for (Slot& candidate : slots_) {
        if (!candidate.open) {
          s = &candidate;
          break;
        }
      }
      if (!s) return false;
      while (workers_ < helpers) {
        std::thread([this] { work(); }).detach();
        ++workers_;
      }
      s->open = true;
      generation = ++s->generation;
      s->helpers_wanted = helpers;
      s->helpers_joined = 0;
      s->body = body;
      s->chunks.store(static_cast<uint32_t>(chunks), std::memory_order_relaxed);
      s->done.store(0, std::memory_order_relaxed);
      s->failed.store(false, std::memory_order_relaxed);
      s->error = nullptr;
      s->word.store(static_cast<uint64_t>(generation) << 32, std::memory_order_release);
    }
    for (int i = 0; i < helpers; ++i) wake_.notify_one();
    {
      const TaskScope task;
      run_chunks(*s, generation);
    }
    for (uint32_t d; (d = s->done.load(std::memory_order_acquire)) < chunks;) s->done.wait(d, std::memory_order_acquire);
    std::exception_ptr error = std::move(s->error);
    {
      const std::lock_guard lock(mu_);
      s->open = false;
    }
    if (error) std::rethrow_exception(error);
    return true;
  }

  // After fork() only the forking thread exists in the child: it gets a fresh pool (the old one's workers are
  // gone; its memory is left as it was).
  static Pool*& instance() {
    static Pool* pool = [] {
      pthread_atfork(nullptr, nullptr, [] { instance() = new Pool; });
      return new Pool;
    }();
    return pool;
  }

 private:
  void work() {
    const TaskScope task;  // a worker runs nothing but chunks
    std::unique_lock lock(mu_);
    for (;;) {
      Slot* s = nullptr;
      for (Slot& candidate : slots_) {
        if (candidate.open && candidate.helpers_joined < candidate.helpers_wanted &&
            static_cast<uint32_t>(candidate.word.load(std::memory_order_relaxed)) <
                candidate.chunks.load(std::memory_order_relaxed)) {
          s = &candidate;
          break;
        }
      }
      if (!s) {
        wake_.wait(lock);
        continue;
      }
      ++s->helpers_joined;
      const uint32_t generation = s->generation;
      lock.unlock();
      run_chunks(*s, generation);
      lock.lock();
    }
  }

  std::mutex mu_;
  std::condition_variable wake_;
  int workers_ = 0;
  std::array<Slot, 64> slots_;
};

}  // namespace

int pool_thread_count() {
  if (const int n = scoped_pool_threads(); n > 0) return n;
  if (const int n = process_default_threads().load(); n > 0) return n;
  return unset_thread_count();
}

int unset_thread_count() {
#ifdef _OPENMP
  return omp_get_max_threads();
#else
  static const int n = [] {
    if (const char* env = std::getenv("OMP_NUM_THREADS")) {
      const int v = std::atoi(env);
      if (v > 0) return v;
    }
    return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  }();
  return n;
#endif
}

bool in_pool_task() { return t_in_task; }

namespace detail {

void run_parallel(int64_t chunks, int threads, ChunkBody body) {
  if (threads <= 0) threads = pool_thread_count();
  threads = static_cast<int>(std::min<int64_t>({threads, chunks, kMaxThreads}));
  if (threads > 1 && !t_in_task && chunks <= kMaxChunks && Pool::instance()->run(chunks, threads - 1, body)) return;
  const TaskScope task;
  for (int64_t c = 0; c < chunks; ++c) body.call(body.object, c);
}

}  // namespace detail

}  // namespace pixood
