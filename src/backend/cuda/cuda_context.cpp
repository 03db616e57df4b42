// The CUDA execution context: stream, scratch, tables, staging, timing, and eager → captured → replayed frames.
#include "backend/cuda/cuda_context.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <set>
#include <thread>

#include "core/check.h"
#include "core/stopwatch.h"

namespace pixood::cuda {

namespace {

constexpr size_t kWorkspaceBytes = size_t{16} << 20;  // cuBLASLt's workspace (NVIDIA suggests ≥ 4 MiB; 32 on Hopper)
constexpr int kImageSlot = -1;                        // scratch slot of the caller's image on the device

std::atomic<int>& graphs_flag() {
  static std::atomic<int> flag = [] {
    const char* v = std::getenv("PIXOOD_CUDA_GRAPHS");
    return (v && std::strcmp(v, "0") == 0) ? 0 : 1;
  }();
  return flag;
}

uint64_t fnv1a(uint64_t h, const void* data, size_t bytes) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < bytes; ++i) h = (h ^ p[i]) * 1099511628211ull;
  return h;
}

template <class T>
uint64_t hash_vector(uint64_t h, const std::vector<T>& v) {
  return fnv1a(h, v.data(), v.size() * sizeof(T));
}

void warn_once(const std::string& message) {
  static std::once_flag once;
  std::call_once(once, [&] { std::fprintf(stderr, "pixood: %s\n", message.c_str()); });
}

// The live contexts, for wait_for_this_threads_work.
struct Live {
  std::mutex mutex;
  std::set<CudaContext*> contexts;
};

Live& live() {
  static Live* l = new Live;  // never destroyed: contexts may outlive static destruction order
  return *l;
}

}  // namespace

void wait_for_this_threads_work() {
  const std::thread::id me = std::this_thread::get_id();
  Live& l = live();
  std::lock_guard<std::mutex> lock(l.mutex);
  for (CudaContext* c : l.contexts)
    if (c->user() == me && c->mode() != CudaContext::Mode::Capture)
      PIXOOD_CUDA_CHECK(cudaStreamSynchronize(c->stream()));
}

void CudaContext::note_user() { user_.store(std::this_thread::get_id(), std::memory_order_relaxed); }

ExecContext::GraphStatus CudaContext::graph_status() const { return graph_; }

bool graphs_enabled() { return graphs_flag().load() != 0; }
void set_graphs_enabled(bool enabled) { graphs_flag().store(enabled ? 1 : 0); }

CudaContext& cuda_context(ExecContext& ctx) {
  CudaContext& c = backend_cast<CudaContext>(ctx, "cuda", "a context");
  c.note_user();
  return c;
}

CudaContext::CudaContext() {
  PIXOOD_CUDA_CHECK(cudaStreamCreateWithFlags(&stream_, cudaStreamNonBlocking));
  PIXOOD_CUBLAS_CHECK(cublasLtCreate(&lt_));
  workspace_ = DeviceMemory(kWorkspaceBytes);
  for (Set& s : sets_) PIXOOD_CUDA_CHECK(cudaEventCreateWithFlags(&s.done, cudaEventDisableTiming));
  note_user();
  std::lock_guard<std::mutex> lock(live().mutex);
  live().contexts.insert(this);
}

CudaContext::~CudaContext() {
  {
    std::lock_guard<std::mutex> lock(live().mutex);
    live().contexts.erase(this);
  }
  if (stream_) cudaStreamSynchronize(stream_);
  for (Set& s : sets_) {
    if (s.graph) cudaGraphExecDestroy(s.graph);
    for (cudaEvent_t e : s.events) cudaEventDestroy(e);
    if (s.done) cudaEventDestroy(s.done);
  }
  clear_cache();  // GEMM plans hold cuBLASLt descriptors
  if (lt_) cublasLtDestroy(lt_);
  if (stream_) cudaStreamDestroy(stream_);
}

