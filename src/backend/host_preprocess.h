// The host backends' preprocess kernel: RGB8 → float planes, resize, (x − mean) / std.
#pragma once
#include <array>

#include "backend/resample.h"
#include "pixood/image.h"

namespace pixood {

// `image` (RGB8 converted to float into `staging`, [3, H, W]; float planes read in place) resized by `resize`
// (null: copied) into out [3, h, w], then (x − mean) / std per channel. Also the arithmetic of
// preprocess (stages/preprocess.h).
void preprocess_into(const ImageView& image, Resampler* resize, const std::array<float, 3>& mean,
                     const std::array<float, 3>& std, float* staging, float* out);

}  // namespace pixood
