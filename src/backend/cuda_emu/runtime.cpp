// cuda-emu's CUDA runtime, part one: errors, the emulated device, device and pinned memory, kernel launches, and
// the control state (seed, statistics, the kernels that ran). Streams, events, graphs and copies: streams.cpp.
// The functions are the CUDA runtime's own (extern "C", the signatures of cuda_runtime_api.h), so the backend's
// host code compiles unchanged against them.
#include <cuda_runtime.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <new>
#include <utility>

#include "pixood_cuda_emu.h"
#include "runtime_state.h"
#include "scheduler.h"

namespace pixood::emu {

namespace {

#if defined(__SANITIZE_ADDRESS__)
constexpr size_t kRedZone = 0;  // ASan's own red zones check every access
#else
constexpr size_t kRedZone = 64;  // bytes after each allocation, checked when it is freed
#endif
constexpr unsigned char kRedByte = 0xA5;
constexpr int kOptinSharedBytes = 232448;  // sm_90's opt-in shared memory per block (227 KiB)
constexpr int kDefaultSharedBytes = 49152;

struct Alloc {
  size_t bytes = 0;
  bool pinned = false;
};

struct State {
  std::recursive_mutex lock;
  cudaError_t sticky = cudaSuccess;
  std::string sticky_text;  // set once, with the fault
  std::map<uintptr_t, Alloc> allocs;
  std::map<const void*, int> max_dynamic_shared;  // cudaFuncAttributeMaxDynamicSharedMemorySize per kernel
  uint64_t seed = 1;
  uint64_t launches = 0;
  EmuStats stats;
  std::set<std::string> kernels;
  State() {
    if (const char* s = std::getenv("PIXOOD_CUDA_EMU_SEED"); s && *s) seed = std::strtoull(s, nullptr, 10);
  }
};

State& state() {
  static State* s = new State;  // never destroyed: plugin-static destructors may run after the last cudaFree
  return *s;
}

thread_local cudaError_t tls_last_error = cudaSuccess;

std::string kernel_short_name(const char* pretty) {
  std::string s = pretty;
  const size_t k = s.find("K = ");
  if (k != std::string::npos) s = s.substr(k + 4);
  if (!s.empty() && s.back() == ']') s.pop_back();
  return s;
}

cudaError_t allocate(void** p, size_t bytes, bool pinned) {
  if (p == nullptr) return set_error(cudaErrorInvalidValue);
  if (cudaError_t e = capture_violation(pinned ? "cudaMallocHost" : "cudaMalloc"); e != cudaSuccess) return e;
  const size_t n = bytes == 0 ? 1 : bytes;
  void* m = ::operator new(n + kRedZone, std::align_val_t{256}, std::nothrow);
  if (m == nullptr) return set_error(cudaErrorMemoryAllocation);
  // Fresh device memory holds garbage: 0xFF bytes read as NaN floats and -1 integers.
  std::memset(m, 0xFF, n);
  std::memset(static_cast<char*>(m) + n, kRedByte, kRedZone);
  State& s = state();
  s.allocs[reinterpret_cast<uintptr_t>(m)] = {n, pinned};
  if (!pinned) s.stats.bytes_allocated += n;
  *p = m;
  return cudaSuccess;
}

cudaError_t release(void* p, bool pinned) {
  if (p == nullptr) return cudaSuccess;
  if (cudaError_t e = capture_violation(pinned ? "cudaFreeHost" : "cudaFree"); e != cudaSuccess) return e;
  State& s = state();
  auto it = s.allocs.find(reinterpret_cast<uintptr_t>(p));
  if (it == s.allocs.end() || it->second.pinned != pinned) return set_error(cudaErrorInvalidValue);
  drain_all();  // cudaFree waits for the work that may still use the memory
  const size_t n = it->second.bytes;
  const auto* rz = static_cast<const unsigned char*>(p) + n;
  for (size_t i = 0; i < kRedZone; ++i) {
    if (rz[i] != kRedByte) {
      device_fault(cudaErrorIllegalAddress, "something wrote past the end of a " + std::to_string(n) +
                                                " byte " + (pinned ? "pinned" : "device") + " allocation (byte +" +
                                                std::to_string(i) + ")");
      break;
    }
  }
  if (!pinned) s.stats.bytes_allocated -= n;
  s.allocs.erase(it);
  ::operator delete(p, std::align_val_t{256});
  return cudaSuccess;
}

const char* error_string(cudaError_t e) {
  switch (e) {
    case cudaSuccess: return "no error";
    case cudaErrorInvalidValue: return "invalid argument";
    case cudaErrorMemoryAllocation: return "out of memory";
    case cudaErrorInvalidConfiguration: return "invalid configuration argument";
    case cudaErrorInvalidDevice: return "invalid device ordinal";
    case cudaErrorInvalidResourceHandle: return "invalid resource handle";
    case cudaErrorNotReady: return "device not ready";
    case cudaErrorIllegalAddress: return "an illegal memory access was encountered";
    case cudaErrorLaunchFailure: return "unspecified launch failure";
    case cudaErrorIllegalState: return "operation not permitted when stream is capturing or in an illegal state";
    case cudaErrorStreamCaptureUnsupported: return "operation not permitted when stream is capturing";
    case cudaErrorStreamCaptureInvalidated: return "operation failed due to a previous error during capture";
    case cudaErrorStreamCaptureWrongThread: return "attempt to terminate a thread-local capture sequence from another thread";
    case cudaErrorStreamCaptureImplicit: return "operation would make the legacy stream depend on a capturing blocking stream";
    case cudaErrorNotSupported: return "operation not supported";
    default: return "unknown error";
  }
}

const char* error_name(cudaError_t e) {
  switch (e) {
    case cudaSuccess: return "cudaSuccess";
    case cudaErrorInvalidValue: return "cudaErrorInvalidValue";
    case cudaErrorMemoryAllocation: return "cudaErrorMemoryAllocation";
    case cudaErrorInvalidConfiguration: return "cudaErrorInvalidConfiguration";
    case cudaErrorInvalidDevice: return "cudaErrorInvalidDevice";
    case cudaErrorInvalidResourceHandle: return "cudaErrorInvalidResourceHandle";
    case cudaErrorNotReady: return "cudaErrorNotReady";
    case cudaErrorIllegalAddress: return "cudaErrorIllegalAddress";
    case cudaErrorLaunchFailure: return "cudaErrorLaunchFailure";
    case cudaErrorIllegalState: return "cudaErrorIllegalState";
    case cudaErrorStreamCaptureUnsupported: return "cudaErrorStreamCaptureUnsupported";
    case cudaErrorStreamCaptureInvalidated: return "cudaErrorStreamCaptureInvalidated";
    case cudaErrorStreamCaptureWrongThread: return "cudaErrorStreamCaptureWrongThread";
    case cudaErrorStreamCaptureImplicit: return "cudaErrorStreamCaptureImplicit";
    case cudaErrorNotSupported: return "cudaErrorNotSupported";
    default: return "cudaErrorUnknown";
  }
}

}  // namespace

std::recursive_mutex& big_lock() { return state().lock; }

cudaError_t set_error(cudaError_t e) {
  if (e != cudaSuccess) tls_last_error = e;
  return e;
}

cudaError_t sticky_error() { return state().sticky; }

void device_fault(cudaError_t e, const std::string& message) {
  State& s = state();
  std::fprintf(stderr, "cuda-emu: device fault: %s\n", message.c_str());
  if (s.sticky != cudaSuccess) return;
  s.sticky_text = std::string(error_string(e)) + " [cuda-emu: " + message + "]";
  s.sticky = e;
}

void clear_device_fault() {
  state().sticky = cudaSuccess;
  state().sticky_text.clear();
  tls_last_error = cudaSuccess;
}

int span_kind(const void* p, size_t bytes, bool pinned_too) {
  State& s = state();
  const auto a = reinterpret_cast<uintptr_t>(p);
  auto it = s.allocs.upper_bound(a);
  if (it == s.allocs.begin()) return 0;
  --it;
  if (a > it->first + it->second.bytes || (it->second.pinned && !pinned_too)) return 0;
  return a + bytes <= it->first + it->second.bytes ? 1 : -1;
}

int device_span(const void* p, size_t bytes) {
  std::lock_guard<std::recursive_mutex> g(big_lock());
  return span_kind(p, bytes, true);
}

bool is_pinned(const void* p) {
  State& s = state();
  const auto a = reinterpret_cast<uintptr_t>(p);
  auto it = s.allocs.upper_bound(a);
  if (it == s.allocs.begin()) return false;
  --it;
  return it->second.pinned && a < it->first + it->second.bytes;
}

uint64_t seed() { return state().seed; }
void set_seed(uint64_t v) {
  std::lock_guard<std::recursive_mutex> g(big_lock());
  state().seed = v;
}
uint64_t next_launch_seed() {
  State& s = state();
  return s.seed * 0x9e3779b97f4a7c15ull + ++s.launches;
}
EmuStats& stats() { return state().stats; }

void note_kernel(const char* pretty) { state().kernels.insert(kernel_short_name(pretty)); }

std::vector<std::string> launched_kernels() {
  std::lock_guard<std::recursive_mutex> g(big_lock());
  const std::set<std::string>& k = state().kernels;
  return {k.begin(), k.end()};
}

double now_ms() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void enqueue_kernel(const char* name, const void* function, dim3 grid, dim3 block, size_t shared_bytes,
                    cudaStream_t stream, std::function<void()> body, std::vector<const void*> pointers) {
  std::lock_guard<std::recursive_mutex> g(big_lock());
  State& s = state();
  if (s.sticky != cudaSuccess) {
    set_error(s.sticky);
    return;
  }
  const uint64_t threads = uint64_t{block.x} * block.y * block.z;
  if (block.x == 0 || block.y == 0 || block.z == 0 || block.x > 1024 || block.y > 1024 || block.z > 64 ||
      threads > 1024 || grid.x == 0 || grid.y == 0 || grid.z == 0 || grid.x > 2147483647u || grid.y > 65535 ||
      grid.z > 65535) {
    set_error(cudaErrorInvalidConfiguration);
    return;
  }
  int limit = kDefaultSharedBytes;
  if (auto it = s.max_dynamic_shared.find(function); it != s.max_dynamic_shared.end()) limit = std::max(limit, it->second);
  if (shared_bytes > static_cast<size_t>(limit)) {
    std::fprintf(stderr, "cuda-emu: kernel %s asks for %zu bytes of dynamic shared memory, its limit is %d\n",
                 kernel_short_name(name).c_str(), shared_bytes, limit);
    set_error(cudaErrorInvalidValue);
    return;
  }
  Op op;
  op.what = name;
  op.run = [name, grid, block, shared_bytes, body = std::move(body), pointers = std::move(pointers)]() {
    for (size_t i = 0; i < pointers.size(); ++i) {
      if (pointers[i] != nullptr && span_kind(pointers[i], 0, true) == 0) {
        device_fault(cudaErrorIllegalAddress, "kernel " + kernel_short_name(name) + ": pointer argument " +
                                                  std::to_string(i) + " is not device memory (a host pointer?)");
        return;
      }
    }
    note_kernel(name);
    ++stats().kernels;
    GridLaunch l;
    l.name = name;
    l.grid = grid;
    l.block = block;
    l.shared_bytes = shared_bytes;
    l.body = &body;
    l.seed = next_launch_seed();
    const std::string failure = run_grid(l);
    if (!failure.empty()) device_fault(cudaErrorLaunchFailure, failure);
  };
  if (cudaError_t e = enqueue(stream, std::move(op)); e != cudaSuccess) set_error(e);
}

void set_max_dynamic_shared(const void* function, int bytes) { state().max_dynamic_shared[function] = bytes; }

}  // namespace pixood::emu

