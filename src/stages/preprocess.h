// Input stage (docs/algorithm.md#input): the network input size from the resolution label, resize + ImageNet normalise.
#pragma once
#include <array>
#include <memory>
#include <span>
#include <string_view>

#include "backend/host_preprocess.h"
#include "backend/resample.h"
#include "core/tensor.h"
#include "model/input_size.h"
#include "pixood/image.h"

namespace pixood {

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
NetworkInput network_input(const Image& image, int label, int patch, Rounding rounding);

}  // namespace pixood
