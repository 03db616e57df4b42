// Label maps for training (pixood.md §3, §7): nearest-neighbour resizing to the network input size and the patch
// labels by majority vote. Stand-in until src/data/patch_labels lands on main.
#pragma once
#include <cstdint>
#include <vector>

namespace pixood {

// torch interpolate(mode="nearest") of an [height, width] map: source index min(floor(dst · (in / out)), in − 1),
// the scale in float as PyTorch computes it (torchvision's NEAREST resize of a label tensor).
std::vector<uint8_t> resize_labels_nearest(const uint8_t* labels, int height, int width, int out_h, int out_w);

// Per patch × patch cell: the most frequent value (255 counts as a value, as the original votes over every label
// present; ties go to the smaller value) and its fraction of the cell; fraction < min_fraction → 255.
// [height / patch, width / patch], remainders dropped (average pooling).
std::vector<uint8_t> patch_majority_labels(const uint8_t* labels, int height, int width, int patch,
                                           double min_fraction = 0.9);

}  // namespace pixood
