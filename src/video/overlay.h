// The picture of one video frame for --video-out: the same picture as pixood detect's NAME.overlay.png
// (io/visualize.h anomaly_overlay: the frame darkened, the scoring region's line, painted scores, the footer with
// the colour bar and what the score is over), so a video is as readable as the image overlays.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "io/visualize.h"
#include "pixood/session.h"

namespace pixood::video {

// The overlay of frame `rgb` [height, width, 3] with detection `d` (made with class maps, for the scoring region;
// without them the region is left out) as 8-bit RGB bytes; its size is overlay_size's.
void overlay_frame(std::span<const uint8_t> rgb, int width, int height, const Detection& d, int num_classes,
                   const OverlayCaption& caption, std::vector<uint8_t>& out, int* out_width, int* out_height);

// The size of overlay_frame's pictures for frames of this size (the footer below, at least 480 px wide).
void overlay_size(int width, int height, const OverlayCaption& caption, int* out_width, int* out_height);

}  // namespace pixood::video
