// Images: PNG/JPEG decoding to exact integer samples, conversion to planar float RGB, and PNG writing.
#pragma once
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace pixood {

// Decoded samples exactly as stored. One uint16 per sample whatever the depth, so label maps keep their exact
// integer values and 8- and 16-bit images share one layout (a 2048×1024 RGB frame is 12 MB).
struct RawImage {
  int width = 0;
  int height = 0;
  int channels = 0;   // 1 gray, 2 gray+alpha, 3 RGB, 4 RGBA
  int bit_depth = 8;  // 8 or 16: samples lie in [0, 2^bit_depth − 1]
  std::vector<uint16_t> samples;  // [height, width, channels], interleaved, row-major

  uint16_t at(int y, int x, int c) const {
    return samples[(static_cast<size_t>(y) * static_cast<size_t>(width) + static_cast<size_t>(x)) *
                       static_cast<size_t>(channels) + static_cast<size_t>(c)];
  }
};

// Decodes a PNG or a JPEG, told apart by content (never by extension). Errors name `name_for_errors`.
// PNG: 1/2/4/8/16-bit gray, gray+alpha, RGB, RGBA; palette images are expanded to RGB (RGBA when they carry a
// tRNS chunk); 1/2/4-bit gray is scaled to 8 bits (as Pillow's "L" mode does); 16-bit samples stay 16-bit;
// gAMA/sRGB/iCCP are ignored (samples as stored); tRNS of gray/RGB images is ignored; Adam7 is de-interlaced.
// JPEG: gray stays 1 channel, colour comes out as 8-bit RGB (libjpeg-turbo defaults: islow IDCT, fancy
// upsampling); CMYK is rejected; EXIF orientation is not applied (neither does Pillow's open()).
// Truncated or corrupt data, unsupported formats, zero sizes and images of more pixels than
// the limit (64 Mi pixels; environment variable PIXOOD_MAX_IMAGE_PIXELS, docs/security.md) throw pixood::Error,
// checked from the header before the pixels are allocated.
RawImage decode_image(std::span<const uint8_t> bytes, const std::string& name_for_errors);
RawImage read_image(const std::string& path);

// RGB, float in [0, 1], planar [3, height, width].
struct Image {
  int width = 0;
  int height = 0;
  std::vector<float> planes;  // [3, height, width] f32
};

// A borrowed view of an RGB image in one of the layouts the API accepts, without a copy.
enum class PixelFormat {
  RGB8,        // 8-bit RGB, interleaved [height, width, 3], rows `row_stride` bytes apart (≥ 3·width)
  PlanarF32,   // float in [0, 1], planar [3, height, width], contiguous
};

struct ImageView {
  int width = 0;
  int height = 0;
  PixelFormat format = PixelFormat::PlanarF32;
  const void* data = nullptr;
  int64_t row_stride = 0;  // RGB8: bytes from one row to the next (0 = 3·width)

  ImageView() = default;
  ImageView(const Image& image);  // NOLINT(google-explicit-constructor): an Image is a planar view of itself
  static ImageView rgb8(const uint8_t* data, int width, int height, int64_t row_stride = 0);
  static ImageView planar(const float* data, int width, int height);
  int64_t stride() const { return row_stride > 0 ? row_stride : 3 * static_cast<int64_t>(width); }
};

// value / (2^bit_depth − 1) in float; gray is replicated into R, G and B; alpha is dropped without compositing,
// which is what Pillow's convert("RGB") does for RGBA and LA. (For 16-bit images Pillow would first reduce or
// clip to 8 bits; this keeps the full precision.)
Image to_rgb(const RawImage& raw);
// read_image + to_rgb.
Image load_rgb(const std::string& path);

// PNG encoding of 8- or 16-bit, 1–4 channel images (no interlace, no ancillary chunks).
std::vector<uint8_t> encode_png(const RawImage& image);
void write_png(const std::string& path, const RawImage& image);
// 8-bit RGB, interleaved [height, width, 3].
void write_png_rgb8(const std::string& path, int width, int height, std::span<const uint8_t> rgb);

}  // namespace pixood
