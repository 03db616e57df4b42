// Limits with environment overrides.
#include "core/limits.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <thread>

#include "core/check.h"
#include "pixood/numbers.h"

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
// A JSON nesting of 64 is far beyond any settings file (the model's is 4 deep); nlohmann parses iteratively but
// copies, compares and prints recursively, so 200 000 levels overflow the stack.
constexpr std::array<LimitInfo, 5> kLimits = {{
    {"PIXOOD_MAX_IMAGE_PIXELS", "pixels", uint64_t{1} << 26},
    {"PIXOOD_MAX_TENSOR_BYTES", "bytes", uint64_t{8} << 30},
    {"PIXOOD_MAX_HEADER_BYTES", "bytes", uint64_t{100'000'000}},
    {"PIXOOD_MAX_RANK", "dimensions", 64},
    {"PIXOOD_MAX_JSON_DEPTH", "levels", 64},
}};

const LimitInfo& info(Limit l) { return kLimits[static_cast<size_t>(l)]; }

}  // namespace

uint64_t limit_default(Limit l) { return info(l).value; }
std::string_view limit_env(Limit l) { return info(l).env; }
std::string_view limit_unit(Limit l) { return info(l).unit; }

uint64_t limit_value(Limit l) {
  const char* text = std::getenv(info(l).env);
  if (text == nullptr || *text == '\0') return info(l).value;
  return parse_number<uint64_t>(text, info(l).env, 1);
}

int thread_limit() {
  const unsigned hw = std::thread::hardware_concurrency();
  return static_cast<int>(std::max<unsigned>(64, 4 * std::max(1u, hw)));
}

void check_thread_count(int64_t threads, std::string_view what) {
  const int limit = thread_limit();
  if (threads >= 0 && threads <= limit) return;
  fail("{}: {} is outside 0..{} (0 = the default; at most 4 per hardware thread of this machine, at least 64)", what,
       threads, limit);
}

std::string limit_note(Limit l) {
  return fmt::format("the limit is {} {}; set {} to raise it", limit_value(l), info(l).unit, info(l).env);
}

}  // namespace pixood
