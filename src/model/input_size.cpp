// The input sizing rule: resolution label and patch rounding → the network input's height and width.
#include "model/input_size.h"

#include <cmath>
#include <cstdint>

#include "core/check.h"
#include "core/limits.h"

namespace pixood {

InputSize target_size(int height, int width, int label, int patch, Rounding rounding) {
  PIXOOD_CHECK(height > 0 && width > 0, "input size: image is {}x{} (height x width)", height, width);
  PIXOOD_CHECK(patch > 0, "input size: patch size must be positive, got {}", patch);
  PIXOOD_CHECK(label > 0 && label <= kMaxResolutionLabel, "input size: resolution label {} is outside 1..{}", label,
               kMaxResolutionLabel);
  PIXOOD_CHECK(rounding != Rounding::Original || label % patch == 0,
               "input size: resolution label {} is not a multiple of the patch size {} (the original rounding "
               "requires it; the paper rounding does not)",
               label, patch);
  const bool tall = height > width;
  const double long_side = tall ? height : width, short_side = tall ? width : height;
  const double p = patch;
  const double short_out = p * std::floor((short_side / (long_side / label)) / p);
  const double long_out = rounding == Rounding::Paper ? p * std::floor(label / p) : label;
  // Width x height, as image tools print sizes.
  PIXOOD_CHECK(short_out >= p && long_out >= p,
               "input size: a {}x{} (width x height) image at resolution label {} would be resized to {}x{}, smaller "
               "than one {}-pixel patch (its sides are too unequal; crop it or use a larger option label)",
               width, height, label, tall ? short_out : long_out, tall ? long_out : short_out, patch);
  const int l = static_cast<int>(long_out), s = static_cast<int>(short_out);
  const uint64_t pixels = static_cast<uint64_t>(l) * static_cast<uint64_t>(s);
  PIXOOD_CHECK(within_limit(Limit::ImagePixels, pixels),
               "input size: a {}x{} (width x height) image at resolution label {} would be resized to {}x{} = {} "
               "pixels ({}): use a smaller label",
               width, height, label, tall ? s : l, tall ? l : s, pixels, limit_note(Limit::ImagePixels));
  return tall ? InputSize{l, s} : InputSize{s, l};
}

}  // namespace pixood
