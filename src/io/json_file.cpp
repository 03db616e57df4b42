#include "io/json_file.h"

#include <fstream>

#include "io/regular_file.h"

namespace pixood {

nlohmann::json read_json_or_null(const std::filesystem::path& path) {
  if (!file_stamp(path.string())) return nullptr;  // missing, or a FIFO / device that would block the read
  std::ifstream f(path);
  if (!f) return nullptr;
  try {
    return nlohmann::json::parse(f);
  } catch (const std::exception&) {
    return nullptr;
  }
}

}  // namespace pixood
