// cuda-emu's CUDA runtime, part two: streams as in-order queues that run when the host synchronises with them
// (so a missing synchronisation reads stale data, as it may on a GPU), events, copies, and graphs as record and
// replay of a captured stream, with the capture rules of the device: an allocation, a synchronisation with the
// capturing stream or the device, or a pageable copy inside a capture invalidates it.
#include <cuda_runtime.h>

#include <atomic>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <set>
#include <vector>

#include "runtime_state.h"

namespace pixood::emu {

namespace {

struct Streams {
  CUstream_st legacy;
  std::set<cudaStream_t> live;
  std::map<cudaEvent_t, std::shared_ptr<CUevent_st>> events;
};

Streams& streams() {
  static Streams* s = new Streams;  // never destroyed (see runtime.cpp's state())
  return *s;
}

bool valid_stream(cudaStream_t s) { return s == nullptr || s == cudaStreamLegacy || streams().live.count(s) > 0; }

void invalidate(CUstream_st& s, const std::string& why) {
  if (s.capture && !s.capture->invalid) {
    s.capture->invalid = true;
    s.capture->why = why;
    std::fprintf(stderr, "cuda-emu: a stream capture was invalidated: %s\n", why.c_str());
  }
}

std::shared_ptr<CUevent_st> event_state(cudaEvent_t e) {
  auto it = streams().events.find(e);
  return it == streams().events.end() ? nullptr : it->second;
}

// A copy's direction, checked against where its pointers are (a copy past an allocation's end is refused here,
// as the runtime refuses it).
cudaError_t check_copy(void* dst, const void* src, size_t dst_span, size_t src_span, cudaMemcpyKind& kind) {
  const int d = span_kind(dst, dst_span, false), s = span_kind(src, src_span, false);
  if (d < 0 || s < 0) return cudaErrorInvalidValue;
  if (kind == cudaMemcpyDefault) {
    kind = d && s ? cudaMemcpyDeviceToDevice : d ? cudaMemcpyHostToDevice : s ? cudaMemcpyDeviceToHost
                                                                         : cudaMemcpyHostToHost;
  }
  switch (kind) {
    case cudaMemcpyHostToDevice: return d == 1 && s == 0 ? cudaSuccess : cudaErrorInvalidValue;
    case cudaMemcpyDeviceToHost: return d == 0 && s == 1 ? cudaSuccess : cudaErrorInvalidValue;
    case cudaMemcpyDeviceToDevice: return d == 1 && s == 1 ? cudaSuccess : cudaErrorInvalidValue;
    case cudaMemcpyHostToHost: return d == 0 && s == 0 ? cudaSuccess : cudaErrorInvalidValue;
    default: return cudaErrorInvalidMemcpyDirection;
  }
}

struct Rows {
  size_t dpitch, spitch, width, height;
  void copy(void* dst, const void* src) const {
    for (size_t r = 0; r < height; ++r)
      std::memcpy(static_cast<char*>(dst) + r * dpitch, static_cast<const char*>(src) + r * spitch, width);
  }
};

// cudaMemcpyAsync and cudaMemcpy2DAsync: pinned host memory is read or written when the copy runs; pageable
// memory is staged now (host → device) or copied synchronously (device → host), as the runtime does.
cudaError_t copy_async(void* dst, const void* src, const Rows& rows, cudaMemcpyKind kind, cudaStream_t stream) {
  if (rows.height == 0 || rows.width == 0) return cudaSuccess;
  if (rows.width > rows.dpitch || rows.width > rows.spitch) return set_error(cudaErrorInvalidPitchValue);
  const size_t dspan = rows.dpitch * (rows.height - 1) + rows.width, sspan = rows.spitch * (rows.height - 1) + rows.width;
  if (cudaError_t e = check_copy(dst, src, dspan, sspan, kind); e != cudaSuccess) {
    std::fprintf(stderr, "cuda-emu: a copy of %zu x %zu bytes is refused (%s)\n", rows.height, rows.width,
                 e == cudaErrorInvalidValue ? "a pointer range lies outside its allocation or has the wrong kind"
                                            : "bad direction");
    return set_error(e);
  }
  CUstream_st& s = *resolve(stream);
  const bool pageable_src = kind == cudaMemcpyHostToDevice && !is_pinned(src);
  const bool pageable_dst = kind == cudaMemcpyDeviceToHost && !is_pinned(dst);
  if ((pageable_src || pageable_dst) && s.capture) {
    invalidate(s, "a copy from or to pageable host memory was captured");
    return set_error(cudaErrorStreamCaptureUnsupported);
  }
  if (pageable_dst) {  // returns once the copy is done
    drain(&s, s.enqueued);
    if (sticky_error() != cudaSuccess) return sticky_error();
    rows.copy(dst, src);
    return cudaSuccess;
  }
  Op op;
  op.what = "memcpy";
  if (pageable_src) {
    auto staged = std::make_shared<std::vector<char>>(sspan);
    std::memcpy(staged->data(), src, sspan);
    op.run = [dst, staged, rows] { rows.copy(dst, staged->data()); };
  } else {
    op.run = [dst, src, rows] { rows.copy(dst, src); };
  }
  return set_error(enqueue(stream, std::move(op)));
}

}  // namespace

bool& fail_captures() {
  static bool fail = false;
  return fail;
}

namespace {
std::atomic<void (*)(void*)> capture_hook{nullptr};
std::atomic<void*> capture_hook_arg{nullptr};
}  // namespace

void set_capture_hook(void (*hook)(void*), void* arg) {
  capture_hook_arg.store(arg);
  capture_hook.store(hook);
}

cudaStream_t resolve(cudaStream_t s) {
  return s == nullptr || s == cudaStreamLegacy || s == cudaStreamPerThread ? &streams().legacy : s;
}

cudaError_t enqueue(cudaStream_t stream, Op op) {
  if (sticky_error() != cudaSuccess) return sticky_error();
  CUstream_st& s = *resolve(stream);
  if (s.capture) {
    if (s.capture->invalid) return cudaErrorStreamCaptureInvalidated;
    s.capture->graph->ops.push_back(std::move(op));
    return cudaSuccess;
  }
  if (&s == &streams().legacy) {  // the legacy stream waits for every blocking stream
    for (cudaStream_t o : streams().live)
      if (!(o->flags & cudaStreamNonBlocking)) drain(o, o->enqueued);
  }
  if (op.record) {
    CUevent_st& e = *op.record;
    e.stream = &s;
    e.seq = s.enqueued + 1;
    e.state = 1;
    e.done = false;
    const uint64_t gen = ++e.generation;
    op.run = [ev = op.record, gen] {
      if (ev->generation == gen) {
        ev->done = true;
        ev->ms = now_ms();
      }
    };
  }
  s.queue.push_back(std::move(op));
  ++s.enqueued;
  return cudaSuccess;
}

void drain(cudaStream_t stream, uint64_t upto) {
  CUstream_st& s = *resolve(stream);
  while (s.executed < upto && !s.queue.empty()) {
    Op op = std::move(s.queue.front());
    s.queue.pop_front();
    ++s.executed;
    // After a device fault nothing runs any more; event records still complete so waits end.
    if (sticky_error() == cudaSuccess || op.record) op.run();
  }
}

void drain_all() {
  drain(&streams().legacy, streams().legacy.enqueued);
  for (cudaStream_t s : streams().live) drain(s, s->enqueued);
}

cudaError_t capture_violation(const char* what, cudaStream_t synchronised) {
  cudaError_t e = cudaSuccess;
  const auto me = std::this_thread::get_id();
  auto check = [&](CUstream_st& s) {
    if (!s.capture) return;
    const Capture& c = *s.capture;
    const bool hit = &s == synchronised || (c.mode == cudaStreamCaptureModeGlobal) ||
                     (c.mode == cudaStreamCaptureModeThreadLocal && c.thread == me) ||
                     synchronised == reinterpret_cast<cudaStream_t>(-1);  // device-wide
    if (hit) {
      invalidate(s, std::string(what) + " was called during the capture");
      e = cudaErrorStreamCaptureUnsupported;
    }
  };
  for (cudaStream_t s : streams().live) check(*s);
  return e == cudaSuccess ? e : set_error(e);
}

}  // namespace pixood::emu

