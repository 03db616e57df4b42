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
#include <dirent.h>
#include <dlfcn.h>
#include <pthread.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <string>
#include <thread>

#include "core/threads.h"

namespace pixood {

namespace {

constexpr int kMaxThreads = 1024;
constexpr int64_t kMaxChunks = std::numeric_limits<uint32_t>::max() / 2;

thread_local bool t_in_task = false;

// The profile (thread_pool.h): a flag read once per region; timers run only while it is on.
std::atomic<bool> g_profiling{std::getenv("PIXOOD_POOL_PROFILE") != nullptr};

int64_t wall_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
int64_t thread_cpu_ns() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1000000000LL + t.tv_nsec;
}

struct Profile {
  std::mutex mu;
  std::map<const void*, PoolSiteProfile> sites;
  // With PIXOOD_POOL_PROFILE: the sites, this thread's CPU time and each thread's run and run-queue wait
  // (/proc/self/task/*/schedstat), one line each, for benchmarks/scripts/thread_profile.py.
  ~Profile() {
    if (!std::getenv("PIXOOD_POOL_PROFILE")) return;
    std::fprintf(stderr, "pool-profile thread_cpu_ns %lld\n", static_cast<long long>(thread_cpu_ns()));
    if (DIR* d = opendir("/proc/self/task")) {
      while (const dirent* e = readdir(d)) {
        if (e->d_name[0] == '.') continue;
        std::ifstream in(std::string("/proc/self/task/") + e->d_name + "/schedstat");
        long long run = 0, wait = 0;
        if (in >> run >> wait)
          std::fprintf(stderr, "pool-profile task %s run_ns %lld wait_ns %lld\n", e->d_name, run, wait);
      }
      closedir(d);
    }
    for (const auto& [site, p] : sites) {
      Dl_info info{};
      const bool found = dladdr(site, &info) != 0 && info.dli_fname;
      std::fprintf(stderr,
                   "pool-profile site %s+0x%lx regions %lld inline_regions %lld chunks %lld helper_chunks %lld "
                   "caller_cpu_ns %lld wall_ns %lld end_wait_ns %lld helper_ns %lld helper_joins %lld "
                   "join_latency_ns %lld\n",
                   found ? info.dli_fname : "?",
                   static_cast<unsigned long>(static_cast<const char*>(site) -
                                              static_cast<const char*>(found ? info.dli_fbase : nullptr)),
                   static_cast<long long>(p.regions), static_cast<long long>(p.inline_regions),
                   static_cast<long long>(p.chunks), static_cast<long long>(p.helper_chunks),
                   static_cast<long long>(p.caller_cpu_ns), static_cast<long long>(p.wall_ns),
                   static_cast<long long>(p.end_wait_ns), static_cast<long long>(p.helper_ns),
                   static_cast<long long>(p.helper_joins), static_cast<long long>(p.join_latency_ns));
    }
  }
};

Profile& profile() {
  static Profile p;
  return p;
}

// One region's figures, added to its site's.
void record_region(const detail::ChunkBody& body, const PoolSiteProfile& r) {
  Profile& p = profile();
  const std::lock_guard lock(p.mu);
  PoolSiteProfile& s = p.sites[reinterpret_cast<const void*>(body.call)];
  s.site = reinterpret_cast<const void*>(body.call);
  s.regions += r.regions;
  s.inline_regions += r.inline_regions;
  s.chunks += r.chunks;
  s.helper_chunks += r.helper_chunks;
  s.caller_cpu_ns += r.caller_cpu_ns;
  s.wall_ns += r.wall_ns;
  s.end_wait_ns += r.end_wait_ns;
  s.helper_ns += r.helper_ns;
  s.helper_joins += r.helper_joins;
  s.join_latency_ns += r.join_latency_ns;
}

struct Slot {
  std::atomic<uint64_t> word{0};  // generation << 32 | next chunk
  std::atomic<uint32_t> done{0};  // chunks finished (or skipped after an exception)
  std::atomic<uint32_t> chunks{0};
  detail::ChunkBody body{};  // read only by a thread holding one of its chunks
  std::atomic<bool> failed{false};
  std::exception_ptr error;  // written by the thread that set `failed`, before its chunk counts as done
  // The profile's (only while it is on): the region's start, the helpers' chunks and their time.
  int64_t start_ns = 0;
  std::atomic<int64_t> helper_chunks{0}, helper_ns{0}, helper_joins{0}, join_latency_ns{0};
  // Under Pool::mu_:
  bool open = false, profiled = false;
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

void run_chunks(Slot& s, uint32_t generation, bool timed_helper = false) {
  uint32_t c = 0;
  bool first = true;
  while (claim(s, generation, c)) {
    const int64_t t0 = timed_helper ? wall_ns() : 0;
    if (timed_helper && first) {
      first = false;
      s.helper_joins.fetch_add(1, std::memory_order_relaxed);
      s.join_latency_ns.fetch_add(t0 - s.start_ns, std::memory_order_relaxed);
    }
    if (!s.failed.load(std::memory_order_relaxed)) {
      try {
        s.body.call(s.body.object, c);
      } catch (...) {
        if (!s.failed.exchange(true)) s.error = std::current_exception();
      }
    }
    if (timed_helper) {
      s.helper_chunks.fetch_add(1, std::memory_order_relaxed);
      s.helper_ns.fetch_add(wall_ns() - t0, std::memory_order_relaxed);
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
    const bool profiling = g_profiling.load(std::memory_order_relaxed);
    const int64_t w0 = profiling ? wall_ns() : 0, c0 = profiling ? thread_cpu_ns() : 0;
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
      s->profiled = profiling;
      if (profiling) {
        s->start_ns = w0;
        s->helper_chunks = 0;
        s->helper_ns = 0;
        s->helper_joins = 0;
        s->join_latency_ns = 0;
      }
      s->word.store(static_cast<uint64_t>(generation) << 32, std::memory_order_release);
    }
    for (int i = 0; i < helpers; ++i) wake_.notify_one();
    {
      const TaskScope task;
      run_chunks(*s, generation);
    }
    const int64_t w1 = profiling ? wall_ns() : 0;
    for (uint32_t d; (d = s->done.load(std::memory_order_acquire)) < chunks;) s->done.wait(d, std::memory_order_acquire);
    if (profiling) {
      PoolSiteProfile r;
      r.regions = 1;
      r.chunks = chunks;
      r.helper_chunks = s->helper_chunks.load(std::memory_order_relaxed);
      r.helper_ns = s->helper_ns.load(std::memory_order_relaxed);
      r.helper_joins = s->helper_joins.load(std::memory_order_relaxed);
      r.join_latency_ns = s->join_latency_ns.load(std::memory_order_relaxed);
      r.end_wait_ns = wall_ns() - w1;
      r.wall_ns = wall_ns() - w0;
      r.caller_cpu_ns = thread_cpu_ns() - c0;
      record_region(body, r);
    }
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
      const bool profiled = s->profiled;
      lock.unlock();
      run_chunks(*s, generation, profiled);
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

void set_pool_profiling(bool on) { g_profiling.store(on); }

std::vector<PoolSiteProfile> pool_profile() {
  Profile& p = profile();
  const std::lock_guard lock(p.mu);
  std::vector<PoolSiteProfile> out;
  for (const auto& [site, s] : p.sites) out.push_back(s);
  return out;
}

namespace detail {

void run_parallel(int64_t chunks, int threads, ChunkBody body) {
  if (threads <= 0) threads = pool_thread_count();
  threads = static_cast<int>(std::min<int64_t>({threads, chunks, kMaxThreads}));
  if (threads > 1 && !t_in_task && chunks <= kMaxChunks && Pool::instance()->run(chunks, threads - 1, body)) return;
  const bool profiling = !t_in_task && g_profiling.load(std::memory_order_relaxed);
  const int64_t w0 = profiling ? wall_ns() : 0, c0 = profiling ? thread_cpu_ns() : 0;
  {
    const TaskScope task;
    for (int64_t c = 0; c < chunks; ++c) body.call(body.object, c);
  }
  if (profiling) {
    PoolSiteProfile r;
    r.regions = r.inline_regions = 1;
    r.chunks = chunks;
    r.wall_ns = wall_ns() - w0;
    r.caller_cpu_ns = thread_cpu_ns() - c0;
    record_region(body, r);
  }
}

}  // namespace detail

}  // namespace pixood
