// pixood's own thread pool for the library's parallel regions (docs/threads.md). A region is a count of chunks;
// the calling thread and up to threads − 1 sleeping workers claim chunks one at a time from an atomic counter, so
// a helper that has not been given a core yet holds nothing up: the caller runs every chunk no helper has claimed
// and then waits only for chunks in progress. Workers sleep on a condition variable (no spinning). Each chunk is
// one call of the body with its index; what it computes must not depend on which thread runs it, so results are
// the same for any thread count. A region inside a chunk (or with one thread) runs inline. An exception from a
// chunk stops the hand-out of further chunks and is rethrown in the caller once the chunks in progress are done.
#pragma once
#include <cstdint>
#include <type_traits>
#include <utility>
#include <vector>

namespace pixood {

namespace detail {

struct ChunkBody {
  void* object;
  void (*call)(void* object, int64_t chunk);
};

void run_parallel(int64_t chunks, int threads, ChunkBody body);

}  // namespace detail

// The threads a parallel region started by this thread uses now: ThreadScope's count, else set_default_threads',
// else unset_thread_count().
int pool_thread_count();
// The count when neither is set: OpenMP's default for this thread (OMP_NUM_THREADS, else the cores); without OpenMP
// OMP_NUM_THREADS, else the cores.
int unset_thread_count();
// True inside a chunk (on any thread): a region started there runs inline.
bool in_pool_task();

// The pool's own profile (docs/threads.md, "Profiling a frame"): per call site of a region (keyed by its body's
// code address), what the regions cost the caller and what the helpers did. Off unless PIXOOD_POOL_PROFILE is set
// when the library loads (then printed to stderr at exit, for benchmarks/scripts/thread_profile.py) or
// set_pool_profiling(true).
struct PoolSiteProfile {
  const void* site = nullptr;  // the chunk thunk's address: symbolise with addr2line
  int64_t regions = 0, inline_regions = 0;  // regions; of them run inline (one thread)
  int64_t chunks = 0, helper_chunks = 0;  // chunks in all; of them run by helpers
  int64_t caller_cpu_ns = 0, wall_ns = 0;  // the caller's CPU time and wall time inside the regions
  int64_t end_wait_ns = 0;  // the caller's wait for helpers' chunks in progress once none was left to claim
  int64_t helper_ns = 0;  // wall time of the helpers' chunks
  int64_t helper_joins = 0, join_latency_ns = 0;  // helpers that got a chunk; time from the region's start to that
};
void set_pool_profiling(bool on);
std::vector<PoolSiteProfile> pool_profile();

// body(chunk) for chunk in [0, chunks), on up to `threads` threads (0: pool_thread_count()).
template <class Body>
void parallel_for(int64_t chunks, Body&& body, int threads = 0) {
  using B = std::remove_reference_t<Body>;
  if (chunks <= 0) return;
  detail::ChunkBody cb{const_cast<void*>(static_cast<const void*>(&body)), [](void* o, int64_t c) {
                         (*static_cast<B*>(o))(c);
                       }};
  detail::run_parallel(chunks, threads, cb);
}

// body(begin, end) over [0, n) in blocks of `block` items (the last one shorter): blocks are fixed by n and block
// alone, never by the thread count.
template <class Body>
void parallel_blocks(int64_t n, int64_t block, Body&& body, int threads = 0) {
  if (n <= 0) return;
  block = block < 1 ? 1 : block;
  const int64_t chunks = (n + block - 1) / block;
  parallel_for(
      chunks,
      [&](int64_t c) {
        const int64_t lo = c * block;
        body(lo, lo + block < n ? lo + block : n);
      },
      threads);
}

// A block size for parallel_blocks over n items that cost about the same: at least min_items, else n / 64 rounded up
// (small blocks hand out evenly, and a descheduled helper's share moves to the others); the thread count plays no
// part.
constexpr int64_t block_size_for(int64_t n, int64_t min_items) {
  const int64_t b = (n + 63) / 64;
  return b > min_items ? b : (min_items > 0 ? min_items : 1);
}

}  // namespace pixood
