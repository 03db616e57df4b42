// Limits with environment overrides.
#include "core/limits.h"

#include <fmt/format.h>

#include <array>
#include <charconv>
#include <cstdlib>
#include <cstring>

#include "core/check.h"

namespace pixood {

namespace {

struct LimitInfo {
  const char* env;
  const char* unit;
  uint64_t value;
};

// Defaults: far above any real input of this project (a 2048×1024 frame is 2 Mpx; ViT-g's largest tensor is
// ~100 MB; a ViT-g safetensors header is ~60 kB), low enough that one file cannot make the process allocate
// tens of gigabytes (a 64 Mpx RGB frame already needs ~1.5 GB through the pipeline).
constexpr std::array<LimitInfo, 4> kLimits = {{
    {"PIXOOD_MAX_IMAGE_PIXELS", "pixels", uint64_t{1} << 26},
    {"PIXOOD_MAX_TENSOR_BYTES", "bytes", uint64_t{8} << 30},
    {"PIXOOD_MAX_HEADER_BYTES", "bytes", uint64_t{100'000'000}},
    {"PIXOOD_MAX_RANK", "dimensions", 64},
}};

const LimitInfo& info(Limit l) { return kLimits[static_cast<size_t>(l)]; }

}  // namespace

uint64_t limit_default(Limit l) { return info(l).value; }
std::string_view limit_env(Limit l) { return info(l).env; }
std::string_view limit_unit(Limit l) { return info(l).unit; }

uint64_t limit_value(Limit l) {
  const char* text = std::getenv(info(l).env);
  if (text == nullptr || *text == '\0') return info(l).value;
  uint64_t v = 0;
  const char* end = text + std::strlen(text);
  const auto [p, ec] = std::from_chars(text, end, v);
  PIXOOD_CHECK(ec == std::errc() && p == end && v > 0, "{}='{}' is not a positive integer", info(l).env, text);
  return v;
}

std::string limit_note(Limit l) {
  return fmt::format("the limit is {} {}; set {} to raise it", limit_value(l), info(l).unit, info(l).env);
}

}  // namespace pixood
