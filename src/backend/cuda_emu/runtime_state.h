// cuda-emu's host runtime state, shared by its CUDA runtime (runtime.cpp, streams.cpp), cuBLASLt (cublaslt.cpp)
// and control table (control.cpp): the one lock, the errors, device memory, streams as in-order queues executed
// when the host synchronises, captures and graphs.
#pragma once
#include <cuda_runtime.h>

#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "emu_api.h"

// The runtime's opaque handles (declared, never defined, by the CUDA headers).
struct CUevent_st {
  unsigned flags = 0;
  int state = 0;  // 0 never recorded, 1 recorded, 2 last recorded inside a capture without cudaEventRecordExternal
  cudaStream_t stream = nullptr;
  uint64_t seq = 0;         // completes when its stream has executed this many operations
  uint64_t generation = 0;  // the latest record (an event may be recorded again before the last one ran)
  bool done = false;
  double ms = 0;  // host clock at completion
};

namespace pixood::emu {

struct Op {
  std::string what;
  std::function<void()> run;
  std::shared_ptr<CUevent_st> record;  // an event record: bound to its stream when enqueued (graphs: each launch)
};

struct Capture {
  cudaGraph_t graph = nullptr;
  cudaStreamCaptureMode mode = cudaStreamCaptureModeGlobal;
  std::thread::id thread;
  bool invalid = false;
  std::string why;
};

}  // namespace pixood::emu

struct CUstream_st {
  unsigned flags = 0;
  std::deque<pixood::emu::Op> queue;
  uint64_t enqueued = 0, executed = 0;
  std::unique_ptr<pixood::emu::Capture> capture;
};

struct CUgraph_st {
  std::vector<pixood::emu::Op> ops;
};

struct CUgraphExec_st {
  std::vector<pixood::emu::Op> ops;
};

namespace pixood::emu {

std::recursive_mutex& big_lock();

// Errors. The last error of the calling thread (cudaGetLastError), and the sticky device fault: once a kernel
// fails, every later call returns it, as on the device.
cudaError_t set_error(cudaError_t e);
cudaError_t sticky_error();
void device_fault(cudaError_t e, const std::string& message);
void clear_device_fault();  // cudaDeviceReset

// Streams (null: the legacy default stream). enqueue: appended to the capture's graph while the stream captures,
// else queued; runs when the host synchronises with the stream.
cudaStream_t resolve(cudaStream_t s);
cudaError_t enqueue(cudaStream_t s, Op op);
void drain(cudaStream_t s, uint64_t upto);
void drain_all();
// A call a capture forbids (an allocation, a device-wide or capturing-stream synchronisation): invalidates the
// captures it would break and returns cudaErrorStreamCaptureUnsupported; cudaSuccess when none is affected.
cudaError_t capture_violation(const char* what, cudaStream_t synchronised = nullptr);

// Memory: whether [p, p + bytes) lies in one device allocation (1), outside all (0), across an end (-1); pinned
// host memory counts as device-accessible when `pinned_too`.
int span_kind(const void* p, size_t bytes, bool pinned_too);
bool is_pinned(const void* p);

// The scheduling seed and the statistics of the control table.
uint64_t seed();
void set_seed(uint64_t s);
uint64_t next_launch_seed();
EmuStats& stats();
void note_kernel(const char* pretty_name);
std::vector<std::string> launched_kernels();
double now_ms();

}  // namespace pixood::emu
