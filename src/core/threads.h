// Thread counts: pixood's own pool (core/thread_pool.h, the per-frame path) and OpenMP (the offline fit and synth
// loops), usable where OpenMP is off (the clang fuzz and TSan builds: clang 14 crashes compiling Highway kernels
// inside OpenMP regions, so there the OpenMP loops run on one thread; the pool still runs its threads).
#pragma once

#ifdef _OPENMP
#include <omp.h>
#endif

#include <atomic>

namespace pixood {

inline void set_thread_count(int n) {
#ifdef _OPENMP
  if (n > 0) omp_set_num_threads(n);
#else
  (void)n;
#endif
}

inline int max_thread_count() {
#ifdef _OPENMP
  return omp_get_max_threads();
#else
  return 1;
#endif
}

// The process's default thread count for pixood's calls (0 = OpenMP's own default); set only by
// pixood::set_default_threads.
inline std::atomic<int>& process_default_threads() {
  static std::atomic<int> n{0};
  return n;
}

// The calling thread's pool thread count set by a ThreadScope (0 = none in force).
inline int& scoped_pool_threads() {
  static thread_local int n = 0;
  return n;
}

// Runs the calls in its scope with `threads` threads (0 = the process default) in pixood's pool and in OpenMP, and
// restores the calling thread's previous settings afterwards: both are per-thread settings, so this touches no
// other thread.
class ThreadScope {
 public:
  explicit ThreadScope(int threads) : saved_pool_(scoped_pool_threads()) {
    const int n = threads > 0 ? threads : process_default_threads().load();
    if (n > 0) scoped_pool_threads() = n;
    if (n > 0 && n != max_thread_count()) {
      saved_omp_ = max_thread_count();
      set_thread_count(n);
    }
  }
  ~ThreadScope() {
    if (saved_omp_ > 0) set_thread_count(saved_omp_);
    scoped_pool_threads() = saved_pool_;
  }
  ThreadScope(const ThreadScope&) = delete;
  ThreadScope& operator=(const ThreadScope&) = delete;

 private:
  int saved_pool_ = 0, saved_omp_ = 0;
};

}  // namespace pixood
