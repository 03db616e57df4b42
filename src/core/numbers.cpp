// Strict, bounded parsing of user-typed numbers (include/pixood/numbers.h).
#include "pixood/numbers.h"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <type_traits>

#include "core/check.h"

namespace pixood {

namespace {

template <class T>
std::string show(T v) {
  if constexpr (std::is_floating_point_v<T>) return fmt::format("{:g}", v);
  return std::to_string(v);
}

// "--threads: 100000 is outside 0..64"; "--size: 0 is below 1" when the top is the type's maximum (a 20-digit
// bound says nothing).
[[noreturn]] void fail_range(std::string_view what, const std::string& value, const std::string& lo,
                             const std::string& hi, bool open_top) {
  if (open_top) fail("{}: {} is below {}", what, value, lo);
  fail("{}: {} is outside {}..{}", what, value, lo, hi);
}

// The text as typed, for a message: printable ASCII, at most 40 characters.
std::string quoted(std::string_view text, size_t max = 40) {
  std::string out;
  for (char c : text.substr(0, max)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
  return text.size() > max ? out + "..." : out;
}
// A whole list, as typed (lists are longer than numbers).
std::string printable(std::string_view text) { return quoted(text, 400); }

[[noreturn]] void not_a_number(std::string_view text, std::string_view what, bool integer) {
  fail("{}: '{}' is not {}", what, quoted(text), integer ? "an integer" : "a number");
}

bool all_digits(std::string_view s) {
  if (s.empty()) return false;
  for (char c : s)
    if (c < '0' || c > '9') return false;
  return true;
}

}  // namespace

template <class T>
T parse_number(std::string_view text, std::string_view what, T lo, T hi) {
  const auto outside = [&](const std::string& shown) -> T {
    fail_range(what, shown, show(lo), show(hi), hi == std::numeric_limits<T>::max());
  };
  const char* begin = text.data();
  const char* end = text.data() + text.size();
  T v{};
  if constexpr (std::is_integral_v<T>) {
    const bool negative = !text.empty() && text.front() == '-';
    if (!all_digits(negative ? text.substr(1) : text)) not_a_number(text, what, true);
    if (std::is_unsigned_v<T> && negative) {
      return outside(quoted(text));
    }
    const auto [p, ec] = std::from_chars(begin, end, v);
    if (ec == std::errc::result_out_of_range) {
      if (hi == std::numeric_limits<T>::max() && !negative)
        fail("{}: {} is too large (at most {})", what, quoted(text), show(hi));
      return outside(quoted(text));
    }
    if (ec != std::errc() || p != end) not_a_number(text, what, true);
  } else {
    // from_chars takes "inf", "nan" and hex floats only on request; a leading '+' or space it refuses itself.
    const auto [p, ec] = std::from_chars(begin, end, v, std::chars_format::general);
    if (text.empty() || (ec != std::errc() && ec != std::errc::result_out_of_range) || p != end)
      not_a_number(text, what, false);
    if (ec == std::errc::result_out_of_range)
      fail("{}: {} over- or underflows a {}-bit float", what, quoted(text), 8 * sizeof(T));
    if (!std::isfinite(v)) fail("{}: {} is not a finite number", what, quoted(text));
  }
  if (v < lo || v > hi) outside(show(v));
  return v;
}

template int parse_number<int>(std::string_view, std::string_view, int, int);
template int64_t parse_number<int64_t>(std::string_view, std::string_view, int64_t, int64_t);
template uint32_t parse_number<uint32_t>(std::string_view, std::string_view, uint32_t, uint32_t);
template uint64_t parse_number<uint64_t>(std::string_view, std::string_view, uint64_t, uint64_t);
template float parse_number<float>(std::string_view, std::string_view, float, float);
template double parse_number<double>(std::string_view, std::string_view, double, double);

std::vector<std::string> split_list(std::string_view text, std::string_view what) {
  PIXOOD_CHECK(!text.empty(), "{}: an empty list", what);
  std::vector<std::string> out;
  size_t pos = 0;
  while (true) {
    const size_t comma = std::min(text.find(',', pos), text.size());
    std::string_view item = text.substr(pos, comma - pos);
    item.remove_prefix(std::min(item.find_first_not_of(' '), item.size()));
    item.remove_suffix(item.size() - std::min(item.find_last_not_of(' ') + 1, item.size()));
    PIXOOD_CHECK(!item.empty(), "{}: an empty item in the list '{}'", what, printable(text));
    out.emplace_back(item);
    if (comma == text.size()) break;
    pos = comma + 1;
  }
  return out;
}

template <class T>
std::vector<T> parse_number_list(std::string_view text, std::string_view what, T lo, T hi) {
  std::vector<T> out;
  for (const std::string& item : split_list(text, what)) {
    try {
      out.push_back(parse_number<T>(item, what, lo, hi));
    } catch (const Error& e) {
      fail("{} (in the comma-separated list '{}')", e.what(), printable(text));
    }
  }
  return out;
}

template std::vector<int> parse_number_list<int>(std::string_view, std::string_view, int, int);
template std::vector<int64_t> parse_number_list<int64_t>(std::string_view, std::string_view, int64_t, int64_t);
template std::vector<double> parse_number_list<double>(std::string_view, std::string_view, double, double);

void check_in_range(int64_t value, std::string_view what, int64_t lo, int64_t hi) {
  if (value < lo || value > hi)
    fail_range(what, show(value), show(lo), show(hi), hi == std::numeric_limits<int64_t>::max());
}

void check_in_range(double value, std::string_view what, double lo, double hi) {
  if (!std::isfinite(value)) fail("{}: {} is not a finite number", what, show(value));
  if (value < lo || value > hi)
    fail_range(what, show(value), show(lo), show(hi), hi == std::numeric_limits<double>::max());
}

}  // namespace pixood
