// Nearest label resize and majority-vote patch labels (rows in parallel in the pool, core/thread_pool.h).
#include "data/patch_labels.h"

#include <array>
#include <cmath>

#include "core/check.h"
#include "core/thread_pool.h"

namespace pixood {
namespace {

std::vector<int> nearest_index(int in, int out) {
  std::vector<int> idx(static_cast<size_t>(out));
  const float scale = static_cast<float>(in) / static_cast<float>(out);
  for (int o = 0; o < out; ++o) {
    idx[static_cast<size_t>(o)] = std::min(static_cast<int>(std::floor(static_cast<float>(o) * scale)), in - 1);
  }
  return idx;
}

void check_map(std::span<const uint8_t> labels, int height, int width, const char* what) {
  PIXOOD_CHECK(height > 0 && width > 0, "{}: empty label map ({}x{})", what, width, height);
  PIXOOD_CHECK(labels.size() == static_cast<size_t>(height) * static_cast<size_t>(width),
               "{}: {} labels for a {}x{} map", what, labels.size(), width, height);
}

}  // namespace

std::vector<uint8_t> resize_labels_nearest(std::span<const uint8_t> labels, int height, int width, int out_height,
                                           int out_width) {
  check_map(labels, height, width, "resize_labels_nearest");
  PIXOOD_CHECK(out_height > 0 && out_width > 0, "resize_labels_nearest: bad output size {}x{}", out_width, out_height);
  const std::vector<int> rows = nearest_index(height, out_height), cols = nearest_index(width, out_width);
  std::vector<uint8_t> out(static_cast<size_t>(out_height) * static_cast<size_t>(out_width));
  parallel_blocks(out_height, block_size_for(out_height, 16), [&](int64_t y0, int64_t y1) {
    for (int64_t y = y0; y < y1; ++y) {
      const uint8_t* src = labels.data() + static_cast<size_t>(rows[static_cast<size_t>(y)]) * static_cast<size_t>(width);
      uint8_t* dst = out.data() + static_cast<size_t>(y) * static_cast<size_t>(out_width);
      for (int x = 0; x < out_width; ++x) dst[x] = src[cols[static_cast<size_t>(x)]];
    }
  });
  return out;
}

std::vector<uint8_t> patch_labels(std::span<const uint8_t> labels, int height, int width, int patch, float threshold) {
  check_map(labels, height, width, "patch_labels");
  PIXOOD_CHECK(patch > 0, "patch_labels: bad patch size {}", patch);
  const int gh = height / patch, gw = width / patch;
  PIXOOD_CHECK(gh > 0 && gw > 0, "patch_labels: a {}x{} map holds no {}x{} patch", width, height, patch, patch);
  const float area = static_cast<float>(patch) * static_cast<float>(patch);
  std::vector<uint8_t> out(static_cast<size_t>(gh) * static_cast<size_t>(gw));
  parallel_for(gh, [&](int64_t r) {
    const int py = static_cast<int>(r);
    std::array<int, 256> count{};
    for (int px = 0; px < gw; ++px) {
      count.fill(0);
      for (int y = py * patch; y < (py + 1) * patch; ++y) {
        const uint8_t* row = labels.data() + static_cast<size_t>(y) * static_cast<size_t>(width);
        for (int x = px * patch; x < (px + 1) * patch; ++x) ++count[row[x]];
      }
      int best = 0;
      for (int v = 1; v < 256; ++v) {
        if (count[static_cast<size_t>(v)] > count[static_cast<size_t>(best)]) best = v;
      }
      // Average pooling of the one-hot map: an exact integer sum divided by the patch area, in float.
      const float fraction = static_cast<float>(count[static_cast<size_t>(best)]) / area;
      out[static_cast<size_t>(py) * static_cast<size_t>(gw) + static_cast<size_t>(px)] =
          fraction < threshold ? uint8_t{255} : static_cast<uint8_t>(best);
    }
  });
  return out;
}

std::vector<uint8_t> patch_labels_at_input(std::span<const uint8_t> labels, int height, int width, int input_height,
                                           int input_width, int patch, float threshold) {
  const std::vector<uint8_t> resized = resize_labels_nearest(labels, height, width, input_height, input_width);
  return patch_labels(resized, input_height, input_width, patch, threshold);
}

}  // namespace pixood
