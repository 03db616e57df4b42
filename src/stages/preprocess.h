// Input stage (pixood.md §1): the network input size from the resolution label, and resize + ImageNet normalise.
#pragma once
#include <array>
#include <memory>
#include <span>
#include <string_view>

#include "core/tensor.h"
#include "pixood/image.h"
#include "stages/resample.h"

namespace pixood {

// How the sides are rounded to the patch size p.
//  Paper:    both sides rounded down to a multiple of p (label 640, p 14, 2048×1024 → 630×308).
//  Original: the long side is the label itself, which must be a multiple of p (the original asserts it).
enum class Rounding { Paper, Original };
// "paper" | "original"; throws naming the valid names.
Rounding parse_rounding(std::string_view name);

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

// The arithmetic of preprocess() and of the frame path: `image` (RGB8 converted to float into `staging`, [3, H, W]; float planes read in
// place) resized by `resize` (null: copied) into out [3, h, w], then (x − mean) / std per channel. The host
// backends' preprocess kernel.
void preprocess_into(const ImageView& image, Resampler* resize, const std::array<float, 3>& mean,
                     const std::array<float, 3>& std, float* staging, float* out);

// [3, size.height, size.width] f32: bilinear antialiased resize (torch interpolate, align_corners=False; skipped
// when the size is unchanged, where torch copies too), then (x − mean) / std per channel.
Tensor preprocess(const Image& image, InputSize size, const std::array<float, 3>& mean = kImagenetMean,
                  const std::array<float, 3>& std = kImagenetStd);

// A backbone's ImageNet-normalised input for `image` at resolution `label` (target_size with `rounding`, then
// preprocess): what `pixood features` and Backbone::features feed the backbone.
struct NetworkInput {
  InputSize size;
  Tensor tensor;  // [3, size.height, size.width] f32
};
NetworkInput network_input(const Image& image, int label, int patch, std::string_view rounding);

}  // namespace pixood
