// pixood's thread pool (core/thread_pool.h): every chunk runs once, chunks are handed out dynamically (a chunk that
// waits for the others to finish does not deadlock a region), the caller never waits for a helper that holds no
// chunk, nested regions run inline, several host threads share the pool, exceptions reach the caller, and the
// thread count follows ThreadScope per calling thread; the opt-in profile counts regions and chunks per site; a
// session's maps are bit-identical for every thread count (the pool's blocks depend on the sizes alone). Run under TSan by `./run tsan-pool` (the pool's tests alone).
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <numeric>
#include <set>
#include <stdexcept>
#include <thread>
#include <vector>

#include "core/thread_pool.h"
#include "core/threads.h"
#ifndef PIXOOD_POOL_ONLY
#include "model/random_model.h"
#include "pixood/model.h"
#include "support/test_support.h"
#endif

namespace pixood {
namespace {

using namespace std::chrono_literals;

TEST(ThreadPool, EveryChunkRunsOnceForEveryThreadCount) {
  for (const int threads : {1, 2, 3, 8}) {
    for (const int64_t chunks : {1, 2, 7, 64, 1000}) {
      std::vector<std::atomic<int>> runs(static_cast<size_t>(chunks));
      parallel_for(chunks, [&](int64_t c) { runs[static_cast<size_t>(c)].fetch_add(1); }, threads);
      for (int64_t c = 0; c < chunks; ++c)
        EXPECT_EQ(runs[static_cast<size_t>(c)].load(), 1) << threads << " threads, chunk " << c << " of " << chunks;
    }
  }
  int calls = 0;
  parallel_for(0, [&](int64_t) { ++calls; }, 2);
  EXPECT_EQ(calls, 0);
}

TEST(ThreadPool, BlocksCoverTheRangeWhateverTheThreadCount) {
  for (const int threads : {1, 2, 5}) {
    std::vector<int> seen(1001, 0);
    std::mutex mu;
    std::vector<std::pair<int64_t, int64_t>> blocks;
    parallel_blocks(1001, 64, [&](int64_t lo, int64_t hi) {
      for (int64_t i = lo; i < hi; ++i) ++seen[static_cast<size_t>(i)];
      const std::lock_guard lock(mu);
      blocks.emplace_back(lo, hi);
    }, threads);
    EXPECT_EQ(std::count(seen.begin(), seen.end(), 1), 1001);
    std::sort(blocks.begin(), blocks.end());
    ASSERT_EQ(blocks.size(), 16u);
    for (size_t b = 0; b < blocks.size(); ++b) {
      EXPECT_EQ(blocks[b].first, static_cast<int64_t>(b) * 64);
      EXPECT_EQ(blocks[b].second, std::min<int64_t>(1001, static_cast<int64_t>(b + 1) * 64));
    }
  }
  EXPECT_EQ(block_size_for(100, 16), 16);
  EXPECT_EQ(block_size_for(6400, 16), 100);
  EXPECT_EQ(block_size_for(5, 0), 1);
}

// Chunk 0 waits until every other chunk is done: only a dynamic hand-out, in which the other thread takes all the
// rest, finishes (a static split would give chunk 0's thread half of them). Bounded, so a failure is not a hang.
TEST(ThreadPool, ChunksAreHandedOutDynamically) {
  const int64_t chunks = 40;
  std::atomic<int> others{0};
  std::atomic<bool> waited_out{false};
  parallel_for(chunks, [&](int64_t c) {
    if (c != 0) {
      others.fetch_add(1);
      return;
    }
    const auto until = std::chrono::steady_clock::now() + 20s;
    while (others.load() < chunks - 1) {
      if (std::chrono::steady_clock::now() > until) {
        waited_out = true;
        return;
      }
      std::this_thread::sleep_for(1ms);
    }
  }, 2);
  EXPECT_FALSE(waited_out.load()) << "the other chunks were not taken by the other thread";
  EXPECT_EQ(others.load(), chunks - 1);
}

// A region whose helpers are all busy elsewhere (here: inside another thread's long region) is finished by its
// caller alone: it neither waits for them nor loses chunks.
TEST(ThreadPool, CallerRunsWhatNoHelperClaims) {
  std::atomic<bool> release{false}, started{false};
  std::thread busy([&] {
    parallel_for(2, [&](int64_t) {
      started = true;
      const auto until = std::chrono::steady_clock::now() + 20s;
      while (!release.load() && std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(1ms);
    }, 2);
  });
  while (!started.load()) std::this_thread::sleep_for(1ms);
  std::atomic<int64_t> sum{0};
  parallel_for(100, [&](int64_t c) { sum.fetch_add(c); }, 2);
  EXPECT_EQ(sum.load(), 99 * 100 / 2);
  release = true;
  busy.join();
}

TEST(ThreadPool, NestedRegionsRunInline) {
  std::atomic<int64_t> total{0};
  std::atomic<int> outer_in_task{0};
  parallel_for(8, [&](int64_t c) {
    if (in_pool_task()) outer_in_task.fetch_add(1);
    const std::thread::id me = std::this_thread::get_id();
    std::atomic<bool> other_thread{false};
    parallel_for(16, [&](int64_t i) {
      if (std::this_thread::get_id() != me) other_thread = true;
      total.fetch_add(c * 16 + i);
    }, 4);
    EXPECT_FALSE(other_thread.load());
  }, 3);
  EXPECT_EQ(outer_in_task.load(), 8);
  EXPECT_EQ(total.load(), 127 * 128 / 2);
  EXPECT_FALSE(in_pool_task());
}

TEST(ThreadPool, UsesAtMostItsThreadCount) {
  for (const int threads : {1, 2, 3}) {
    std::mutex mu;
    std::set<std::thread::id> ids;
    parallel_for(200, [&](int64_t) {
      std::this_thread::sleep_for(100us);
      const std::lock_guard lock(mu);
      ids.insert(std::this_thread::get_id());
    }, threads);
    EXPECT_LE(static_cast<int>(ids.size()), threads);
    EXPECT_TRUE(ids.count(std::this_thread::get_id())) << "the caller runs chunks too";
  }
}

TEST(ThreadPool, SeveralHostThreadsAtOnce) {
  std::vector<std::thread> hosts;
  std::vector<int64_t> sums(6, 0);
  for (int t = 0; t < 6; ++t) {
    hosts.emplace_back([&, t] {
      for (int rep = 0; rep < 50; ++rep) {
        std::vector<int64_t> partial(64, 0);
        parallel_for(64, [&](int64_t c) { partial[static_cast<size_t>(c)] = c * (t + 1); }, 2 + t % 3);
        sums[static_cast<size_t>(t)] += std::accumulate(partial.begin(), partial.end(), int64_t{0});
      }
    });
  }
  for (auto& h : hosts) h.join();
  for (int t = 0; t < 6; ++t) EXPECT_EQ(sums[static_cast<size_t>(t)], 50 * 63 * 64 / 2 * (t + 1)) << t;
}

TEST(ThreadPool, ExceptionReachesTheCallerAfterTheChunksInProgress) {
  std::atomic<int> finished{0};
  try {
    parallel_for(64, [&](int64_t c) {
      if (c == 5) throw std::runtime_error("chunk 5 failed");
      std::this_thread::sleep_for(50us);
      finished.fetch_add(1);
    }, 2);
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "chunk 5 failed");
  }
  const int after = finished.load();
  std::this_thread::sleep_for(5ms);
  EXPECT_EQ(finished.load(), after) << "a chunk still ran after the region returned";
  std::atomic<int> again{0};
  parallel_for(10, [&](int64_t) { again.fetch_add(1); }, 2);
  EXPECT_EQ(again.load(), 10);
}

TEST(ThreadPool, ThreadCountFollowsThreadScopePerThread) {
  const int before = pool_thread_count();
  {
    const ThreadScope scope(3);
    EXPECT_EQ(pool_thread_count(), 3);
    std::thread other([&] { EXPECT_EQ(pool_thread_count(), before); });
    other.join();
    {
      const ThreadScope inner(1);
      EXPECT_EQ(pool_thread_count(), 1);
    }
    EXPECT_EQ(pool_thread_count(), 3);
  }
  EXPECT_EQ(pool_thread_count(), before);
}

// The profile counts each region of a call site once, every chunk once (caller's plus helpers'), the caller's time
// inside it, and nothing while it is off. (Figures are added per site over the process: compared before and after.)
TEST(ThreadPool, ProfileCountsRegionsAndChunksPerSite) {
  const auto body = [](int64_t) {
    const auto until = std::chrono::steady_clock::now() + 200us;
    while (std::chrono::steady_clock::now() < until) {
    }
  };
  const auto run = [&](int threads) { parallel_for(37, body, threads); };
  const auto of_site = [](const std::vector<PoolSiteProfile>& all, const void* site) {
    for (const PoolSiteProfile& p : all)
      if (p.site == site) return p;
    return PoolSiteProfile{};
  };
  set_pool_profiling(true);
  run(2);  // finds the site: the one whose chunks grew by 37
  set_pool_profiling(false);
  const std::vector<PoolSiteProfile> before = pool_profile();
  const void* site = nullptr;
  for (const PoolSiteProfile& p : before)
    if (p.chunks % 37 == 0 && p.regions > 0 && p.chunks / 37 == p.regions) site = p.site;
  ASSERT_NE(site, nullptr);
  const PoolSiteProfile a = of_site(before, site);
  set_pool_profiling(true);
  run(2);
  run(2);
  run(1);
  set_pool_profiling(false);
  run(2);
  const PoolSiteProfile b = of_site(pool_profile(), site);
  EXPECT_EQ(b.regions - a.regions, 3);
  EXPECT_EQ(b.inline_regions - a.inline_regions, 1);
  EXPECT_EQ(b.chunks - a.chunks, 3 * 37);
  EXPECT_LE(b.helper_chunks - a.helper_chunks, 2 * 37);
  EXPECT_LE(b.helper_joins - a.helper_joins, 2);
  // What the helpers did not run, the caller did, inside the regions' wall time.
  EXPECT_GE(b.wall_ns - a.wall_ns, 3 * 37 * 200000 - (b.helper_ns - a.helper_ns));
  EXPECT_GT(b.caller_cpu_ns, a.caller_cpu_ns);
  EXPECT_GE(b.wall_ns - a.wall_ns, b.end_wait_ns - a.end_wait_ns);
}

#ifndef PIXOOD_POOL_ONLY
// The per-frame path on the pool: whole frames (backbone, decoder, prototypes, scoring, upsampling) at 1, 2 and 3
// threads, and again at 2, give the same maps bit for bit in every precision of the cpu backend: a chunk's
// arithmetic does not depend on the thread that runs it. Reference: the 1-thread run; tolerance: none.
TEST(ThreadPool, SessionMapsAreBitIdenticalForEveryThreadCount) {
  test::TempDir tmp;
  RandomModelSpec spec;
  spec.depth = 2;
  spec.classes = 3;
  spec.prototypes_per_class = 100;
  spec.np_grid = 200;
  spec.label = 224;  // 16 x 16 patches: several blocks in every region
  PixoodFile m = make_random_model(spec);
  m.sim_slope = 0.01;  // de-saturated (as tests/backend/cuda_backend_test.cpp): the maps vary between patches
  const std::string path = (tmp / "m.pixood").string();
  write_model(path, m);
  const Model model = Model::open(path);
  const Image img = test::random_image(300, 180, 7);
  for (const Precision precision : {Precision::FP32, Precision::BF16, Precision::INT8}) {
    std::vector<float> reference;
    for (const int threads : {1, 2, 3, 2}) {
      SessionOptions o;
      o.precision = precision;
      o.threads = threads;
      Session s = model.session(o);
      const Detection d = s.detect(img);
      if (reference.empty()) {
        reference = d.anomaly;
        const auto [lo, hi] = std::minmax_element(reference.begin(), reference.end());
        ASSERT_GT(*hi - *lo, 1e-3f) << name(precision) << ": a flat map would prove nothing";
        continue;
      }
      ASSERT_EQ(d.anomaly.size(), reference.size());
      size_t differ = 0;
      for (size_t i = 0; i < reference.size(); ++i) differ += d.anomaly[i] != reference[i];
      EXPECT_EQ(differ, 0u) << name(precision) << " at " << threads << " threads: " << differ << " of "
                            << reference.size() << " values differ from the 1-thread map";
    }
  }
}
#endif

#if defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define PIXOOD_TEST_TSAN 1
#endif
#endif
#if !defined(__SANITIZE_THREAD__) && !defined(PIXOOD_TEST_TSAN)
// A child forked while the pool has workers gets a pool of its own (the parent's workers do not exist there).
TEST(ThreadPool, WorksInAForkedChild) {
  parallel_for(8, [](int64_t) {}, 2);  // workers started
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    std::atomic<int> n{0};
    parallel_for(100, [&](int64_t) { n.fetch_add(1); }, 2);
    _exit(n.load() == 100 ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
}
#endif

}  // namespace
}  // namespace pixood