using namespace pixood::emu;
using Guard = std::lock_guard<std::recursive_mutex>;

namespace {
const cudaStream_t kDeviceWide = reinterpret_cast<cudaStream_t>(-1);
cudaError_t begin_capture(cudaStream_t s, enum cudaStreamCaptureMode mode);
}

extern "C" {

cudaError_t cudaStreamCreateWithFlags(cudaStream_t* p, unsigned int flags) {
  Guard g(big_lock());
  if (!p) return set_error(cudaErrorInvalidValue);
  auto* s = new CUstream_st;
  s->flags = flags;
  streams().live.insert(s);
  *p = s;
  return cudaSuccess;
}

cudaError_t cudaStreamCreate(cudaStream_t* p) { return cudaStreamCreateWithFlags(p, cudaStreamDefault); }

cudaError_t cudaStreamDestroy(cudaStream_t s) {
  Guard g(big_lock());
  if (s == nullptr || !streams().live.count(s)) return set_error(cudaErrorInvalidResourceHandle);
  if (s->capture) return set_error(cudaErrorStreamCaptureUnsupported);
  drain(s, s->enqueued);  // the work already queued still runs
  streams().live.erase(s);
  delete s;
  return cudaSuccess;
}

cudaError_t cudaStreamSynchronize(cudaStream_t s) {
  Guard g(big_lock());
  if (!valid_stream(s)) return set_error(cudaErrorInvalidResourceHandle);
  CUstream_st& st = *resolve(s);
  if (st.capture) {
    invalidate(st, "cudaStreamSynchronize of the capturing stream");
    return set_error(cudaErrorStreamCaptureUnsupported);
  }
  if (&st == &streams().legacy) {  // a legacy-stream synchronisation is unsafe in a capture
    if (cudaError_t e = capture_violation("cudaStreamSynchronize of the legacy stream"); e != cudaSuccess) return e;
  }
  drain(&st, st.enqueued);
  return sticky_error();
}

cudaError_t cudaStreamQuery(cudaStream_t s) {
  Guard g(big_lock());
  if (!valid_stream(s)) return set_error(cudaErrorInvalidResourceHandle);
  CUstream_st& st = *resolve(s);
  if (st.capture) {
    invalidate(st, "cudaStreamQuery of the capturing stream");
    return set_error(cudaErrorStreamCaptureUnsupported);
  }
  drain(&st, st.enqueued);
  return sticky_error();
}

cudaError_t cudaDeviceSynchronize(void) {
  Guard g(big_lock());
  if (cudaError_t e = capture_violation("cudaDeviceSynchronize", kDeviceWide); e != cudaSuccess) return e;
  drain_all();
  return sticky_error();
}

cudaError_t cudaStreamWaitEvent(cudaStream_t s, cudaEvent_t event, unsigned int) {
  Guard g(big_lock());
  std::shared_ptr<CUevent_st> e = event_state(event);
  if (!e || !valid_stream(s)) return set_error(cudaErrorInvalidResourceHandle);
  if (e->state != 1) return cudaSuccess;  // never recorded: nothing to wait for
  const cudaStream_t other = e->stream;
  const uint64_t seq = e->seq;
  Op op;
  op.what = "wait event";
  op.run = [other, seq] { drain(other, seq); };
  return set_error(enqueue(s, std::move(op)));
}

cudaError_t cudaStreamBeginCapture(cudaStream_t s, enum cudaStreamCaptureMode mode) {
  const cudaError_t e = begin_capture(s, mode);
  if (auto* hook = capture_hook.load(); hook && e == cudaSuccess) hook(capture_hook_arg.load());
  return e;
}

}  // extern "C"

