// libFuzzer target: the CDR decoder of sensor_msgs/msg/Image (first byte 0) and CompressedImage (otherwise) on
// arbitrary bytes, then to_rgb. Only pixood::Error may escape.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "pixood/error.h"
#include "pixood/image.h"
#include "robotlog/ros_image.h"

// The pixel limit lowered to 64 Ki, as in fuzz_image.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  setenv("PIXOOD_MAX_IMAGE_PIXELS", "65536", 0);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  using namespace pixood::robotlog;
  const RosImageKind kind = data[0] == 0 ? RosImageKind::Image : RosImageKind::Compressed;
  const std::span<const std::byte> cdr(reinterpret_cast<const std::byte*>(data + 1), size - 1);
  try {
    const RosImage img = decode_ros_image(kind, cdr, "fuzz message");
    const pixood::Image rgb = pixood::to_rgb(img.image);
    if (rgb.planes.size() != 3 * static_cast<size_t>(img.image.width) * static_cast<size_t>(img.image.height))
      std::abort();
  } catch (const pixood::Error&) {
  }
  return 0;
}
