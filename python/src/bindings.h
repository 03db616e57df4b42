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
  std::function<void()> stop_video;  // set while a detect_video iteration uses the session (video_ext.cpp)
  // The session for a call from Python: not while a video iteration runs it in its thread.
  Session& get() {
    if (stop_video) throw ArgumentError("this session is running detect_video; finish or break that loop first");
    return s.get();
  }
  void close() {
    if (stop_video) stop_video();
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
void bind_tools(nanobind::module_& m);

}  // namespace pixood::py