namespace {

cudaError_t begin_capture(cudaStream_t s, enum cudaStreamCaptureMode mode) {
  Guard g(big_lock());
  if (s == nullptr || s == cudaStreamLegacy || s == cudaStreamPerThread) return set_error(cudaErrorStreamCaptureUnsupported);
  if (!streams().live.count(s)) return set_error(cudaErrorInvalidResourceHandle);
  if (s->capture) return set_error(cudaErrorIllegalState);
  s->capture = std::make_unique<Capture>();
  s->capture->graph = new CUgraph_st;
  s->capture->mode = mode;
  s->capture->thread = std::this_thread::get_id();
  return cudaSuccess;
}

}  // namespace

extern "C" {

cudaError_t cudaStreamEndCapture(cudaStream_t s, cudaGraph_t* graph) {
  Guard g(big_lock());
  if (!graph) return set_error(cudaErrorInvalidValue);
  *graph = nullptr;
  if (s == nullptr || !streams().live.count(s) || !s->capture) return set_error(cudaErrorIllegalState);
  if (s->capture->mode != cudaStreamCaptureModeRelaxed && s->capture->thread != std::this_thread::get_id())
    return set_error(cudaErrorStreamCaptureWrongThread);
  std::unique_ptr<Capture> c = std::move(s->capture);
  if (fail_captures()) c->invalid = true;  // a test's injected failure
  if (c->invalid) {
    delete c->graph;
    return set_error(cudaErrorStreamCaptureInvalidated);
  }
  *graph = c->graph;
  return cudaSuccess;
}

cudaError_t cudaStreamIsCapturing(cudaStream_t s, enum cudaStreamCaptureStatus* status) {
  Guard g(big_lock());
  if (!status || !valid_stream(s)) return set_error(cudaErrorInvalidValue);
  const CUstream_st& st = *resolve(s);
  *status = !st.capture ? cudaStreamCaptureStatusNone
                        : st.capture->invalid ? cudaStreamCaptureStatusInvalidated : cudaStreamCaptureStatusActive;
  return cudaSuccess;
}

cudaError_t cudaGraphInstantiate(cudaGraphExec_t* exec, cudaGraph_t graph, unsigned long long) {
  Guard g(big_lock());
  if (!exec || !graph) return set_error(cudaErrorInvalidValue);
  *exec = new CUgraphExec_st{graph->ops};
  return cudaSuccess;
}

cudaError_t cudaGraphLaunch(cudaGraphExec_t exec, cudaStream_t s) {
  Guard g(big_lock());
  if (!exec || !valid_stream(s)) return set_error(cudaErrorInvalidValue);
  if (resolve(s)->capture) return set_error(cudaErrorStreamCaptureUnsupported);  // child graphs: not emulated
  if (sticky_error() != cudaSuccess) return sticky_error();
  ++stats().graph_launches;
  for (const Op& op : exec->ops)
    if (cudaError_t e = enqueue(s, op); e != cudaSuccess) return set_error(e);
  return cudaSuccess;
}

cudaError_t cudaGraphExecDestroy(cudaGraphExec_t exec) {
  Guard g(big_lock());
  delete exec;
  return cudaSuccess;
}

cudaError_t cudaGraphDestroy(cudaGraph_t graph) {
  Guard g(big_lock());
  delete graph;
  return cudaSuccess;
}

cudaError_t cudaEventCreateWithFlags(cudaEvent_t* event, unsigned int flags) {
  Guard g(big_lock());
  if (!event) return set_error(cudaErrorInvalidValue);
  auto e = std::make_shared<CUevent_st>();
  e->flags = flags;
  streams().events[e.get()] = e;
  *event = e.get();
  return cudaSuccess;
}

cudaError_t cudaEventCreate(cudaEvent_t* event) { return cudaEventCreateWithFlags(event, cudaEventDefault); }

cudaError_t cudaEventDestroy(cudaEvent_t event) {
  Guard g(big_lock());
  if (!streams().events.erase(event)) return set_error(cudaErrorInvalidResourceHandle);
  return cudaSuccess;
}

cudaError_t cudaEventRecordWithFlags(cudaEvent_t event, cudaStream_t stream, unsigned int flags) {
  Guard g(big_lock());
  std::shared_ptr<CUevent_st> e = event_state(event);
  if (!e || !valid_stream(stream)) return set_error(cudaErrorInvalidResourceHandle);
  CUstream_st& s = *resolve(stream);
  if (s.capture && !(flags & cudaEventRecordExternal)) {
    // Inside a capture a plain record only orders the capture's nodes: no node, no time on replay.
    e->state = 2;
    return s.capture->invalid ? set_error(cudaErrorStreamCaptureInvalidated) : cudaSuccess;
  }
  Op op;
  op.what = "event record";
  op.record = e;
  return set_error(enqueue(stream, std::move(op)));
}

cudaError_t cudaEventRecord(cudaEvent_t event, cudaStream_t stream) { return cudaEventRecordWithFlags(event, stream, 0); }

cudaError_t cudaEventSynchronize(cudaEvent_t event) {
  Guard g(big_lock());
  std::shared_ptr<CUevent_st> e = event_state(event);
  if (!e) return set_error(cudaErrorInvalidResourceHandle);
  if (e->state == 2) {
    if (cudaError_t v = capture_violation("cudaEventSynchronize of an event recorded in the capture"); v != cudaSuccess)
      return v;
    return set_error(cudaErrorInvalidResourceHandle);
  }
  if (e->state == 1) {
    if (e->stream->capture) {
      invalidate(*e->stream, "cudaEventSynchronize on the capturing stream's event");
      return set_error(cudaErrorStreamCaptureUnsupported);
    }
    drain(e->stream, e->seq);
  }
  return sticky_error();
}

cudaError_t cudaEventQuery(cudaEvent_t event) { return cudaEventSynchronize(event); }

cudaError_t cudaEventElapsedTime(float* ms, cudaEvent_t start, cudaEvent_t end) {
  Guard g(big_lock());
  std::shared_ptr<CUevent_st> a = event_state(start), b = event_state(end);
  if (!ms || !a || !b) return set_error(cudaErrorInvalidValue);
  if ((a->flags | b->flags) & cudaEventDisableTiming) return set_error(cudaErrorInvalidResourceHandle);
  if (a->state != 1 || b->state != 1) return set_error(cudaErrorInvalidResourceHandle);
  if (!a->done || !b->done) return set_error(cudaErrorNotReady);
  *ms = static_cast<float>(b->ms - a->ms);
  return sticky_error();
}

cudaError_t cudaMemcpyAsync(void* dst, const void* src, size_t count, enum cudaMemcpyKind kind, cudaStream_t stream) {
  Guard g(big_lock());
  if (!valid_stream(stream)) return set_error(cudaErrorInvalidResourceHandle);
  return copy_async(dst, src, Rows{count, count, count, 1}, kind, stream);
}

cudaError_t cudaMemcpy2DAsync(void* dst, size_t dpitch, const void* src, size_t spitch, size_t width, size_t height,
                              enum cudaMemcpyKind kind, cudaStream_t stream) {
  Guard g(big_lock());
  if (!valid_stream(stream)) return set_error(cudaErrorInvalidResourceHandle);
  return copy_async(dst, src, Rows{dpitch, spitch, width, height}, kind, stream);
}

cudaError_t cudaMemcpy(void* dst, const void* src, size_t count, enum cudaMemcpyKind kind) {
  Guard g(big_lock());
  if (cudaError_t e = capture_violation("cudaMemcpy", kDeviceWide); e != cudaSuccess) return e;
  if (cudaError_t e = copy_async(dst, src, Rows{count, count, count, 1}, kind, nullptr); e != cudaSuccess) return e;
  drain_all();
  return sticky_error();
}

cudaError_t cudaMemsetAsync(void* p, int value, size_t count, cudaStream_t stream) {
  Guard g(big_lock());
  if (!valid_stream(stream)) return set_error(cudaErrorInvalidResourceHandle);
  if (count == 0) return cudaSuccess;
  if (span_kind(p, count, false) != 1) return set_error(cudaErrorInvalidValue);
  Op op;
  op.what = "memset";
  op.run = [p, value, count] { std::memset(p, value, count); };
  return set_error(enqueue(stream, std::move(op)));
}

}  // extern "C"

extern "C" cudaError_t cudaDeviceReset(void) {
  // What the emulation's own tests need of a reset: the fault cleared, queued work and captures dropped (memory
  // stays: the emulation cannot tell whose it is).
  Guard g(big_lock());
  for (cudaStream_t s : streams().live) {
    s->queue.clear();
    s->executed = s->enqueued;
    s->capture.reset();
  }
  streams().legacy.queue.clear();
  streams().legacy.executed = streams().legacy.enqueued;
  clear_device_fault();
  return cudaSuccess;
}
