// Size limits that every parser checks before it allocates: what a file may declare (image pixels, tensor bytes,
// header bytes, array ranks). Each has a default and an environment variable that raises (or lowers) it, named in
// every message that refuses a file for it (docs/security.md).
#pragma once
#include <cstdint>
#include <string>
#include <string_view>

namespace pixood {

enum class Limit : uint8_t {
  ImagePixels,  // width × height of a decoded image (PNG, JPEG)
  TensorBytes,  // bytes of one tensor / array / checkpoint storage (safetensors, .npy, .pth)
  HeaderBytes,  // a file's header or metadata (safetensors JSON, .npy dict, .pth data.pkl)
  Rank,         // dimensions of one tensor / array
  JsonDepth,    // nesting of a JSON text pixood reads (model settings, config.json, class files, run state)
};

// The limit in force: the environment variable's value when set (a positive integer; anything else is an Error
// naming the variable), else the default.
uint64_t limit_value(Limit limit);
uint64_t limit_default(Limit limit);
std::string_view limit_env(Limit limit);  // PIXOOD_MAX_IMAGE_PIXELS, ...
std::string_view limit_unit(Limit limit);  // "pixels", "bytes", "dimensions"
// "the limit is 67108864 pixels; set PIXOOD_MAX_IMAGE_PIXELS to raise it", for messages.
std::string limit_note(Limit limit);
// True when value <= the limit.
inline bool within_limit(Limit limit, uint64_t value) { return value <= limit_value(limit); }

// The most threads one call may ask for: 4 per hardware thread, at least 64 (OpenMP builds a team of every thread
// asked for: 100 000 of them exhaust the process). check_thread_count throws "<what>: N is outside 0..limit (...)".
int thread_limit();
void check_thread_count(int64_t threads, std::string_view what);

}  // namespace pixood
