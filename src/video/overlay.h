// The picture of one video frame for --video-out: the frame darkened, pixels scoring at or above the threshold
// painted (io/visualize.h's hot_color), at the frame's own size (no footer: a video keeps one size).
#pragma once
#include <cstdint>
#include <span>
#include <vector>

namespace pixood::video {

void overlay_frame(std::span<const uint8_t> rgb, std::span<const float> anomaly, float threshold,
                   std::vector<uint8_t>& out);

}  // namespace pixood::video
