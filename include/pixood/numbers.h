// The one parse of a number a user typed: command-line options, environment overrides, lists in options. Strict
// (the whole text, decimal only: no sign '+', no spaces, no hex or octal, integers without fraction or exponent)
// and bounded (the range given, never wider than the target type's): a value is never wrapped, truncated or
// reinterpreted. Errors are pixood::Error naming `what` and the range, e.g. "--threads: 100000 is outside 0..64".
#pragma once
#include <concepts>
#include <cstdint>
#include <limits>
#include <string_view>

namespace pixood {

// Instantiated for int, int64_t, uint32_t, uint64_t, float and double. Floating values must be finite.
template <class T>
T parse_number(std::string_view text, std::string_view what, T lo = std::numeric_limits<T>::lowest(),
               T hi = std::numeric_limits<T>::max());

// The same check and message for a value that arrives already typed (a Python argument, an option struct).
void check_in_range(int64_t value, std::string_view what, int64_t lo, int64_t hi);
void check_in_range(double value, std::string_view what, double lo, double hi);
template <std::integral I>
void check_in_range(I value, std::string_view what, int64_t lo, int64_t hi) {
  check_in_range(static_cast<int64_t>(value), what, lo, hi);
}

}  // namespace pixood
