// libFuzzer target: decode_image on arbitrary bytes (only pixood::Error may escape), then to_rgb + PNG round trip.
#include <cstdint>
#include <cstdlib>

#include "pixood/error.h"
#include "pixood/image.h"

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