void* CudaContext::scratch(int slot, size_t bytes) {
  auto it = scratch_.find(slot);
  if (it != scratch_.end() && it->second.bytes() >= bytes) return it->second.get();
  PIXOOD_CHECK(mode_ != Mode::Capture, "CUDA: scratch slot {} grew to {} bytes while a graph was being captured", slot,
               bytes);
  PIXOOD_CUDA_CHECK(cudaStreamSynchronize(stream_));  // the old buffer may still be read
  DeviceMemory m(bytes < 256 ? 256 : bytes);
  void* p = m.get();
  scratch_[slot] = std::move(m);
  return p;
}

Axis CudaContext::axis(const ResampleAxis& ax) {
  uint64_t h = 1469598103934665603ull;
  h = hash_vector(hash_vector(hash_vector(h, ax.count), ax.index), ax.weight);
  const auto key = std::make_tuple(ax.in, ax.out, ax.identity ? 1 : ax.taps, ax.identity ? 0 : h);
  auto it = axes_.find(key);
  if (it == axes_.end()) {
    PIXOOD_CHECK(mode_ != Mode::Capture, "CUDA: a resampling table was first asked for during a graph capture");
    std::vector<int> count, index;
    std::vector<float> weight;
    if (ax.identity) {  // the host skips such a pass: a copy
      count.assign(static_cast<size_t>(ax.out), 1);
      for (int o = 0; o < ax.out; ++o) index.push_back(o);
      weight.assign(static_cast<size_t>(ax.out), 1.0f);
    } else {
      count = ax.count;
      index = ax.index;
      weight = ax.weight;
    }
    std::array<DeviceMemory, 3> m = {upload_table(count.data(), count.size() * sizeof(int)),
                                     upload_table(index.data(), index.size() * sizeof(int)),
                                     upload_table(weight.data(), weight.size() * sizeof(float))};
    it = axes_.emplace(key, std::move(m)).first;
  }
  Axis a;
  a.in = ax.in;
  a.out = ax.out;
  a.taps = std::get<2>(key);
  a.count = it->second[0].as<int>();
  a.index = it->second[1].as<int>();
  a.weight = it->second[2].as<float>();
  return a;
}

const int* CudaContext::ints(std::span<const int> values) {
  const auto key = std::make_pair(std::vector<int>(values.begin(), values.end()), 0);
  auto it = tables_.find(key);
  if (it == tables_.end()) {
    PIXOOD_CHECK(mode_ != Mode::Capture, "CUDA: an index table was first asked for during a graph capture");
    it = tables_.emplace(key, upload_table(values.data(), values.size_bytes())).first;
  }
  return it->second.as<int>();
}

const void* CudaContext::image_on_device(const ImageView& image) {
  const bool rgb = image.format == PixelFormat::RGB8;
  const size_t w = static_cast<size_t>(image.width), h = static_cast<size_t>(image.height);
  const size_t row_bytes = rgb ? 3 * w : w * sizeof(float);
  const size_t bytes = rgb ? h * row_bytes : 3 * h * row_bytes;
  Set& s = sets_[static_cast<size_t>(current_)];
  const size_t slot = inputs_used_++;
  if (s.inputs.size() <= slot) {
    PIXOOD_CHECK(mode_ == Mode::Eager, "CUDA: frame input {} has no pinned buffer (the frame changed after its capture)",
                 slot);
    s.inputs.resize(slot + 1);
  }
  if (s.inputs[slot].bytes() < bytes) {
    PIXOOD_CHECK(mode_ == Mode::Eager, "CUDA: frame input {} outgrew its pinned buffer after the capture", slot);
    PIXOOD_CUDA_CHECK(cudaStreamSynchronize(stream_));
    s.inputs[slot] = PinnedMemory(bytes);
  }
  auto* pinned = static_cast<unsigned char*>(s.inputs[slot].get());
  if (mode_ != Mode::Capture) {
    // Outside a frame the last copy from this buffer may still be in flight.
    if (!in_frame_) PIXOOD_CUDA_CHECK(cudaStreamSynchronize(stream_));
    if (rgb) {
      const auto* src = static_cast<const unsigned char*>(image.data);
      const size_t stride = static_cast<size_t>(image.stride());
      if (stride == row_bytes) {
        std::memcpy(pinned, src, bytes);
      } else {
        for (size_t y = 0; y < h; ++y) std::memcpy(pinned + y * row_bytes, src + y * stride, row_bytes);
      }
    } else {
      std::memcpy(pinned, image.data, bytes);
    }
  }
  if (mode_ == Mode::Stage) return nullptr;
  void* dev = scratch(kImageSlot, bytes);
  PIXOOD_CUDA_CHECK(cudaMemcpyAsync(dev, pinned, bytes, cudaMemcpyHostToDevice, stream_));
  return dev;
}

