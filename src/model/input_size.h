// The network input's size and normalisation constants: what a model file's resolution label, rounding, mean and
// std mean (plain data and arithmetic, no image work; the resize + normalise is stages/preprocess.h).
#pragma once
#include <array>
#include <string_view>

#include "pixood/options.h"

namespace pixood {

// Rounding (paper | original) and parse_rounding: include/pixood/options.h.

struct InputSize {
  int height = 0;
  int width = 0;
  bool operator==(const InputSize&) const = default;
};

// Long side → label; short side = p·floor((short / (long / label)) / p), in double as Python computes it.
// Throws for a label or patch <= 0, for Original with label % patch != 0, and when a side ends below one patch.
// Refuses a label over kMaxResolutionLabel and a network input of more pixels than the image limit
// (Limit::ImagePixels, PIXOOD_MAX_IMAGE_PIXELS): a label is a size option like any other.
inline constexpr int kMaxResolutionLabel = 32768;
InputSize target_size(int height, int width, int label, int patch, Rounding rounding);

inline constexpr std::array<float, 3> kImagenetMean = {0.485f, 0.456f, 0.406f};
inline constexpr std::array<float, 3> kImagenetStd = {0.229f, 0.224f, 0.225f};

}  // namespace pixood
