// Session.detect_video: video::detect_video (pixood_tools) in a thread of its own, handing each frame's Detection
// to a Python iterator through a short queue. The thread never touches Python; the iterator waits for it with the
// GIL released, and stopping the iterator (break, close, del) stops the run and joins the thread, whose
// detect_video joins its decoder.
#include <nanobind/nanobind.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <optional>
#include <thread>

#include "bindings.h"
#include "video/detect_video.h"

namespace nb = nanobind;
using namespace nb::literals;

namespace pixood::py {

namespace {

struct Stopped {};  // thrown from on_frame to end a run the consumer left

struct VideoRun {
  struct Frame {
    double time;
    std::shared_ptr<Detection> d;
  };
  std::mutex m;
  std::condition_variable cv;
  std::deque<Frame> ready;  // at most kAhead detections wait for Python
  bool done = false, stop = false;
  std::exception_ptr error;
  video::VideoDetectResult result;
  std::thread thread;
  static constexpr size_t kAhead = 2;

  void start(Session& session, video::VideoDetectOptions o) {
    thread = std::thread([this, &session, o = std::move(o)] {
      try {
        result = video::detect_video(session, o, [this](const video::VideoFrameResult& f) {
          auto d = std::make_shared<Detection>(*f.detection);
          std::unique_lock lock(m);
          cv.wait(lock, [&] { return stop || ready.size() < kAhead; });
          if (stop) throw Stopped{};
          ready.push_back({f.time, std::move(d)});
          cv.notify_all();
        });
      } catch (const Stopped&) {
      } catch (...) {
        error = std::current_exception();
      }
      std::lock_guard lock(m);
      done = true;
      cv.notify_all();
    });
  }
  void halt() {
    {
      std::lock_guard lock(m);
      stop = true;
    }
    cv.notify_all();
    if (thread.joinable()) thread.join();
    ready.clear();  // a stopped run yields nothing more
  }
};

struct VideoFrames {
  nb::object session;  // keeps the PySession alive while the thread uses it
  std::unique_ptr<VideoRun> run;
  std::optional<video::VideoDetectResult> result;  // once the frames ran out

  PySession& py_session() { return nb::cast<PySession&>(session); }
  // Stops the run (if any) and frees the session for other calls.
  void close() {
    if (!run) return;
    {
      nb::gil_scoped_release release;
      run->halt();
    }
    finish();
  }
  void finish() {
    py_session().stop_video = nullptr;
    run.reset();
  }
  ~VideoFrames() {
    if (run) run->halt();  // the GIL is held here; the thread never needs it
    if (run && session.is_valid()) py_session().stop_video = nullptr;
  }

  nb::object next() {
    if (!run) throw nb::stop_iteration();
    for (;;) {
      std::optional<VideoRun::Frame> frame;
      bool ended = false;
      {
        nb::gil_scoped_release release;
        std::unique_lock lock(run->m);
        if (run->cv.wait_for(lock, std::chrono::milliseconds(100), [&] { return run->done || !run->ready.empty(); })) {
          if (!run->ready.empty()) {
            frame = std::move(run->ready.front());
            run->ready.pop_front();
            run->cv.notify_all();
          } else {
            ended = true;
          }
        }
      }
      if (frame) return nb::make_tuple(frame->time, PyDetection{std::move(frame->d)});
      if (ended) {
        if (run->thread.joinable()) run->thread.join();
        std::exception_ptr error = run->error;
        if (!error) result = run->result;
        finish();
        if (error) std::rethrow_exception(error);  // pixood.Error, after the good frames
        throw nb::stop_iteration();
      }
      if (PyErr_CheckSignals() != 0) throw nb::python_error();  // Ctrl-C while waiting
    }
  }
};

}  // namespace

nb::object detect_video(nb::handle session, const std::string& path, int every, bool live) {
  PySession& s = nb::cast<PySession&>(session);
  Session& native = s.get();
  if (every < 1) throw ArgumentError("every: " + std::to_string(every) + " is not a positive number");
  video::VideoDetectOptions o;
  o.input = path, o.every = every, o.live = live;
  auto* frames = new VideoFrames();
  frames->session = nb::borrow(session);
  frames->run = std::make_unique<VideoRun>();
  VideoRun* run = frames->run.get();
  run->start(native, std::move(o));
  s.stop_video = [run] { run->halt(); };
  return nb::cast(frames, nb::rv_policy::take_ownership);
}

void bind_video(nb::module_& m) {
  nb::class_<VideoFrames>(m, "VideoFrames",
                          "The frames of Session.detect_video as they are detected: iterate for (time in seconds, "
                          "Detection). close() (or leaving the loop) stops the decoder and frees the session.")
      .def("__iter__", [](nb::handle self) { return self; }, nb::sig("def __iter__(self) -> VideoFrames"))
      .def("__next__", &VideoFrames::next, nb::sig("def __next__(self) -> tuple[float, Detection]"))
      .def("close", &VideoFrames::close, "Stops the run (the decoder and detector threads) and frees the session.")
      .def("__enter__", [](nb::handle self) { return self; }, nb::sig("def __enter__(self) -> VideoFrames"))
      .def("__exit__", [](VideoFrames& f, nb::args) { f.close(); })
      .def_prop_ro("running", [](const VideoFrames& f) { return f.run != nullptr; },
                   "True until the frames ran out, the run failed or close() was called.")
      .def_prop_ro("stats", [](const VideoFrames& f) -> std::optional<nb::dict> {
        if (!f.result) return std::nullopt;
        nb::dict d;
        d["decoded"] = f.result->decoded, d["detected"] = f.result->detected, d["skipped"] = f.result->skipped;
        d["dropped"] = f.result->dropped, d["seconds"] = f.result->seconds;
        return d;
      },
         "Once the frames ran out: decoded, detected, skipped (every), dropped (live: to keep up with the source's\n"
         "clock) frames and the run's wall seconds; None before, or after a failed or stopped run.");
}

}  // namespace pixood::py
