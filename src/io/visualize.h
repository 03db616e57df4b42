// Pictures a person can look at: anomaly overlays (the paper's Figure 1 style) and colour-coded class maps.
#pragma once
#include <cstdint>
#include <span>

#include "pixood/image.h"

namespace pixood {

// The image darkened to half brightness, with pixels whose anomaly score exceeds `threshold` painted red (70 %).
RawImage anomaly_overlay(const Image& image, std::span<const float> anomaly, float threshold);
// The anomaly map itself as an 8-bit gray image (0 → black, 1 → white).
RawImage anomaly_heatmap(int width, int height, std::span<const float> anomaly);
// Class ids → RGB: the Cityscapes palette for up to 19 classes, generated distinct colours beyond.
RawImage class_colors(int width, int height, std::span<const uint8_t> class_map);

}  // namespace pixood
