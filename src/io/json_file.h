// The one way pixood reads JSON it did not just write (model settings, config.json beside a checkpoint, class
// files, run and eval state, export manifests): nesting bounded, duplicate keys refused, files read only when
// regular and of bounded size. nlohmann parses iteratively but copies, compares and prints recursively, so an
// unbounded nesting (a settings string 200 000 levels deep) would overflow the stack later, far from the parse.
#pragma once
#include <array>
#include <cmath>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "core/check.h"

namespace pixood {

// Parses `text`. Errors (pixood::Error) begin with `what`: not valid JSON (nlohmann's reason), nesting deeper than
// `max_depth` (0 = the limit Limit::JsonDepth, PIXOOD_MAX_JSON_DEPTH), or a key twice in one object.
nlohmann::json parse_json(std::string_view text, const std::string& what, int max_depth = 0);
// A JSON file: a regular file (never a FIFO or a folder) of at most Limit::HeaderBytes bytes, then parse_json.
nlohmann::json read_json_file(const std::filesystem::path& path, const std::string& what);
// For a resume or cache check: read_json_file's value, or null when the file is missing or unreadable or not valid
// (the caller then redoes the work instead of failing).
nlohmann::json read_json_or_null(const std::filesystem::path& path);

// A JSON value as T, checked (nlohmann's get<int>() turns 2^40 into 0, 1.5 into 1 and 1e300 into a float Inf
// without a word): integral T takes only an integer within T's range, floating T only a finite number within its
// range, bool only true/false, std::string only a string, std::vector / std::array each element so (an array of
// exactly N for std::array). Errors: "<what> holds <value>, not <kind>" / "... outside lo..hi".
template <class T>
T json_as(const nlohmann::json& v, const std::string& what) {
  const auto shown = [&] {
    std::string d = v.dump();
    return d.size() > 60 ? d.substr(0, 60) + "..." : d;
  };
  if constexpr (std::is_same_v<T, bool>) {
    PIXOOD_CHECK(v.is_boolean(), "{} holds {}, not true or false", what, shown());
    return v.get<bool>();
  } else if constexpr (std::is_integral_v<T>) {
    PIXOOD_CHECK(v.is_number_integer(), "{} holds {}, not an integer", what, shown());
    using L = std::numeric_limits<T>;
    const bool negative = !v.is_number_unsigned() && v.get<int64_t>() < 0;
    const bool fits = negative ? L::is_signed && v.get<int64_t>() >= static_cast<int64_t>(L::min())
                               : v.get<uint64_t>() <= static_cast<uint64_t>(L::max());
    PIXOOD_CHECK(fits, "{} holds {}, outside {}..{}", what, shown(), +L::min(), +L::max());
    return negative ? static_cast<T>(v.get<int64_t>()) : static_cast<T>(v.get<uint64_t>());
  } else if constexpr (std::is_floating_point_v<T>) {
    PIXOOD_CHECK(v.is_number(), "{} holds {}, not a number", what, shown());
    const double d = v.get<double>();
    PIXOOD_CHECK(std::isfinite(d) && std::fabs(d) <= static_cast<double>(std::numeric_limits<T>::max()),
                 "{} holds {}, not a finite {}-bit float", what, shown(), 8 * sizeof(T));
    return static_cast<T>(d);
  } else if constexpr (std::is_same_v<T, std::string>) {
    PIXOOD_CHECK(v.is_string(), "{} holds {}, not a string", what, shown());
    return v.get<std::string>();
  } else {
    PIXOOD_CHECK(v.is_array(), "{} holds {}, not a list", what, shown());
    T out{};
    if constexpr (requires { out.push_back(typename T::value_type{}); }) {
      for (size_t i = 0; i < v.size(); ++i)
        out.push_back(json_as<typename T::value_type>(v[i], what + "[" + std::to_string(i) + "]"));
    } else {
      PIXOOD_CHECK(v.size() == out.size(), "{} holds {}, not a list of {}", what, shown(), out.size());
      for (size_t i = 0; i < out.size(); ++i)
        out[i] = json_as<typename T::value_type>(v[i], what + "[" + std::to_string(i) + "]");
    }
    return out;
  }
}

// j[key] as T (json_as), or `fallback` when the key is absent (a null is no value of T: refused). `what` names the
// object ("m.pixood: backbone"); messages say "<what>.<key> holds ...".
template <class T>
T json_get_or(const nlohmann::json& j, const std::string& key, T fallback, const std::string& what) {
  if (!j.is_object() || !j.contains(key)) return fallback;
  return json_as<T>(j.at(key), what + "." + key);
}

}  // namespace pixood
