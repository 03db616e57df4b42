// Blocks and threads of an emulated launch. Each thread is a fiber (Boost.Context) on a pooled stack with a guard
// page; a fiber that finishes its thread starts the next unstarted one in place, so a kernel without sync points
// costs one fiber per block. The scheduler runs one thread at a time until it reaches a sync point (barrier,
// warp collective, atomic) or exits, then picks the next runnable thread at random from a generator seeded with
// the emulation's seed, the launch and the block: threads interleave between sync points in a seed-set order.
#include "scheduler.h"

#include <boost/context/fiber.hpp>
#include <boost/context/protected_fixedsize_stack.hpp>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include "pixood_cuda_emu.h"

#if defined(__SANITIZE_ADDRESS__)
#include <sanitizer/common_interface_defs.h>
#define PIXOOD_EMU_ASAN 1
#else
#define PIXOOD_EMU_ASAN 0
#endif

namespace pixood::emu {

thread_local ThreadRegs* tls_regs __attribute__((tls_model("initial-exec"))) = nullptr;

namespace {

namespace bc = boost::context;

constexpr size_t kStackBytes = PIXOOD_EMU_ASAN ? (size_t{1} << 20) : (size_t{256} << 10);
constexpr size_t kRedZone = PIXOOD_EMU_ASAN ? 0 : 64;  // bytes after shared memory, checked after each block
constexpr unsigned char kRedByte = 0xA5;

struct Cancelled {};  // unwinds the fibers of a failed block

struct NoDeallocate {  // the runners' stacks belong to the pool
  bc::stack_context allocate() { return {}; }
  void deallocate(bc::stack_context&) noexcept {}
};

enum class State : uint8_t { Fresh, Ready, Barrier, Warp, Done };

struct Lane;

struct Runner {
  bc::fiber fiber;      // resumes this runner while it is suspended
  bc::fiber scheduler;  // resumes the scheduler while this runner runs
  bc::stack_context stack{};
  Lane* lane = nullptr;  // the thread it runs; null once finished
  void* fake_stack = nullptr;
  const void* sched_bottom = nullptr;
  size_t sched_size = 0;
};

struct Lane {
  ThreadRegs regs;
  int id = 0;
  State state = State::Fresh;
  Runner* runner = nullptr;
  std::source_location where;
};

struct PendingOp {
  Collective kind{};
  unsigned mask = 0, arrived = 0;
  std::source_location where;
  std::array<unsigned char, 64> key{};
  size_t key_bytes = 0;
  std::array<void*, 32> payload{};
};

uint64_t mix(uint64_t x) {  // splitmix64
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

bool same_site(const std::source_location& a, const std::source_location& b) {
  return a.line() == b.line() && a.column() == b.column() &&
         (a.file_name() == b.file_name() || std::string_view(a.file_name()) == b.file_name());
}

std::string site(const std::source_location& w) {
  std::string f = w.file_name();
  const size_t slash = f.rfind('/');
  if (slash != std::string::npos) f = f.substr(slash + 1);
  return f + ":" + std::to_string(w.line());
}

std::string dims(const uint3& v) {
  return "(" + std::to_string(v.x) + "," + std::to_string(v.y) + "," + std::to_string(v.z) + ")";
}

class StackPool {
 public:
  bc::stack_context get() {
    if (free_.empty()) return alloc_.allocate();
    bc::stack_context s = free_.back();
    free_.pop_back();
    return s;
  }
  void put(bc::stack_context s) { free_.push_back(s); }
  ~StackPool() {
    for (bc::stack_context& s : free_) alloc_.deallocate(s);
  }

 private:
  bc::protected_fixedsize_stack alloc_{kStackBytes};
  std::vector<bc::stack_context> free_;
};

class Block;
thread_local Block* tls_block = nullptr;
thread_local Lane* tls_lane = nullptr;

class Block {
 public:
  Block(const GridLaunch& launch, StackPool& pool) : launch_(launch), pool_(pool) {
    const dim3& b = launch.block;
    n_ = static_cast<int>(b.x * b.y * b.z);
    lanes_.resize(static_cast<size_t>(n_));
    warps_.resize(static_cast<size_t>((n_ + 31) / 32));
    exited_.resize(warps_.size());
  }
  ~Block() {
    for (auto& r : spare_) pool_.put(r->stack);
  }
  Block(const Block&) = delete;
  Block& operator=(const Block&) = delete;

  std::string run(uint3 block_idx, uint64_t seed) {
    rng_ = mix(seed) | 1;
    failure_.clear();
    cancelling_ = false;
    done_ = barrier_waiting_ = 0;
    candidates_.clear();
    for (auto& w : warps_) w.clear();
    for (unsigned& e : exited_) e = 0;
    const dim3& b = launch_.block;
    for (int i = 0; i < n_; ++i) {
      Lane& l = lanes_[static_cast<size_t>(i)];
      l.id = i;
      l.state = State::Fresh;
      l.runner = nullptr;
      l.regs.thread_idx = {static_cast<unsigned>(i) % b.x, (static_cast<unsigned>(i) / b.x) % b.y,
                           static_cast<unsigned>(i) / (b.x * b.y)};
      l.regs.block_idx = block_idx;
      l.regs.block_dim = b;
      l.regs.grid_dim = launch_.grid;
      candidates_.push_back(i);
    }
    block_idx_ = block_idx;
    allocate_shared(seed);
    Block* outer = tls_block;
    tls_block = this;
    schedule();
    if (!failure_.empty()) cancel_all();
    tls_block = outer;
    check_red_zone();
    release_shared();
    return failure_;
  }

  [[noreturn]] void fail(const std::string& what) {
    if (failure_.empty()) {
      failure_ = std::string("kernel ") + launch_.name + ", block " + dims(block_idx_);
      if (tls_lane) failure_ += ", thread " + dims(tls_lane->regs.thread_idx);
      failure_ += ": " + what;
    }
    throw Cancelled{};
  }

  void barrier(const std::source_location& w) {
    Lane& l = *tls_lane;
    if (barrier_waiting_ == 0) {
      barrier_site_ = w;
    } else if (!same_site(barrier_site_, w)) {
      fail("divergent __syncthreads: this thread waits at " + site(w) + ", others at " + site(barrier_site_));
    }
    l.state = State::Barrier;
    l.where = w;
    ++barrier_waiting_;
    if (barrier_waiting_ + done_ == n_) {
      if (done_ > 0) fail(exited_message(w));
      for (Lane& o : lanes_)
        if (o.state == State::Barrier) ready(o);
      barrier_waiting_ = 0;
    }
    suspend(l);
  }

  void collective(Collective kind, unsigned mask, void* payload, const void* key, size_t key_bytes,
                  CompleteFn complete, void* context, const std::source_location& w) {
    Lane& l = *tls_lane;
    const int warp = l.id / 32;
    const unsigned bit = 1u << (l.id % 32);
    const int warp_size = std::min(32, n_ - warp * 32);
    const unsigned existing = warp_size == 32 ? 0xffffffffu : ((1u << warp_size) - 1);
    auto what = [&] { return std::string(collective_name(kind)) + " at " + site(w); };  // only for a failure
    if (!(mask & bit)) fail(what() + ": the mask " + hex(mask) + " does not name the calling lane " + std::to_string(l.id % 32));
    if (mask & ~existing) fail(what() + ": the mask " + hex(mask) + " names lanes this warp does not have (" +
                               std::to_string(warp_size) + " lanes)");
    if (mask & exited_[static_cast<size_t>(warp)])
      fail(what() + ": the mask " + hex(mask) + " names lanes that have exited (" + hex(mask & exited_[static_cast<size_t>(warp)]) + ")");
    if (key_bytes > sizeof(PendingOp::key)) fail(what() + ": arguments too large for the emulation");
    std::vector<PendingOp>& ops = warps_[static_cast<size_t>(warp)];
    PendingOp* op = nullptr;
    for (PendingOp& o : ops) {
      if (o.mask == mask) {
        op = &o;
      } else if (o.mask & mask) {
        fail(what() + " with mask " + hex(mask) + " while lanes " + hex(o.arrived) + " wait in " + collective_name(o.kind) +
             " at " + site(o.where) + " with mask " + hex(o.mask) + ": the lanes disagree on the mask");
      }
    }
    if (op) {
      if (op->kind != kind || !same_site(op->where, w))
        fail(what() + " while lanes " + hex(op->arrived) + " of its warp wait in " + collective_name(op->kind) + " at " +
             site(op->where) + ": the warp's lanes are in different collectives");
      if (op->key_bytes != key_bytes || (key_bytes && std::memcmp(op->key.data(), key, key_bytes) != 0))
        fail(what() + ": the warp's lanes pass different arguments (the call must be warp-uniform)");
    } else {
      ops.push_back({});
      op = &ops.back();
      op->kind = kind;
      op->mask = mask;
      op->where = w;
      op->key_bytes = key_bytes;
      if (key_bytes) std::memcpy(op->key.data(), key, key_bytes);
    }
    op->arrived |= bit;
    op->payload[static_cast<size_t>(l.id % 32)] = payload;
    l.state = State::Warp;
    l.where = w;
    if (op->arrived == mask) {
      if (complete) complete(op->payload.data(), mask, context);
      for (int k = 0; k < 32; ++k)
        if (mask & (1u << k)) ready(lanes_[static_cast<size_t>(warp * 32 + k)]);
      ops.erase(ops.begin() + (op - ops.data()));
    }
    suspend(l);
  }

  void yield_point() {
    Lane& l = *tls_lane;
    ready(l);
    suspend(l);
  }

  void* dynamic_shared(size_t align, const std::source_location& w) {
    if (align > 256) fail("dynamic shared memory aligned to " + std::to_string(align) + " bytes at " + site(w));
    return smem_;
  }

  void* static_shared(const void* key, size_t bytes, size_t align) {
    auto it = static_.find(key);
    if (it == static_.end()) {
      if (align > 256) fail("static shared memory aligned to more than 256 bytes");
      it = static_.emplace(key, Buffer(bytes, rng_)).first;
    }
    if (it->second.bytes != bytes) fail("a static shared array changed size within a block");
    return it->second.data;
  }

  void check_span(const void* p, size_t bytes, const char* what, const std::source_location& w) {
    const auto* c = static_cast<const unsigned char*>(p);
    const auto* s = static_cast<const unsigned char*>(smem_);
    if (s && c >= s && c < s + launch_.shared_bytes + kRedZone + 1) {
      if (c + bytes > s + launch_.shared_bytes)
        fail(std::string(what) + " at " + site(w) + " reads or writes bytes " + std::to_string(c - s) + " to " +
             std::to_string(c - s + static_cast<std::ptrdiff_t>(bytes)) + " of a block's " +
             std::to_string(launch_.shared_bytes) + " bytes of dynamic shared memory");
      return;
    }
    for (const auto& [k, b] : static_) {
      const auto* d = static_cast<const unsigned char*>(b.data);
      if (c >= d && c <= d + b.bytes) {
        if (c + bytes > d + b.bytes) fail(std::string(what) + " at " + site(w) + " overruns a static shared array");
        return;
      }
    }
    if (device_span(p, bytes) < 0) fail(std::string(what) + " at " + site(w) + " runs past the end of a device allocation");
  }

  int lane_id() const { return tls_lane->id % 32; }

 private:
  struct Buffer {
    void* data = nullptr;
    size_t bytes = 0;
    Buffer(size_t n, uint64_t seed) : bytes(n) {
      data = ::operator new(n + kRedZone, std::align_val_t{256});
      auto* p = static_cast<unsigned char*>(data);
      uint64_t s = seed;
      for (size_t i = 0; i < n; i += 8) {  // shared memory starts with garbage, as on the device
        s = mix(s);
        std::memcpy(p + i, &s, std::min<size_t>(8, n - i));
      }
      std::memset(p + n, kRedByte, kRedZone);
    }
    Buffer(Buffer&& o) noexcept : data(std::exchange(o.data, nullptr)), bytes(o.bytes) {}
    Buffer(const Buffer&) = delete;
    ~Buffer() {
      if (data) ::operator delete(data, std::align_val_t{256});
    }
  };

  static std::string hex(unsigned v) {
    char b[16];
    std::snprintf(b, sizeof b, "0x%08x", v);
    return b;
  }

  std::string exited_message(const std::source_location& w) const {
    std::string exited;
    int shown = 0;
    for (const Lane& o : lanes_) {
      if (o.state != State::Done) continue;
      if (shown++ < 4) exited += (exited.empty() ? "" : ", ") + dims(o.regs.thread_idx);
    }
    if (shown > 4) exited += ", ... (" + std::to_string(shown) + " in all)";
    return "__syncthreads at " + site(w) + " is not reached by every thread of the block: thread(s) " + exited +
           " exited before it";
  }

  void ready(Lane& l) {
    l.state = State::Ready;
    candidates_.push_back(l.id);
  }

  size_t pick() {
    rng_ ^= rng_ >> 12;
    rng_ ^= rng_ << 25;
    rng_ ^= rng_ >> 27;
    return static_cast<size_t>((rng_ * 0x2545F4914F6CDD1Dull) >> 33) % candidates_.size();
  }

  int take(size_t i) {
    const int id = candidates_[i];
    candidates_[i] = candidates_.back();
    candidates_.pop_back();
    return id;
  }

  void allocate_shared(uint64_t seed) {
    shared_.reset(new Buffer(launch_.shared_bytes, mix(seed ^ 0x5eed)));
    smem_ = shared_->data;
  }
  void release_shared() {
    shared_.reset();
    smem_ = nullptr;
    static_.clear();
  }
  void check_red_zone() {
    if (!kRedZone) return;
    const auto* p = static_cast<const unsigned char*>(smem_) + launch_.shared_bytes;
    for (size_t i = 0; i < kRedZone; ++i) {
      if (p[i] != kRedByte) {
        if (failure_.empty())
          failure_ = std::string("kernel ") + launch_.name + ", block " + dims(block_idx_) +
                     ": a thread wrote past the end of the block's " + std::to_string(launch_.shared_bytes) +
                     " bytes of dynamic shared memory (byte +" + std::to_string(i) + ")";
        return;
      }
    }
  }

  // ---- fibers ----
  static bc::fiber runner_main(Block* self, Runner* r, bc::fiber&& sched) {
    r->scheduler = std::move(sched);
#if PIXOOD_EMU_ASAN
    __sanitizer_finish_switch_fiber(nullptr, &r->sched_bottom, &r->sched_size);
#endif
    try {
      for (Lane* lane = r->lane; lane != nullptr; lane = self->next_fresh(r)) {
        tls_lane = lane;
        tls_regs = &lane->regs;
        (*self->launch_.body)();
        self->exit_lane(*lane);
      }
    } catch (const Cancelled&) {
    } catch (const std::exception& e) {
      if (self->failure_.empty()) self->failure_ = std::string("kernel ") + self->launch_.name + " threw: " + e.what();
    }
    r->lane = nullptr;
#if PIXOOD_EMU_ASAN
    __sanitizer_start_switch_fiber(nullptr, r->sched_bottom, r->sched_size);
#endif
    return std::move(r->scheduler);
  }

  // The next unstarted thread for a runner whose thread finished, when the generator picks one.
  Lane* next_fresh(Runner* r) {
    if (!failure_.empty() || candidates_.empty()) return nullptr;
    const size_t i = pick();
    Lane& l = lanes_[static_cast<size_t>(candidates_[i])];
    if (l.state != State::Fresh) return nullptr;
    take(i);
    l.state = State::Ready;
    l.runner = r;
    r->lane = &l;
    return &l;
  }

  void exit_lane(Lane& l) {
    l.state = State::Done;
    ++done_;
    const int warp = l.id / 32;
    exited_[static_cast<size_t>(warp)] |= 1u << (l.id % 32);
    for (const PendingOp& o : warps_[static_cast<size_t>(warp)])
      if (o.mask & (1u << (l.id % 32)))
        fail("exited while lanes " + hex(o.arrived) + " of its warp wait for it in " + collective_name(o.kind) + " at " +
             site(o.where));
    if (barrier_waiting_ > 0 && barrier_waiting_ + done_ == n_) fail(exited_message(barrier_site_));
  }

  void suspend(Lane& l) {
    Runner* r = l.runner;
#if PIXOOD_EMU_ASAN
    __sanitizer_start_switch_fiber(&r->fake_stack, r->sched_bottom, r->sched_size);
#endif
    r->scheduler = std::move(r->scheduler).resume();
#if PIXOOD_EMU_ASAN
    __sanitizer_finish_switch_fiber(r->fake_stack, &r->sched_bottom, &r->sched_size);
#endif
    if (cancelling_) throw Cancelled{};
  }

  Runner* new_runner() {
    if (spare_.empty()) {
      auto r = std::make_unique<Runner>();
      r->stack = pool_.get();
      spare_.push_back(std::move(r));
    }
    Runner* r = spare_.back().release();
    spare_.pop_back();
    return r;
  }
  void recycle(Runner* r) { spare_.emplace_back(r); }

  void switch_to(Runner* r) {
    tls_lane = r->lane;
    tls_regs = &r->lane->regs;
    if (!r->fiber) {
      r->fiber = bc::fiber(std::allocator_arg, bc::preallocated(r->stack.sp, r->stack.size, r->stack), NoDeallocate{},
                           [this, r](bc::fiber&& s) { return runner_main(this, r, std::move(s)); });
    }
#if PIXOOD_EMU_ASAN
    void* fake = nullptr;
    __sanitizer_start_switch_fiber(&fake, static_cast<char*>(r->stack.sp) - r->stack.size, r->stack.size);
#endif
    r->fiber = std::move(r->fiber).resume();
#if PIXOOD_EMU_ASAN
    __sanitizer_finish_switch_fiber(fake, nullptr, nullptr);
#endif
    tls_lane = nullptr;
    tls_regs = nullptr;
  }

  void schedule() {
    while (failure_.empty()) {
      if (candidates_.empty()) {
        if (done_ < n_) describe_deadlock();
        return;
      }
      Lane& l = lanes_[static_cast<size_t>(take(pick()))];
      Runner* r = l.runner;
      if (l.state == State::Fresh) {
        r = new_runner();
        r->lane = &l;
        l.runner = r;
      }
      l.state = State::Ready;
      switch_to(r);
      if (r->lane == nullptr) recycle(r);
    }
  }

  void cancel_all() {
    cancelling_ = true;
    for (Lane& l : lanes_) {
      Runner* r = l.runner;
      if (l.state == State::Done || l.state == State::Fresh || r == nullptr || r->lane != &l) continue;
      switch_to(r);  // its suspend() throws Cancelled: the runner unwinds and finishes
      recycle(r);
    }
  }

  void describe_deadlock() {
    std::map<std::string, std::vector<int>> groups;
    for (const Lane& l : lanes_) {
      if (l.state == State::Barrier) groups["__syncthreads at " + site(l.where)].push_back(l.id);
      if (l.state == State::Warp) {
        for (const PendingOp& o : warps_[static_cast<size_t>(l.id / 32)])
          if (o.arrived & (1u << (l.id % 32)))
            groups[std::string(collective_name(o.kind)) + " at " + site(o.where) + " (mask " + hex(o.mask) +
                   ", missing lanes " + hex(o.mask & ~o.arrived) + ")"].push_back(l.id);
      }
    }
    std::string s = "no thread can proceed:";
    for (const auto& [where, ids] : groups)
      s += " " + std::to_string(ids.size()) + " thread(s) from " + std::to_string(ids.front()) + " wait in " + where + ";";
    if (done_) s += " " + std::to_string(done_) + " thread(s) exited";
    failure_ = std::string("kernel ") + launch_.name + ", block " + dims(block_idx_) + ": " + s;
  }

  const GridLaunch& launch_;
  StackPool& pool_;
  int n_ = 0, done_ = 0, barrier_waiting_ = 0;
  std::vector<Lane> lanes_;
  std::vector<int> candidates_;
  std::vector<std::vector<PendingOp>> warps_;
  std::vector<unsigned> exited_;
  std::source_location barrier_site_;
  uint64_t rng_ = 1;
  uint3 block_idx_{};
  std::string failure_;
  bool cancelling_ = false;
  std::unique_ptr<Buffer> shared_;
  void* smem_ = nullptr;
  std::map<const void*, Buffer> static_;
  std::vector<std::unique_ptr<Runner>> spare_;
};

Block& current(const char* what) {
  if (tls_block == nullptr || tls_lane == nullptr) {
    std::fprintf(stderr, "cuda-emu: %s called outside a kernel\n", what);
    std::abort();
  }
  return *tls_block;
}

}  // namespace

void syncthreads(std::source_location where) { current("__syncthreads").barrier(where); }

void warp_collective(Collective kind, unsigned mask, void* payload, const void* key, size_t key_bytes,
                     CompleteFn complete, void* context, std::source_location where) {
  current(collective_name(kind)).collective(kind, mask, payload, key, key_bytes, complete, context, where);
}

void yield(std::source_location) { current("an atomic").yield_point(); }

void fault(std::string_view message) { current("a fault").fail(std::string(message)); }

void* dynamic_shared(size_t align, std::source_location where) {
  return current("extern __shared__").dynamic_shared(align, where);
}

void* static_shared(const void* key, size_t bytes, size_t align) {
  return current("__shared__").static_shared(key, bytes, align);
}

void check_span(const void* p, size_t bytes, const char* what, std::source_location where) {
  current(what).check_span(p, bytes, what, where);
}

int lane_id() { return current("lane_id").lane_id(); }

std::string run_grid(const GridLaunch& launch) {
  thread_local StackPool pool;
  const uint64_t blocks = uint64_t{launch.grid.x} * launch.grid.y * launch.grid.z;
  std::vector<uint64_t> order(blocks);
  for (uint64_t i = 0; i < blocks; ++i) order[i] = i;
  uint64_t s = mix(launch.seed);
  for (uint64_t i = blocks; i > 1; --i) {  // Fisher–Yates: blocks in a seeded order
    s = mix(s);
    std::swap(order[i - 1], order[s % i]);
  }
  Block block(launch, pool);
  for (uint64_t b : order) {
    const uint3 idx{static_cast<unsigned>(b % launch.grid.x), static_cast<unsigned>(b / launch.grid.x % launch.grid.y),
                    static_cast<unsigned>(b / (uint64_t{launch.grid.x} * launch.grid.y))};
    std::string failure = block.run(idx, mix(launch.seed ^ (b * 0x9e3779b97f4a7c15ull)));
    if (!failure.empty()) return failure;
  }
  return "";
}

}  // namespace pixood::emu
