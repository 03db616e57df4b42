// Input sizing and normalisation of pixood.md §1.
#include "stages/preprocess.h"

#include "core/check.h"

namespace pixood {

Preprocessor::Preprocessor(int in_height, int in_width, InputSize size, const std::array<float, 3>& mean,
                           const std::array<float, 3>& std)
    : in_h_(in_height), in_w_(in_width), size_(size), mean_(mean), std_(std) {
  PIXOOD_CHECK(in_height > 0 && in_width > 0, "preprocess: image size {}x{}", in_width, in_height);
  PIXOOD_CHECK(size.height > 0 && size.width > 0, "preprocess: target size {}x{}", size.height, size.width);
  if (size.height != in_height || size.width != in_width) {
    resize_ = std::make_unique<Resampler>(ResampleMode::BilinearAA, PlanarDims{3, in_height, in_width}, size.height,
                                          size.width);
  }
}

void Preprocessor::run(const Image& image, std::span<float> out) {
  const size_t pixels = static_cast<size_t>(in_w_) * static_cast<size_t>(in_h_);
  PIXOOD_CHECK(image.width == in_w_ && image.height == in_h_ && image.planes.size() == 3 * pixels,
               "preprocess: image {}x{} with {} values, expected {}x{} with 3 planes", image.width, image.height,
               image.planes.size(), in_w_, in_h_);
  const size_t n = 3 * static_cast<size_t>(size_.height) * static_cast<size_t>(size_.width);
  PIXOOD_CHECK(out.size() == n, "preprocess: output buffer holds {} values, expected {}", out.size(), n);
  preprocess_into(ImageView(image), resize_.get(), mean_, std_, nullptr, out.data());
}

Tensor preprocess(const Image& image, InputSize size, const std::array<float, 3>& mean,
                  const std::array<float, 3>& std) {
  const size_t pixels = static_cast<size_t>(image.width) * static_cast<size_t>(image.height);
  PIXOOD_CHECK(image.width > 0 && image.height > 0 && image.planes.size() == 3 * pixels,
               "preprocess: image {}x{} holds {} values, expected 3 planes", image.width, image.height,
               image.planes.size());
  Tensor out = Tensor::zeros(DType::F32, {3, size.height, size.width});  // [3, H, W] f32
  Preprocessor(image.height, image.width, size, mean, std)
      .run(image, {out.mutable_data_as<float>(), static_cast<size_t>(out.numel())});
  return out;
}

NetworkInput network_input(const Image& image, int label, int patch, std::string_view rounding) {
  NetworkInput in;
  in.size = target_size(image.height, image.width, label, patch, parse_rounding(rounding));
  in.tensor = preprocess(image, in.size, kImagenetMean, kImagenetStd);
  return in;
}

}  // namespace pixood
