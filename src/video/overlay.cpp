#include "video/overlay.h"

#include "core/check.h"
#include "io/visualize.h"

namespace pixood::video {

void overlay_frame(std::span<const uint8_t> rgb, std::span<const float> anomaly, float threshold,
                   std::vector<uint8_t>& out) {
  PIXOOD_CHECK(rgb.size() == anomaly.size() * 3, "overlay: {} RGB bytes for {} scores", rgb.size(), anomaly.size());
  out.resize(rgb.size());
  for (size_t i = 0; i < anomaly.size(); ++i) {
    if (anomaly[i] >= threshold) {
      const Rgb c = hot_color(anomaly[i], threshold);
      for (size_t k = 0; k < 3; ++k) out[3 * i + k] = c[k];
    } else {
      for (size_t k = 0; k < 3; ++k) out[3 * i + k] = static_cast<uint8_t>(rgb[3 * i + k] * 3 / 5);
    }
  }
}

}  // namespace pixood::video
