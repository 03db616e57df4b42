// Overlays, heatmaps and class palettes.
#include "io/visualize.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "core/check.h"

namespace pixood {

namespace {

// Cityscapes' 19 train-id colours (road, sidewalk, building, ..., bicycle).
constexpr std::array<std::array<uint8_t, 3>, 19> kCityscapes = {{
    {128, 64, 128}, {244, 35, 232}, {70, 70, 70},   {102, 102, 156}, {190, 153, 153}, {153, 153, 153}, {250, 170, 30},
    {220, 220, 0},  {107, 142, 35}, {152, 251, 152}, {70, 130, 180}, {220, 20, 60},   {255, 0, 0},     {0, 0, 142},
    {0, 0, 70},     {0, 60, 100},   {0, 80, 100},    {0, 0, 230},    {119, 11, 32}}};

std::array<uint8_t, 3> color_of(int id) {
  if (id < static_cast<int>(kCityscapes.size())) return kCityscapes[static_cast<size_t>(id)];
  const double h = std::fmod(id * 0.618033988749895, 1.0) * 6.0;  // golden-ratio hues
  const int i = static_cast<int>(h);
  const double f = h - i;
  const uint8_t v = 220, p = 60, q = static_cast<uint8_t>(220 - 160 * f), t = static_cast<uint8_t>(60 + 160 * f);
  switch (i) {
    case 0: return {v, t, p};
    case 1: return {q, v, p};
    case 2: return {p, v, t};
    case 3: return {p, q, v};
    case 4: return {t, p, v};
    default: return {v, p, q};
  }
}

RawImage rgb8(int width, int height) {
  RawImage r;
  r.width = width;
  r.height = height;
  r.channels = 3;
  r.bit_depth = 8;
  r.samples.resize(static_cast<size_t>(width) * height * 3);
  return r;
}

}  // namespace

RawImage anomaly_overlay(const Image& image, std::span<const float> anomaly, float threshold) {
  const size_t n = static_cast<size_t>(image.width) * image.height;
  PIXOOD_CHECK(anomaly.size() == n && image.planes.size() == 3 * n, "overlay: the anomaly map is {} values for a {}x{} image",
               anomaly.size(), image.width, image.height);
  RawImage r = rgb8(image.width, image.height);
  for (size_t i = 0; i < n; ++i) {
    const bool hot = anomaly[i] > threshold;
    for (size_t c = 0; c < 3; ++c) {
      const float v = std::clamp(image.planes[c * n + i], 0.0f, 1.0f) * 0.5f;
      const float red = c == 0 ? 1.0f : 0.0f;
      const float out = hot ? 0.3f * v + 0.7f * red : v;
      r.samples[i * 3 + c] = static_cast<uint16_t>(std::lround(out * 255.0f));
    }
  }
  return r;
}

RawImage anomaly_heatmap(int width, int height, std::span<const float> anomaly) {
  PIXOOD_CHECK(anomaly.size() == static_cast<size_t>(width) * height, "heatmap: {} values for {}x{}", anomaly.size(),
               width, height);
  RawImage r;
  r.width = width;
  r.height = height;
  r.channels = 1;
  r.bit_depth = 8;
  r.samples.resize(anomaly.size());
  for (size_t i = 0; i < anomaly.size(); ++i) {
    r.samples[i] = static_cast<uint16_t>(std::lround(std::clamp(anomaly[i], 0.0f, 1.0f) * 255.0f));
  }
  return r;
}

RawImage class_colors(int width, int height, std::span<const uint8_t> class_map) {
  PIXOOD_CHECK(class_map.size() == static_cast<size_t>(width) * height, "class map: {} values for {}x{}",
               class_map.size(), width, height);
  RawImage r = rgb8(width, height);
  for (size_t i = 0; i < class_map.size(); ++i) {
    const auto c = color_of(class_map[i]);
    for (size_t k = 0; k < 3; ++k) r.samples[i * 3 + k] = c[k];
  }
  return r;
}

}  // namespace pixood
