// Nearest label resizing and the per-patch majority vote.
#include "fit/patch_vote.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "core/check.h"

namespace pixood {

std::vector<uint8_t> resize_labels_nearest(const uint8_t* labels, int height, int width, int out_h, int out_w) {
  PIXOOD_CHECK(height > 0 && width > 0 && out_h > 0 && out_w > 0, "label resize: {}x{} -> {}x{}", width, height,
               out_w, out_h);
  const auto source = [](int in, int out) {
    std::vector<int> idx(static_cast<size_t>(out));
    const float scale = static_cast<float>(in) / static_cast<float>(out);
    for (int o = 0; o < out; ++o)
      idx[static_cast<size_t>(o)] =
          in == out ? o : std::min(static_cast<int>(std::floor(static_cast<float>(o) * scale)), in - 1);
    return idx;
  };
  const std::vector<int> rows = source(height, out_h), cols = source(width, out_w);
  std::vector<uint8_t> out(static_cast<size_t>(out_h) * static_cast<size_t>(out_w));
  for (int y = 0; y < out_h; ++y) {
    const uint8_t* src = labels + static_cast<size_t>(rows[static_cast<size_t>(y)]) * static_cast<size_t>(width);
    uint8_t* dst = out.data() + static_cast<size_t>(y) * static_cast<size_t>(out_w);
    for (int x = 0; x < out_w; ++x) dst[x] = src[cols[static_cast<size_t>(x)]];
  }
  return out;
}

std::vector<uint8_t> patch_majority_labels(const uint8_t* labels, int height, int width, int patch,
                                           double min_fraction) {
  PIXOOD_CHECK(patch > 0 && height >= patch && width >= patch, "patch labels: {}x{} map, patch {}", width, height,
               patch);
  const int gh = height / patch, gw = width / patch;
  std::vector<uint8_t> out(static_cast<size_t>(gh) * static_cast<size_t>(gw));
  const double cell = static_cast<double>(patch) * patch;
#pragma omp parallel for schedule(static)
  for (int py = 0; py < gh; ++py) {
    std::array<int, 256> counts{};
    for (int px = 0; px < gw; ++px) {
      counts.fill(0);
      for (int y = py * patch; y < (py + 1) * patch; ++y) {
        const uint8_t* row = labels + static_cast<size_t>(y) * static_cast<size_t>(width);
        for (int x = px * patch; x < (px + 1) * patch; ++x) ++counts[row[x]];
      }
      int best = 0;
      for (int v = 1; v < 256; ++v)
        if (counts[static_cast<size_t>(v)] > counts[static_cast<size_t>(best)]) best = v;
      const double fraction = counts[static_cast<size_t>(best)] / cell;
      out[static_cast<size_t>(py) * static_cast<size_t>(gw) + static_cast<size_t>(px)] =
          fraction < min_fraction ? uint8_t{255} : static_cast<uint8_t>(best);
    }
  }
  return out;
}

}  // namespace pixood
