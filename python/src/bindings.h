// Shared by the binding's files: the bad-argument exception (pixood.ArgumentError) and the submodules' binders.
#pragma once
#include <nanobind/nanobind.h>

#include <optional>
#include <stdexcept>
#include <string>

#include "pixood/model.h"
#include "pixood/session.h"

namespace pixood::py {

// A bad argument detected by the binding or the library's option parsing: pixood.ArgumentError (a ValueError).
struct ArgumentError : std::invalid_argument {
  explicit ArgumentError(const std::string& what) : std::invalid_argument(what) {}
};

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
};

struct PyModel {
  Handle<Model> m{std::nullopt, "model"};
};

void bind_metrics(nanobind::module_& m);
void bind_tools(nanobind::module_& m);

}  // namespace pixood::py
