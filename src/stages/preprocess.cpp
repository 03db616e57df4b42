// Input sizing and normalisation of pixood.md §1.
#include "stages/preprocess.h"

#include <algorithm>
#include <cmath>

#include "core/check.h"
#include "core/limits.h"
#include "core/thread_pool.h"
#include "stages/resample.h"

namespace pixood {

Rounding parse_rounding(std::string_view name) {
  if (name == "paper") return Rounding::Paper;
  if (name == "original") return Rounding::Original;
  fail("rounding: '{}' is neither paper nor original", name);
}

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
               "than one {}-pixel patch (its sides are too unequal; crop it or use a larger --size)",
               width, height, label, tall ? short_out : long_out, tall ? long_out : short_out, patch);
  const int l = static_cast<int>(long_out), s = static_cast<int>(short_out);
  const uint64_t pixels = static_cast<uint64_t>(l) * static_cast<uint64_t>(s);
  PIXOOD_CHECK(within_limit(Limit::ImagePixels, pixels),
               "input size: a {}x{} (width x height) image at resolution label {} would be resized to {}x{} = {} "
               "pixels ({}): use a smaller label",
               width, height, label, tall ? s : l, tall ? l : s, pixels, limit_note(Limit::ImagePixels));
  return tall ? InputSize{l, s} : InputSize{s, l};
}

void preprocess_into(const ImageView& image, Resampler* resize, const std::array<float, 3>& mean,
                     const std::array<float, 3>& std, float* staging, float* out) {
  const size_t pixels = static_cast<size_t>(image.width) * static_cast<size_t>(image.height);
  const float* planes = static_cast<const float*>(image.data);
  if (image.format == PixelFormat::RGB8) {
    // Division, not a reciprocal multiply: torchvision's to_tensor divides by 255 (and so does to_rgb).
    const auto* rgb = static_cast<const uint8_t*>(image.data);
    const int64_t stride = image.stride();
    // Blocks of rows of about 64 K pixels (one block, inline, for small images).
    const int64_t block = std::max<int64_t>(1, 65536 / image.width);
    parallel_blocks(image.height, block, [&](int64_t y0, int64_t y1) {
      for (int64_t y = y0; y < y1; ++y) {
        const uint8_t* row = rgb + y * stride;
        float* dst = staging + static_cast<size_t>(y) * static_cast<size_t>(image.width);
        for (int x = 0; x < image.width; ++x)
          for (size_t c = 0; c < 3; ++c) dst[c * pixels + static_cast<size_t>(x)] = static_cast<float>(row[3 * x + static_cast<int>(c)]) / 255.0f;
      }
    });
    planes = staging;
  }
  const PlanarDims o = resize ? resize->output() : PlanarDims{3, image.height, image.width};
  const size_t n = 3 * static_cast<size_t>(o.height) * static_cast<size_t>(o.width);
  if (resize) {
    resize->run({planes, 3 * pixels}, {out, n});
  } else {
    std::copy(planes, planes + n, out);
  }
  const size_t plane = n / 3;
  for (size_t c = 0; c < 3; ++c) {
    const float m = mean[c], s = std[c];
    float* p = out + c * plane;
    for (size_t i = 0; i < plane; ++i) p[i] = (p[i] - m) / s;
  }
}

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

NetworkInput network_input(const Image& image, int label, int patch, std::string_view rounding) {
  NetworkInput in;
  in.size = target_size(image.height, image.width, label, patch, parse_rounding(rounding));
  in.tensor = preprocess(image, in.size, kImagenetMean, kImagenetStd);
  return in;
}

}  // namespace pixood
