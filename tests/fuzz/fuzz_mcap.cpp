// libFuzzer target: the MCAP reader on arbitrary bytes — summary, index, scan, every message of every channel, the
// image topics' messages decoded — strict and with keep_going. Only pixood::Error may escape.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "core/warn.h"
#include "pixood/error.h"
#include "robotlog/log_topics.h"
#include "robotlog/mcap_reader.h"
#include "robotlog/ros_image.h"

// As fuzz_image: the pixel limit lowered to 64 Ki (the refusal path is the same at any limit), and the chunk size
// limit (core/limits.h's tensor bytes) to 64 MiB, under the 2 GB RSS limit of scripts/run_fuzzers.sh.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  setenv("PIXOOD_MAX_IMAGE_PIXELS", "65536", 0);
  setenv("PIXOOD_MAX_TENSOR_BYTES", "67108864", 0);
  pixood::set_warning_sink([](const std::string&) {});
  return 0;
}

namespace {

void read_all(std::span<const std::byte> bytes, bool keep_going) {
  using namespace pixood::robotlog;
  McapReader r(bytes, nullptr, "fuzz.mcap", {keep_going});
  std::map<uint16_t, RosImageKind> images;
  for (const ImageTopic& t : image_topics(r))
    for (uint16_t c : t.channels) images[c] = t.kind;
  McapSelection s;
  for (const auto& [id, c] : r.channels()) s.channels.insert(id);
  r.select(s);
  McapMessage m;
  volatile uint8_t sink = 0;
  while (r.next(m)) {
    for (std::byte b : m.data) sink = sink ^ static_cast<uint8_t>(b);
    const auto it = images.find(m.channel_id);
    if (it == images.end()) continue;
    try {
      const RosImage img = decode_ros_image(it->second, m.data, "message");
      if (img.image.samples.size() != static_cast<size_t>(img.image.width) * static_cast<size_t>(img.image.height) *
                                          static_cast<size_t>(img.image.channels))
        std::abort();
    } catch (const pixood::Error&) {
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::span<const std::byte> bytes(reinterpret_cast<const std::byte*>(data), size);
  for (const bool keep_going : {false, true}) {
    try {
      read_all(bytes, keep_going);
    } catch (const pixood::Error&) {
    }
  }
  return 0;
}
