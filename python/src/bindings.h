// Shared by the binding's files: the bad-argument exception (pixood.ArgumentError) and the submodules' binders.
#pragma once
#include <nanobind/nanobind.h>

#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "pixood/error.h"
#include "pixood/model.h"
#include "pixood/session.h"

namespace pixood::py {

// A bad argument detected by the binding or the library's option parsing: pixood.ArgumentError (a ValueError).
struct ArgumentError : std::invalid_argument {
  explicit ArgumentError(const std::string& what) : std::invalid_argument(what) {}
};

// Parses the options the way the CLI does; a bad value is an ArgumentError with the library's message.
template <typename F>
auto parsed(F&& parse) {
  try {
    return parse();
  } catch (const Error& e) {
    throw ArgumentError(e.what());
  }
}

// A closeable handle: calls after close() raise ArgumentError naming the object.
template <typename T>
struct Handle {
  std::optional<T> value;
  const char* what;
  T& get() {
    if (!value) throw ArgumentError(std::string("this ") + what + " is closed");
    return *value;
  }
};

struct PySession {
  Handle<Session> s{std::nullopt, "session"};
  // Set while a detect_video / detect_mcap iteration uses the session in its thread (stream_run.h).
  std::function<void()> stop_stream;
  std::string stream_name;
  // The session for a call from Python: not while an iteration runs it in its thread.
  Session& get() {
    if (stop_stream)
      throw ArgumentError("this session is running " + stream_name + "; finish or break that loop first");
    return s.get();
  }
  void close() {
    if (stop_stream) stop_stream();
    s.value.reset();
  }
};

struct PyDetection {
  std::shared_ptr<Detection> d;
};

struct PyModel {
  Handle<Model> m{std::nullopt, "model"};
};

void bind_metrics(nanobind::module_& m);
void bind_video(nanobind::module_& m);
// Session.detect_video(path, every, live): a VideoFrames iterator of (time in seconds, Detection).
nanobind::object detect_video(nanobind::handle session, const std::string& path, int every, bool live);
void bind_mcap(nanobind::module_& m);
// Session.detect_mcap(path, topic, start, end, every, live, keep_going): a McapFrames iterator of (log time in ns,
// topic, Detection).
nanobind::object detect_mcap(nanobind::handle session, const std::string& path, const nanobind::object& topic,
                             const nanobind::object& start, const nanobind::object& end, int every, bool live,
                             bool keep_going);
void bind_tools(nanobind::module_& m);

}  // namespace pixood::py
