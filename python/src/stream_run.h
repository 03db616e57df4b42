// A library run that detects frame after frame (video::detect_video, robotlog::detect_mcap) in a thread of its own,
// handed to a Python iterator through a short queue: Session.detect_video and Session.detect_mcap. The thread never
// touches Python; the iterator waits for it with the GIL released, and stopping the iterator (break, close, del)
// stops the run and joins the thread, whose library call joins its own reader.
#pragma once
#include <nanobind/nanobind.h>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "bindings.h"

namespace pixood::py {

struct Stopped {};  // thrown from a run's frame callback to end a run the consumer left

// Item: what one frame hands to Python (built in the run's thread); Result: the run's summary.
template <class Item, class Result>
struct StreamRun {
  std::mutex m;
  std::condition_variable cv;
  std::deque<Item> ready;  // at most kAhead items wait for Python
  bool done = false, stop = false;
  std::exception_ptr error;
  Result result;
  std::thread thread;
  static constexpr size_t kAhead = 2;

  // Runs `body(*this)` in the thread; body calls push() per frame and returns the Result.
  void start(std::function<Result(StreamRun&)> body) {
    thread = std::thread([this, body = std::move(body)] {
      try {
        result = body(*this);
      } catch (const Stopped&) {
      } catch (...) {
        error = std::current_exception();
      }
      std::lock_guard lock(m);
      done = true;
      cv.notify_all();
    });
  }
  // From the run's thread: waits for room; throws Stopped once the consumer has left.
  void push(Item item) {
    std::unique_lock lock(m);
    cv.wait(lock, [&] { return stop || ready.size() < kAhead; });
    if (stop) throw Stopped{};
    ready.push_back(std::move(item));
    cv.notify_all();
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

// The Python iterator over a StreamRun: __next__ gives to_python(item); the session is busy until the run ends.
template <class Item, class Result>
struct StreamFrames {
  nanobind::object session;  // keeps the PySession alive while the thread uses it
  std::unique_ptr<StreamRun<Item, Result>> run;
  std::optional<Result> result;  // once the frames ran out
  std::function<nanobind::object(Item&&)> to_python;

  // Starts the run on the session (which it marks busy, naming `what`).
  StreamFrames(nanobind::handle s, const char* what, std::function<Result(Session&, StreamRun<Item, Result>&)> body)
      : session(nanobind::borrow(s)), run(std::make_unique<StreamRun<Item, Result>>()) {
    PySession& ps = py_session();
    Session& native = ps.get();
    StreamRun<Item, Result>* r = run.get();
    r->start([&native, body = std::move(body)](StreamRun<Item, Result>& self) { return body(native, self); });
    ps.stop_stream = [r] { r->halt(); };
    ps.stream_name = what;
  }
  PySession& py_session() { return nanobind::cast<PySession&>(session); }
  // Stops the run (if any) and frees the session for other calls.
  void close() {
    if (!run) return;
    {
      nanobind::gil_scoped_release release;
      run->halt();
    }
    finish();
  }
  void finish() {
    py_session().stop_stream = nullptr;
    run.reset();
  }
  ~StreamFrames() {
    if (run) run->halt();  // the GIL is held here; the thread never needs it
    if (run && session.is_valid()) py_session().stop_stream = nullptr;
  }

  nanobind::object next() {
    if (!run) throw nanobind::stop_iteration();
    for (;;) {
      std::optional<Item> item;
      bool ended = false;
      {
        nanobind::gil_scoped_release release;
        std::unique_lock lock(run->m);
        if (run->cv.wait_for(lock, std::chrono::milliseconds(100),
                             [&] { return run->done || !run->ready.empty(); })) {
          if (!run->ready.empty()) {
            item = std::move(run->ready.front());
            run->ready.pop_front();
            run->cv.notify_all();
          } else {
            ended = true;
          }
        }
      }
      if (item) return to_python(std::move(*item));
      if (ended) {
        if (run->thread.joinable()) run->thread.join();
        std::exception_ptr error = run->error;
        if (!error) result = run->result;
        finish();
        if (error) std::rethrow_exception(error);  // pixood.Error, after the good frames
        throw nanobind::stop_iteration();
      }
      if (PyErr_CheckSignals() != 0) throw nanobind::python_error();  // Ctrl-C while waiting
    }
  }
};

// The iterator protocol, close() and the context manager of a StreamFrames class; the signatures are literals
// ("def __iter__(self) -> VideoFrames", ...): nanobind keeps the pointers.
template <class Frames>
void bind_stream_protocol(nanobind::class_<Frames>& c, const char* iter_sig, const char* next_sig,
                          const char* enter_sig) {
  namespace nb = nanobind;
  c.def("__iter__", [](nb::handle self) { return self; }, nb::sig(iter_sig))
      .def("__next__", &Frames::next, nb::sig(next_sig))
      .def("close", &Frames::close, "Stops the run (its reader and detector threads) and frees the session.")
      .def("__enter__", [](nb::handle self) { return self; }, nb::sig(enter_sig))
      .def("__exit__", [](Frames& f, nb::args) { f.close(); })
      .def_prop_ro("running", [](const Frames& f) { return f.run != nullptr; },
                   "True until the frames ran out, the run failed or close() was called.");
}

}  // namespace pixood::py
