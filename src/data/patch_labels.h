// Patch labels for fitting (docs/algorithm.md#training): nearest resize of a label map to the input size, then a
// majority vote per p×p patch.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

namespace pixood {

// PyTorch F.interpolate(mode="nearest") on a [height, width] map: src = min(floor(dst · (in/out)), in − 1), the
// scale and the product in float. Returns [out_height, out_width].
std::vector<uint8_t> resize_labels_nearest(std::span<const uint8_t> labels, int height, int width, int out_height,
                                           int out_width);

// Majority vote per p×p patch of a [height, width] map: every value (the ignore value 255 included, which thus
// keeps a mostly-ignored patch ignored) gets its fraction of the patch's pixels, as float average pooling does;
// the arg-max value wins, the lowest value on ties (torch.max); a winner whose fraction is below `threshold`
// (compared in float, as a float tensor against a Python scalar) becomes 255. The grid is floor(height / p) ×
// floor(width / p) (a convolution of stride p: the remainder rows and columns are dropped). Returns [h, w].
std::vector<uint8_t> patch_labels(std::span<const uint8_t> labels, int height, int width, int patch,
                                  float threshold = 0.9f);

// resize_labels_nearest to (input_height, input_width), then patch_labels.
std::vector<uint8_t> patch_labels_at_input(std::span<const uint8_t> labels, int height, int width, int input_height,
                                           int input_width, int patch, float threshold = 0.9f);

}  // namespace pixood