void CudaContext::download(void* dst, const void* src, size_t bytes) {
  if (!bytes) return;
  if (!in_frame_) {
    PIXOOD_CUDA_CHECK(cudaMemcpyAsync(dst, src, bytes, cudaMemcpyDeviceToHost, stream_));
    PIXOOD_CUDA_CHECK(cudaStreamSynchronize(stream_));
    return;
  }
  Set& s = sets_[static_cast<size_t>(current_)];
  const auto key = std::make_pair(src, bytes);
  auto it = s.mirrors.find(key);
  if (it == s.mirrors.end()) {
    PIXOOD_CHECK(mode_ == Mode::Eager, "CUDA: a frame output has no pinned mirror (the frame changed after its capture)");
    it = s.mirrors.emplace(key, Mirror{PinnedMemory(bytes)}).first;
  }
  void* mirror = it->second.pinned.get();
  if (mode_ != Mode::Stage)
    PIXOOD_CUDA_CHECK(cudaMemcpyAsync(mirror, src, bytes, cudaMemcpyDeviceToHost, stream_));
  if (mode_ != Mode::Capture) s.pending.push_back({dst, mirror, bytes});
}

cudaEvent_t CudaContext::event(Set& s, size_t index) {
  while (s.events.size() <= index) {
    PIXOOD_CHECK(mode_ != Mode::Capture, "CUDA: a timing event was first asked for during a graph capture");
    cudaEvent_t e = nullptr;
    PIXOOD_CUDA_CHECK(cudaEventCreate(&e));
    s.events.push_back(e);
  }
  return s.events[index];
}

void CudaContext::record_mark(Set& s, std::vector<StageId>& marks, StageId stage) {
  const cudaEvent_t e = event(s, marks.size() + 1);
  if (mode_ == Mode::Capture) {
    PIXOOD_CUDA_CHECK(cudaEventRecordWithFlags(e, stream_, cudaEventRecordExternal));
  } else {
    PIXOOD_CUDA_CHECK(cudaEventRecord(e, stream_));
  }
  marks.push_back(stage);
}

void CudaContext::begin_frame() {
  ExecContext::begin_frame();
  times_set_ = false;
  if (!in_frame_) {  // marks outside run()/launch() (kernels called one by one) time against this start
    Set& s = sets_[0];
    s.eager_marks.clear();
    PIXOOD_CUDA_CHECK(cudaEventRecord(event(s, 0), stream_));
  }
}

void CudaContext::mark(StageId stage) {
  if (mode_ == Mode::Stage) return;
  Set& s = sets_[static_cast<size_t>(in_frame_ ? current_ : 0)];
  record_mark(s, mode_ == Mode::Capture ? s.graph_marks : s.eager_marks, stage);
}

void CudaContext::set_times(Set& s) {
  ms_.fill(0.0);
  const std::vector<StageId>& marks = s.replayed ? s.graph_marks : s.eager_marks;
  for (size_t i = 0; i < marks.size(); ++i) {
    float ms = 0;
    PIXOOD_CUDA_CHECK(cudaEventElapsedTime(&ms, s.events[i], s.events[i + 1]));
    ms_[static_cast<size_t>(marks[i])] += ms;
  }
  times_set_ = true;
}

