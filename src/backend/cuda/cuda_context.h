// The CUDA backend's execution context (one per plan): its own stream, cuBLASLt handle and workspace, scratch and
// device tables built on first use, pinned staging for the caller's images and the outputs, CUDA-event stage
// timing, and the frame's CUDA graphs.
//
// Frames. The first frame of a plan runs eagerly (every lazily built table, GEMM plan and pinned buffer is made
// then), and is captured right after into a CUDA graph; later frames replay it. A replay still calls the frame's
// function once, in "stage" mode: the kernels enqueue nothing, the caller's image is copied into the pinned
// input and the caller's output pointers are noted; then the graph is launched (its first node copies the pinned
// input to the device, its last ones the outputs to pinned memory) and, when it is done, the pinned outputs are
// copied to the caller's memory. (Pipelined frames, two such sets alternating, went with Backend::launch_frame,
// which had no caller: one set is kept.)
#pragma once
#include <cublasLt.h>
#include <cuda_runtime.h>

#include <array>
#include <atomic>
#include <chrono>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <span>
#include <thread>
#include <tuple>
#include <vector>

#include "backend/backend.h"
#include "backend/cuda/cuda_util.h"
#include "backend/cuda/kernels.h"
#include "backend/kernel_cache.h"
#include "backend/resample.h"
#include "pixood/image.h"

namespace pixood::cuda {

// Whether plans capture their frames into CUDA graphs (default on; PIXOOD_CUDA_GRAPHS=0 turns it off).
bool graphs_enabled();
void set_graphs_enabled(bool enabled);

// cached(owner, a, b, make) (KernelCache): GEMM plans and device tables built on first use.
class CudaContext : public ExecContext, public KernelCache {
 public:
  enum class Mode {
    Eager,    // kernels run now
    Capture,  // kernels are recorded into the frame's graph
    Stage,    // a replay's host part: no kernels, only the caller's image in and output pointers noted
  };

  CudaContext();
  ~CudaContext() override;
  CudaContext(const CudaContext&) = delete;
  CudaContext& operator=(const CudaContext&) = delete;

  cudaStream_t stream() const { return stream_; }
  cublasLtHandle_t lt() const { return lt_; }
  void* workspace() const { return workspace_.get(); }
  size_t workspace_bytes() const { return workspace_.bytes(); }
  Mode mode() const { return mode_; }
  // True when kernels must enqueue nothing (a replay's staging pass).
  bool skip() const { return mode_ == Mode::Stage; }

  // Device scratch kept with the context, one buffer per slot, grown when asked for more (never during a capture:
  // the eager frame before it asked for every size).
  void* scratch(int slot, size_t bytes);
  // A resampling axis on the device (an identity axis as one tap of weight 1), built once per table.
  Axis axis(const ResampleAxis& axis);
  // A host int list on the device, built once per content.
  const int* ints(std::span<const int> values);

  // The caller's image on the device (packed: RGB8 rows 3·width bytes apart). Eager: copied into pinned memory and
  // enqueued to the device; capture: only the device copy is recorded; stage: only the pinned copy (returns null).
  const void* image_on_device(const ImageView& image);
  // A device → host copy of `bytes` at `src`. Inside a frame it goes through a pinned mirror (recorded in the graph)
  // and reaches `dst` when the frame is finished; outside one it is done before returning.
  void download(void* dst, const void* src, size_t bytes);

  // Whether this context's frames were captured and replayed (Session and bench report it).
  GraphStatus graph_status() const override;

  // The thread that last ran work on this context (cuda_context() notes it): the streams copy_to_host and
  // copy_to_device wait for are that thread's contexts' (wait_for_this_threads_work), never the whole device.
  void note_user();
  std::thread::id user() const { return user_.load(std::memory_order_relaxed); }

  // Timing: CUDA events at the stage marks (graph nodes in a captured frame); total = host wall time of the frame.
  void begin_frame() override;
  void mark(StageId stage) override;
  void end_frame() override;

  // One frame, finished before returning.
  void run(const std::function<void()>& frame);

 private:
  // Waits for the frame in flight, copies its outputs to the caller and sets the stage times; false when none was.
  bool finish();
  struct Mirror {
    PinnedMemory pinned;
  };
  struct Pending {
    void* dst;
    const void* src;
    size_t bytes;
  };
  // One set of pinned buffers, events and a graph (two sets for pipelining).
  struct Set {
    std::vector<PinnedMemory> inputs;             // per image of the frame, in call order
    std::map<std::pair<const void*, size_t>, Mirror> mirrors;
    std::vector<Pending> pending;                 // host copies due when the frame is finished
    std::vector<cudaEvent_t> events;              // marks; events[0] = the frame's start
    std::vector<StageId> eager_marks, graph_marks;
    bool replayed = false;                        // the frame in flight is a graph replay
    cudaEvent_t done = nullptr;
    cudaGraphExec_t graph = nullptr;
    bool graph_failed = false;
    std::chrono::steady_clock::time_point started;
  };

  void launch_on(int set, const std::function<void()>& frame);
  void capture(Set& s, const std::function<void()>& frame);
  void record_mark(Set& s, std::vector<StageId>& marks, StageId stage);
  cudaEvent_t event(Set& s, size_t index);
  void set_times(Set& s);

  cudaStream_t stream_ = nullptr;
  std::atomic<std::thread::id> user_{};
  GraphStatus graph_;
  cublasLtHandle_t lt_ = nullptr;
  DeviceMemory workspace_;
  Mode mode_ = Mode::Eager;
  bool in_frame_ = false;
  int current_ = 0;       // the set the frame being run uses
  size_t inputs_used_ = 0;
  std::array<Set, 1> sets_;
  std::deque<int> in_flight_;
  bool times_set_ = false;
  std::map<int, DeviceMemory> scratch_;
  std::map<std::pair<std::vector<int>, int>, DeviceMemory> tables_;
  std::map<std::tuple<int, int, int, uint64_t>, std::array<DeviceMemory, 3>> axes_;
};

CudaContext& cuda_context(ExecContext& ctx);

// Waits for the work the calling thread enqueued on its contexts' streams (those not being captured).
void wait_for_this_threads_work();

}  // namespace pixood::cuda
