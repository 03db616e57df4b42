#include "io/json_file.h"

#include <fstream>

namespace pixood {

nlohmann::json read_json_or_null(const std::filesystem::path& path) {
  std::ifstream f(path);
  if (!f) return nullptr;
  try {
    return nlohmann::json::parse(f);
  } catch (const std::exception&) {
    return nullptr;
  }
}

}  // namespace pixood
