// PIXOOD_CHECK: internal invariant checks that throw pixood::Error with a formatted message.
#pragma once
#include <fmt/format.h>

#include "pixood/error.h"

namespace pixood {

template <class... Args>
[[noreturn]] void fail(fmt::format_string<Args...> f, Args&&... args) {
  throw Error(fmt::format(f, std::forward<Args>(args)...));
}

}  // namespace pixood

#define PIXOOD_CHECK(cond, ...)        \
  do {                                 \
    if (!(cond)) ::pixood::fail(__VA_ARGS__); \
  } while (0)
