// A JSON file read for a resume or cache check: its value, or null when it is missing or not valid JSON (the
// caller then redoes the work instead of failing).
#pragma once
#include <filesystem>
#include <nlohmann/json.hpp>

namespace pixood {

nlohmann::json read_json_or_null(const std::filesystem::path& path);

}  // namespace pixood