void CudaContext::end_frame() {
  if (!times_set_) {
    PIXOOD_CUDA_CHECK(cudaStreamSynchronize(stream_));
    Set& s = sets_[0];
    s.replayed = false;
    set_times(s);
  }
  ExecContext::end_frame();
}

void CudaContext::capture(Set& s, const std::function<void()>& frame) {
  inputs_used_ = 0;
  PIXOOD_CUDA_CHECK(cudaStreamBeginCapture(stream_, cudaStreamCaptureModeThreadLocal));
  mode_ = Mode::Capture;
  std::string failure;
  try {
    s.graph_marks.clear();
    PIXOOD_CUDA_CHECK(cudaEventRecordWithFlags(event(s, 0), stream_, cudaEventRecordExternal));
    frame();
  } catch (const std::exception& e) {
    failure = e.what();
  }
  mode_ = Mode::Eager;
  cudaGraph_t graph = nullptr;
  const cudaError_t end = cudaStreamEndCapture(stream_, &graph);
  if (failure.empty() && end != cudaSuccess) failure = std::string("cudaStreamEndCapture: ") + cudaGetErrorString(end);
  if (failure.empty()) {
    const cudaError_t inst = cudaGraphInstantiate(&s.graph, graph, 0);
    if (inst != cudaSuccess) {
      s.graph = nullptr;
      failure = std::string("cudaGraphInstantiate: ") + cudaGetErrorString(inst);
    }
  }
  if (graph) cudaGraphDestroy(graph);
  if (!failure.empty()) {
    cudaGetLastError();  // clear a non-sticky error left by the failed capture
    s.graph_failed = true;
    graph_.failed = true;
    if (graph_.error.empty()) graph_.error = failure;
    warn_once("CUDA graph capture failed (" + failure + "); this plan runs its kernels one by one");
  } else {
    graph_.captured = true;
  }
}

void CudaContext::launch_on(int set, const std::function<void()>& frame) {
  Set& s = sets_[static_cast<size_t>(set)];
  current_ = set;
  in_frame_ = true;
  inputs_used_ = 0;
  s.pending.clear();
  s.started = Clock::now();
  try {
    if (s.graph) {
      mode_ = Mode::Stage;
      frame();
      mode_ = Mode::Eager;
      PIXOOD_CUDA_CHECK(cudaGraphLaunch(s.graph, stream_));
      s.replayed = true;
      ++graph_.replays;
    } else {
      mode_ = Mode::Eager;
      s.eager_marks.clear();
      PIXOOD_CUDA_CHECK(cudaEventRecord(event(s, 0), stream_));
      frame();
      s.replayed = false;
      if (graphs_enabled() && !s.graph_failed) capture(s, frame);
    }
    PIXOOD_CUDA_CHECK(cudaEventRecord(s.done, stream_));
    graph_.last_replayed = s.replayed;
  } catch (...) {
    mode_ = Mode::Eager;
    in_frame_ = false;
    s.pending.clear();
    cudaStreamSynchronize(stream_);
    throw;
  }
  in_frame_ = false;
  in_flight_.push_back(set);
}

void CudaContext::run(const std::function<void()>& frame) {
  while (finish()) {
  }
  launch_on(0, frame);
  finish();
}

bool CudaContext::finish() {
  if (in_flight_.empty()) return false;
  const int set = in_flight_.front();
  in_flight_.pop_front();
  Set& s = sets_[static_cast<size_t>(set)];
  PIXOOD_CUDA_CHECK(cudaEventSynchronize(s.done));
  for (const Pending& p : s.pending) std::memcpy(p.dst, p.src, p.bytes);
  s.pending.clear();
  set_times(s);
  total_ms_ = ms_since(s.started);
  return true;
}

}  // namespace pixood::cuda
