#include "video/overlay.h"

#include "core/check.h"

namespace pixood::video {

namespace {

void to_bytes(const RawImage& pic, std::vector<uint8_t>& out) {
  out.resize(pic.samples.size());
  for (size_t i = 0; i < out.size(); ++i) out[i] = static_cast<uint8_t>(pic.samples[i]);
}

}  // namespace

void overlay_frame(std::span<const uint8_t> rgb, int width, int height, const Detection& d, int num_classes,
                   const OverlayCaption& caption, std::vector<uint8_t>& out, int* out_width, int* out_height) {
  PIXOOD_CHECK(d.width == width && d.height == height, "overlay: a {}x{} detection of a {}x{} frame", d.width,
               d.height, width, height);
  std::vector<uint8_t> region;
  if (d.class_map.size() == d.anomaly.size())
    region = scoring_region(width, height, d.class_map, d.classes, num_classes);
  const RawImage pic = anomaly_overlay_rgb8(rgb, width, height, d.anomaly, region, caption);
  to_bytes(pic, out);
  *out_width = pic.width;
  *out_height = pic.height;
}

void overlay_size(int width, int height, const OverlayCaption& caption, int* out_width, int* out_height) {
  // The footer's height depends on the width and the caption only: a blank frame has the size of every frame.
  const size_t n = static_cast<size_t>(width) * static_cast<size_t>(height);
  const std::vector<uint8_t> rgb(3 * n, 0), region(n, 1);
  const std::vector<float> anomaly(n, 0.0f);
  const RawImage pic = anomaly_overlay_rgb8(rgb, width, height, anomaly, region, caption);
  *out_width = pic.width;
  *out_height = pic.height;
}

}  // namespace pixood::video
