// The host preprocess kernel (HostBackend::preprocess, and preprocess in stages/preprocess.cpp).
#include "backend/host_preprocess.h"

#include <algorithm>
#include <cstdint>

#include "core/thread_pool.h"

namespace pixood {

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

}  // namespace pixood
