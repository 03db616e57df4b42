// Warnings: deduplicated, so an evaluation that opens one model for many runs says it once.
#include "core/warn.h"

#include <fmt/format.h>

#include <cstdio>
#include <mutex>
#include <set>

namespace pixood {

namespace {

std::mutex& mutex() {
  static std::mutex m;
  return m;
}
WarningSink& sink() {
  static WarningSink s;
  return s;
}
std::set<std::string>& given() {
  static std::set<std::string> g;
  return g;
}

}  // namespace

void warn(const std::string& message) {
  std::lock_guard<std::mutex> lock(mutex());
  if (!given().insert(message).second) return;
  if (sink()) {
    sink()(message);
  } else {
    fmt::print(stderr, "warning: {}\n", message);
    std::fflush(stderr);
  }
}

WarningSink set_warning_sink(WarningSink s) {
  std::lock_guard<std::mutex> lock(mutex());
  given().clear();
  WarningSink old = std::move(sink());
  sink() = std::move(s);
  return old;
}

}  // namespace pixood