using namespace pixood::emu;
using Guard = std::lock_guard<std::recursive_mutex>;

extern "C" {

cudaError_t cudaGetLastError(void) {
  Guard g(big_lock());
  if (sticky_error() != cudaSuccess) return sticky_error();
  return std::exchange(tls_last_error, cudaSuccess);
}

cudaError_t cudaPeekAtLastError(void) {
  Guard g(big_lock());
  return sticky_error() != cudaSuccess ? sticky_error() : tls_last_error;
}

const char* cudaGetErrorString(cudaError_t error) {
  Guard g(big_lock());
  if (error != cudaSuccess && error == state().sticky) return state().sticky_text.c_str();
  return error_string(error);
}

const char* cudaGetErrorName(cudaError_t error) { return error_name(error); }

cudaError_t cudaGetDeviceCount(int* count) {
  if (!count) return set_error(cudaErrorInvalidValue);
  *count = 1;
  return cudaSuccess;
}

cudaError_t cudaGetDevice(int* device) {
  if (!device) return set_error(cudaErrorInvalidValue);
  *device = 0;
  return cudaSuccess;
}

cudaError_t cudaSetDevice(int device) { return device == 0 ? cudaSuccess : set_error(cudaErrorInvalidDevice); }

cudaError_t cudaGetDeviceProperties(struct cudaDeviceProp* p, int device) {
  if (!p) return set_error(cudaErrorInvalidValue);
  if (device != 0) return set_error(cudaErrorInvalidDevice);
  std::memset(p, 0, sizeof *p);
  std::snprintf(p->name, sizeof p->name, "cuda-emu (the CUDA backend executed on the CPU, sm_90 limits)");
  p->major = 9;
  p->minor = 0;
  p->totalGlobalMem = size_t{80} << 30;
  p->sharedMemPerBlock = kDefaultSharedBytes;
  p->sharedMemPerBlockOptin = kOptinSharedBytes;
  p->sharedMemPerMultiprocessor = 233472;
  p->regsPerBlock = 65536;
  p->warpSize = 32;
  p->maxThreadsPerBlock = 1024;
  p->maxThreadsDim[0] = 1024;
  p->maxThreadsDim[1] = 1024;
  p->maxThreadsDim[2] = 64;
  p->maxGridSize[0] = 2147483647;
  p->maxGridSize[1] = 65535;
  p->maxGridSize[2] = 65535;
  p->multiProcessorCount = 132;
  p->l2CacheSize = 50 << 20;
  p->maxThreadsPerMultiProcessor = 2048;
  p->unifiedAddressing = 1;
  return cudaSuccess;
}

cudaError_t cudaDeviceGetAttribute(int* value, enum cudaDeviceAttr attr, int device) {
  if (!value) return set_error(cudaErrorInvalidValue);
  if (device != 0) return set_error(cudaErrorInvalidDevice);
  switch (attr) {
    case cudaDevAttrMaxSharedMemoryPerBlockOptin: *value = kOptinSharedBytes; return cudaSuccess;
    case cudaDevAttrMaxSharedMemoryPerBlock: *value = kDefaultSharedBytes; return cudaSuccess;
    case cudaDevAttrComputeCapabilityMajor: *value = 9; return cudaSuccess;
    case cudaDevAttrComputeCapabilityMinor: *value = 0; return cudaSuccess;
    case cudaDevAttrMultiProcessorCount: *value = 132; return cudaSuccess;
    case cudaDevAttrWarpSize: *value = 32; return cudaSuccess;
    case cudaDevAttrMaxThreadsPerBlock: *value = 1024; return cudaSuccess;
    default:
      std::fprintf(stderr, "cuda-emu: cudaDeviceGetAttribute(%d) is not emulated\n", static_cast<int>(attr));
      return set_error(cudaErrorInvalidValue);
  }
}

cudaError_t cudaRuntimeGetVersion(int* v) {
  if (!v) return set_error(cudaErrorInvalidValue);
  *v = CUDART_VERSION;
  return cudaSuccess;
}

cudaError_t cudaDriverGetVersion(int* v) { return cudaRuntimeGetVersion(v); }

cudaError_t cudaMemGetInfo(size_t* free_bytes, size_t* total) {
  Guard g(big_lock());
  if (!free_bytes || !total) return set_error(cudaErrorInvalidValue);
  *total = size_t{80} << 30;
  *free_bytes = *total - std::min<size_t>(*total, stats().bytes_allocated);
  return cudaSuccess;
}

cudaError_t cudaFuncSetAttribute(const void* func, enum cudaFuncAttribute attr, int value) {
  Guard g(big_lock());
  if (!func) return set_error(cudaErrorInvalidDeviceFunction);
  if (attr == cudaFuncAttributeMaxDynamicSharedMemorySize) {
    if (value < 0 || value > kOptinSharedBytes) return set_error(cudaErrorInvalidValue);
    set_max_dynamic_shared(func, value);
    return cudaSuccess;
  }
  if (attr == cudaFuncAttributePreferredSharedMemoryCarveout) return cudaSuccess;
  std::fprintf(stderr, "cuda-emu: cudaFuncSetAttribute(%d) is not emulated\n", static_cast<int>(attr));
  return set_error(cudaErrorInvalidValue);
}

cudaError_t cudaMalloc(void** p, size_t bytes) {
  Guard g(big_lock());
  return allocate(p, bytes, false);
}

cudaError_t cudaFree(void* p) {
  Guard g(big_lock());
  return release(p, false);
}

cudaError_t cudaMallocHost(void** p, size_t bytes) {
  Guard g(big_lock());
  return allocate(p, bytes, true);
}

cudaError_t cudaFreeHost(void* p) {
  Guard g(big_lock());
  return release(p, true);
}

}  // extern "C"
