// Input sizing and normalisation of docs/algorithm.md#input.
#include "stages/preprocess.h"

#include "core/check.h"

namespace pixood {

Tensor preprocess(const Image& image, InputSize size, const std::array<float, 3>& mean,
                  const std::array<float, 3>& std) {
  const size_t pixels = static_cast<size_t>(image.width) * static_cast<size_t>(image.height);
  PIXOOD_CHECK(image.width > 0 && image.height > 0 && image.planes.size() == 3 * pixels,
               "preprocess: image {}x{} holds {} values, expected 3 planes", image.width, image.height,
               image.planes.size());
  PIXOOD_CHECK(size.height > 0 && size.width > 0, "preprocess: target size {}x{}", size.height, size.width);
  std::unique_ptr<Resampler> resize;  // null when the size is unchanged
  if (size.height != image.height || size.width != image.width)
    resize = std::make_unique<Resampler>(ResampleMode::BilinearAA, PlanarDims{3, image.height, image.width},
                                         size.height, size.width);
  Tensor out = Tensor::zeros(DType::F32, {3, size.height, size.width});  // [3, H, W] f32
  preprocess_into(ImageView(image), resize.get(), mean, std, nullptr, out.mutable_data_as<float>());
  return out;
}

NetworkInput network_input(const Image& image, int label, int patch, Rounding rounding) {
  NetworkInput in;
  in.size = target_size(image.height, image.width, label, patch, rounding);
  in.tensor = preprocess(image, in.size, kImagenetMean, kImagenetStd);
  return in;
}

}  // namespace pixood
