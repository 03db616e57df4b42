// The device side of cuda-emu, the CPU execution of the CUDA backend: what nvcc gives the .cu files of
// src/backend/cuda (thread and block indices, barriers, warp shuffles and votes, atomics, the intrinsics they call,
// shared memory, the kernel launch), on the host. Force-included (-include) before every .cu file of the emulated
// build, which compiles the same .cu sources with the host compiler; the kernel bodies are unchanged.
//
// Each thread of a block is a fiber (scheduler.cpp); a barrier, a warp-collective call (shuffle, vote, WMMA) or an
// atomic suspends it, and a seeded scheduler picks which thread runs next, so threads interleave between sync
// points in an order set by the seed. A barrier or collective that cannot complete (a thread exited, lanes wait in
// different places, a mask names a lane that never arrives) is a reported launch failure, never a hang.
#pragma once
#include <cuda_bf16.h>
#include <cuda_fp16.h>
#include <cuda_runtime.h>

#include <atomic>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <functional>
#include <source_location>
#include <string_view>
#include <tuple>
#include <type_traits>
#include <vector>

#ifndef PIXOOD_CUDA_EMU
#define PIXOOD_CUDA_EMU 1
#endif
#define __launch_bounds__(...)
// Static __shared__ arrays would be per-thread locals under the host compiler: PIXOOD_SHARED_ARRAY instead.
#undef __shared__
#define __shared__ cuda_emu_static_shared_memory_needs_PIXOOD_SHARED_ARRAY

namespace pixood::emu {

// The built-in variables of the thread that runs now (set by the scheduler at every switch).
struct ThreadRegs {
  uint3 thread_idx{}, block_idx{};
  dim3 block_dim, grid_dim;
};
extern thread_local ThreadRegs* tls_regs __attribute__((tls_model("initial-exec")));

// Warp-collective kinds (error messages name them).
enum class Collective : int { ShflIdx, ShflUp, ShflDown, ShflXor, Ballot, Any, All, SyncWarp, WmmaLoad, WmmaStore, WmmaMma };
const char* collective_name(Collective c);

void syncthreads(std::source_location where);
// Every lane of `mask` (which must name the caller) arrives with the same kind, call site and `key` bytes; then
// `complete(payloads, mask)` runs once, with each lane's payload (payloads[lane], null for lanes outside the mask).
using CompleteFn = void (*)(void* const* payloads, unsigned mask, void* context);
void warp_collective(Collective kind, unsigned mask, void* payload, const void* key, size_t key_bytes,
                     CompleteFn complete, void* context, std::source_location where);
// A scheduling point (atomics): the scheduler may run other threads first.
void yield(std::source_location where);
// Reports a kernel fault (the launch fails with `message`); does not return.
[[noreturn]] void fault(std::string_view message);

// The block's dynamic shared memory (the launch's size), and a static shared array keyed by its declaration.
void* dynamic_shared(size_t align, std::source_location where);
void* static_shared(const void* key, size_t bytes, size_t align);
// Checks that [p, p + bytes) lies inside the block's shared memory or one device allocation, when p points into
// either (a WMMA tile's footprint); faults otherwise.
void check_span(const void* p, size_t bytes, const char* what, std::source_location where);
// The lane index (0–31) and warp of the running thread.
int lane_id();

uint64_t shuffle(Collective kind, unsigned mask, uint64_t bits, int arg, int width, std::source_location where);
unsigned vote(Collective kind, unsigned mask, int predicate, std::source_location where);

// The kernel launch: enqueues `body` (the kernel applied to its argument copies) on `stream`. `pointers` are the
// kernel's pointer-typed arguments: each non-null one must point into device (or pinned) memory.
void enqueue_kernel(const char* name, const void* function, dim3 grid, dim3 block, size_t shared_bytes,
                    cudaStream_t stream, std::function<void()> body, std::vector<const void*> pointers);

template <auto K>
const char* kernel_name() {
  return __PRETTY_FUNCTION__;  // "... [with auto K = pixood::cuda::{anonymous}::convert_kernel<float, __half>]"
}

template <class F>
struct KernelParams;
template <class... P>
struct KernelParams<void (*)(P...)> {
  using Tuple = std::tuple<std::decay_t<P>...>;
};

template <class Tuple>
std::vector<const void*> pointer_arguments(const Tuple& t) {
  std::vector<const void*> out;
  std::apply([&](const auto&... a) {
    ([&](const auto& v) {
      if constexpr (std::is_pointer_v<std::decay_t<decltype(v)>>) out.push_back(static_cast<const void*>(v));
    }(a), ...);
  }, t);
  return out;
}

template <auto K, class... A>
void launch(dim3 grid, dim3 block, size_t shared_bytes, cudaStream_t stream, A... args) {
  using Tuple = typename KernelParams<decltype(K)>::Tuple;
  Tuple params(args...);  // converted to the kernel's parameter types, as a launch does
  std::vector<const void*> pointers = pointer_arguments(params);
  enqueue_kernel(kernel_name<K>(), reinterpret_cast<const void*>(K), grid, block, shared_bytes, stream,
                 [params]() { std::apply(K, params); }, std::move(pointers));
}

template <class T>
uint64_t to_bits(T v) {
  static_assert(sizeof(T) <= 8 && std::is_trivially_copyable_v<T>, "cuda-emu shuffles values of up to 8 bytes");
  uint64_t b = 0;
  std::memcpy(&b, &v, sizeof(T));
  return b;
}
template <class T>
T from_bits(uint64_t b) {
  T v;
  std::memcpy(&v, &b, sizeof(T));
  return v;
}

}  // namespace pixood::emu

