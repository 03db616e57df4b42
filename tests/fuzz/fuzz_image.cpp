// libFuzzer target: decode_image on arbitrary bytes (only pixood::Error may escape), then to_rgb + PNG round trip.
#include <cstdint>
#include <cstdlib>

#include "pixood/error.h"
#include "pixood/image.h"

// The pixel limit is lowered from 64 Mi to 64 Ki (unless PIXOOD_MAX_IMAGE_PIXELS is set): the refusal path is the
// same at any limit, and headers that compress a 64 Mi-pixel image into a few bytes otherwise spend the fuzzer's
// time on instrumented per-pixel loops (a tenth of the executions per second or less) rather than on the parsers.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  setenv("PIXOOD_MAX_IMAGE_PIXELS", "65536", 0);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  pixood::RawImage img;
  try {
    img = pixood::decode_image({data, size}, "fuzz input");
  } catch (const pixood::Error&) {
    return 0;
  }
  const pixood::Image rgb = pixood::to_rgb(img);
  if (rgb.planes.size() != 3 * img.samples.size() / static_cast<size_t>(img.channels)) std::abort();
  if (static_cast<int64_t>(img.width) * img.height <= (1 << 16)) {
    const std::vector<uint8_t> png = pixood::encode_png(img);
    const pixood::RawImage back = pixood::decode_image(png, "round trip");
    if (back.samples != img.samples || back.width != img.width || back.channels != img.channels ||
        back.bit_depth != img.bit_depth)
      std::abort();
  }
  return 0;
}
