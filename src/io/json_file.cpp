// Bounded, strict JSON reading.
#include "io/json_file.h"

#include <set>
#include <vector>

#include "core/check.h"
#include "core/limits.h"
#include "io/regular_file.h"

namespace pixood {

using nlohmann::json;

json parse_json(std::string_view text, const std::string& what, int max_depth) {
  const uint64_t depth_limit = max_depth > 0 ? static_cast<uint64_t>(max_depth) : limit_value(Limit::JsonDepth);
  std::vector<std::set<std::string>> open_objects;
  auto check_event = [&](int depth, json::parse_event_t event, json& parsed) {
    if (static_cast<uint64_t>(depth) > depth_limit) {
      if (max_depth > 0) fail("{}: JSON nests deeper than {} levels", what, max_depth);
      fail("{}: JSON nests deeper than {} levels ({})", what, depth_limit, limit_note(Limit::JsonDepth));
    }
    if (event == json::parse_event_t::object_start) {
      open_objects.emplace_back();
    } else if (event == json::parse_event_t::object_end) {
      open_objects.pop_back();
    } else if (event == json::parse_event_t::key) {
      const auto& key = parsed.get_ref<const std::string&>();
      PIXOOD_CHECK(open_objects.back().insert(key).second, "{}: duplicate key '{}' (a key may appear once per object)", what,
                   key);
    }
    return true;
  };
  try {
    return json::parse(text.begin(), text.end(), check_event);
  } catch (const json::exception& e) {
    fail("{}: not valid JSON ({})", what, e.what());
  }
}

json read_json_file(const std::filesystem::path& path, const std::string& what) {
  const std::vector<uint8_t> bytes = read_regular_file(path.string(), what, limit_value(Limit::HeaderBytes));
  return parse_json(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()),
                    what + " '" + path.string() + "'");
}

json read_json_or_null(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return nullptr;
  try {
    return read_json_file(path, "file");
  } catch (const Error&) {
    return nullptr;
  }
}

}  // namespace pixood