#define threadIdx (::pixood::emu::tls_regs->thread_idx)
#define blockIdx (::pixood::emu::tls_regs->block_idx)
#define blockDim (::pixood::emu::tls_regs->block_dim)
#define gridDim (::pixood::emu::tls_regs->grid_dim)
inline constexpr int warpSize = 32;

// Dynamic (extern) and static shared memory of a kernel: kernel_util.cuh's macros resolve to these here.
#define PIXOOD_EMU_EXTERN_SHARED(align, T, name) \
  T* name = static_cast<T*>(::pixood::emu::dynamic_shared(align, std::source_location::current()))
#define PIXOOD_EMU_SHARED_ARRAY(T, name, count)                                                            \
  static const char pixood_emu_key_##name = 0;                                                            \
  T* name = static_cast<T*>(::pixood::emu::static_shared(&pixood_emu_key_##name, sizeof(T) * (count), alignof(T)))

inline void __syncthreads(std::source_location w = std::source_location::current()) { ::pixood::emu::syncthreads(w); }
inline void __syncwarp(unsigned mask = 0xffffffffu, std::source_location w = std::source_location::current()) {
  ::pixood::emu::warp_collective(::pixood::emu::Collective::SyncWarp, mask, nullptr, nullptr, 0, nullptr, nullptr, w);
}

template <class T>
T __shfl_sync(unsigned mask, T v, int src, int width = 32, std::source_location w = std::source_location::current()) {
  using namespace ::pixood::emu;
  return from_bits<T>(shuffle(Collective::ShflIdx, mask, to_bits(v), src, width, w));
}
template <class T>
T __shfl_up_sync(unsigned mask, T v, unsigned delta, int width = 32,
                 std::source_location w = std::source_location::current()) {
  using namespace ::pixood::emu;
  return from_bits<T>(shuffle(Collective::ShflUp, mask, to_bits(v), static_cast<int>(delta), width, w));
}
template <class T>
T __shfl_down_sync(unsigned mask, T v, unsigned delta, int width = 32,
                   std::source_location w = std::source_location::current()) {
  using namespace ::pixood::emu;
  return from_bits<T>(shuffle(Collective::ShflDown, mask, to_bits(v), static_cast<int>(delta), width, w));
}
template <class T>
T __shfl_xor_sync(unsigned mask, T v, int lane_mask, int width = 32,
                  std::source_location w = std::source_location::current()) {
  using namespace ::pixood::emu;
  return from_bits<T>(shuffle(Collective::ShflXor, mask, to_bits(v), lane_mask, width, w));
}
inline unsigned __ballot_sync(unsigned mask, int p, std::source_location w = std::source_location::current()) {
  return ::pixood::emu::vote(::pixood::emu::Collective::Ballot, mask, p, w);
}
inline int __any_sync(unsigned mask, int p, std::source_location w = std::source_location::current()) {
  return static_cast<int>(::pixood::emu::vote(::pixood::emu::Collective::Any, mask, p, w));
}
inline int __all_sync(unsigned mask, int p, std::source_location w = std::source_location::current()) {
  return static_cast<int>(::pixood::emu::vote(::pixood::emu::Collective::All, mask, p, w));
}

// Atomics: a scheduling point, then the operation (atomic also against other host threads).
template <class T>
T atomicAdd(T* p, T v, std::source_location w = std::source_location::current()) {
  ::pixood::emu::yield(w);
  return std::atomic_ref<T>(*p).fetch_add(v);
}
template <class T>
T atomicExch(T* p, T v, std::source_location w = std::source_location::current()) {
  ::pixood::emu::yield(w);
  return std::atomic_ref<T>(*p).exchange(v);
}
template <class T>
T atomicCAS(T* p, T expected, T desired, std::source_location w = std::source_location::current()) {
  ::pixood::emu::yield(w);
  std::atomic_ref<T>(*p).compare_exchange_strong(expected, desired);
  return expected;  // the old value either way
}
template <class T>
T atomicMax(T* p, T v, std::source_location w = std::source_location::current()) {
  static_assert(std::is_integral_v<T>, "atomicMax on integers");
  ::pixood::emu::yield(w);
  std::atomic_ref<T> a(*p);
  T old = a.load();
  while (old < v && !a.compare_exchange_weak(old, v)) {
  }
  return old;
}
template <class T>
T atomicMin(T* p, T v, std::source_location w = std::source_location::current()) {
  static_assert(std::is_integral_v<T>, "atomicMin on integers");
  ::pixood::emu::yield(w);
  std::atomic_ref<T> a(*p);
  T old = a.load();
  while (old > v && !a.compare_exchange_weak(old, v)) {
  }
  return old;
}

// The intrinsics the kernels call, correctly rounded as on the device (no FMA contraction: -ffp-contract=off).
inline float __fmul_rn(float a, float b) { return a * b; }
inline float __fadd_rn(float a, float b) { return a + b; }
inline float __fsub_rn(float a, float b) { return a - b; }
inline float __fdiv_rn(float a, float b) { return a / b; }
inline float __fsqrt_rn(float a) { return std::sqrt(a); }
inline float __frcp_rn(float a) { return 1.0f / a; }
inline double __dmul_rn(double a, double b) { return a * b; }
inline double __dadd_rn(double a, double b) { return a + b; }
inline float __fmaf_rn(float a, float b, float c) { return std::fma(a, b, c); }
using std::isfinite;  // device code calls them unqualified
using std::isinf;
using std::isnan;
inline int min(int a, int b) { return a < b ? a : b; }
inline int max(int a, int b) { return a > b ? a : b; }
inline unsigned min(unsigned a, unsigned b) { return a < b ? a : b; }
inline unsigned max(unsigned a, unsigned b) { return a > b ? a : b; }
inline long long min(long long a, long long b) { return a < b ? a : b; }
inline long long max(long long a, long long b) { return a > b ? a : b; }
inline long min(long a, long b) { return a < b ? a : b; }
inline long max(long a, long b) { return a > b ? a : b; }

// cuda_runtime.h's C++ overload for kernel pointers (nvcc only).
template <class T>
cudaError_t cudaFuncSetAttribute(T* entry, enum cudaFuncAttribute attr, int value) {
  return ::cudaFuncSetAttribute(reinterpret_cast<const void*>(entry), attr, value);
}
