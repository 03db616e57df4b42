// The one parse of a number a user typed: command-line options, environment overrides, lists in options. Strict
// (the whole text, decimal only: no sign '+', no spaces, no hex or octal, integers without fraction or exponent)
// and bounded (the range given, never wider than the target type's): a value is never wrapped, truncated or
// reinterpreted. Errors are pixood::Error naming `what` and the range, e.g. "--threads: 100000 is outside 0..64".
#pragma once
#include <concepts>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "pixood/error.h"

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

// The one split of a comma-separated list a user typed ("road, full", "2,5,8,11"): items in order, each trimmed of
// surrounding spaces; an empty text or an empty item is an Error naming `what` and the list. The CLI and the
// Python module turn list options into typed vectors with it (the library takes the vectors).
std::vector<std::string> split_list(std::string_view text, std::string_view what);

// split_list, then `parse(item)` for each item; an Error from parse is prefixed with `what` and names the list:
// "--scoring: unknown scoring variant 'x' (expected baseline, exact or lut) in the list 'lut,x'".
template <class Parse>
auto parse_list(std::string_view text, std::string_view what, Parse parse) {
  std::vector<decltype(parse(std::string_view{}))> out;
  for (const std::string& item : split_list(text, what)) {
    try {
      out.push_back(parse(std::string_view(item)));
    } catch (const Error& e) {
      throw Error(std::string(what) + ": " + e.what() + " in the list '" + std::string(text) + "'");
    }
  }
  return out;
}

// "2,5,8" → {2, 5, 8}, each item by parse_number within [lo, hi] (errors name `what` and the list).
template <class T>
std::vector<T> parse_number_list(std::string_view text, std::string_view what,
                                 T lo = std::numeric_limits<T>::lowest(), T hi = std::numeric_limits<T>::max());

}  // namespace pixood
