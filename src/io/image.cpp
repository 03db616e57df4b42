// Image entry points: format sniffing, file reading and writing, conversion to planar float RGB.
#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <fstream>

#include "core/check.h"
#include "core/limits.h"
#include "io/atomic_file.h"
#include "io/image_codecs.h"
#include "io/regular_file.h"

namespace pixood {

ImageFormat sniff_image_format(std::span<const uint8_t> bytes, std::string_view* detail) {
  using namespace std::string_view_literals;
  auto starts = [&](std::string_view magic, size_t at = 0) {
    return bytes.size() >= at + magic.size() && std::memcmp(bytes.data() + at, magic.data(), magic.size()) == 0;
  };
  if (detail) *detail = {};
  if (starts("\x89PNG\r\n\x1a\n")) return ImageFormat::Png;
  if (starts("\xff\xd8\xff")) return ImageFormat::Jpeg;
  std::string_view other;
  if (starts("GIF87a") || starts("GIF89a")) other = "GIF";
  else if (starts("BM")) other = "BMP";
  else if (starts("II*\0"sv) || starts("MM\0*"sv)) other = "TIFF";
  else if (starts("RIFF") && starts("WEBP", 8)) other = "WebP";
  else if (starts("\x93NUMPY")) other = "NumPy .npy";
  if (detail) *detail = other;
  return ImageFormat::Unknown;
}

void check_image_size(int64_t width, int64_t height, const std::string& what) {
  if (width <= 0 || height <= 0) fail("{}: zero-size image ({}x{})", what, width, height);
  // Each side fits an int (the decoders' and RawImage's type) whatever the limit is raised to.
  const uint64_t max = std::min<uint64_t>(limit_value(Limit::ImagePixels), uint64_t{1} << 40);
  const auto w = static_cast<uint64_t>(width), h = static_cast<uint64_t>(height);
  // Sides below 2^32 (all a PNG or JPEG header can state) multiply within uint64; in int64 4294967295² wrapped
  // (reported as -8589934591 pixels).
  const bool small = w < (uint64_t{1} << 32) && h < (uint64_t{1} << 32);
  if (w > max || h > max || width > INT32_MAX || height > INT32_MAX || !small || w * h > max)
    fail("{}: image too large ({}x{} = {} pixels; {})", what, width, height,
         small ? std::to_string(w * h) : fmt::format("{:.4g}", static_cast<double>(w) * static_cast<double>(h)),
         limit_note(Limit::ImagePixels));
}

}  // namespace pixood

namespace pixood {

RawImage decode_image(std::span<const uint8_t> bytes, const std::string& name_for_errors) {
  if (bytes.empty()) fail("{}: empty file, not an image", name_for_errors);
  std::string_view detail;
  switch (sniff_image_format(bytes, &detail)) {
    case ImageFormat::Png:
      return decode_png(bytes, name_for_errors);
    case ImageFormat::Jpeg:
      return decode_jpeg(bytes, name_for_errors);
    case ImageFormat::Unknown:
      break;
  }
  if (!detail.empty()) fail("{}: unsupported image format {} (PNG and JPEG are supported)", name_for_errors, detail);
  fail("{}: unsupported image format (not PNG or JPEG)", name_for_errors);
}

RawImage read_image(const std::string& path) {
  // A FIFO or a device would block the read forever; a folder is no image. The file is bounded by what the pixel
  // limit can need (16-bit RGBA, stored uncompressed, plus room for metadata), so that a huge file (an 8 GB sparse
  // file named .png) is refused before it is read into memory.
  const uint64_t max_bytes = std::min<uint64_t>(limit_value(Limit::ImagePixels), uint64_t{1} << 40) * 8 + (64u << 20);
  if (const std::optional<FileStamp> st = file_stamp(path); st && st->bytes > max_bytes)
    fail("image '{}' is {} bytes, more than an image within the pixel limit can need ({} bytes; {})", path,
         st->bytes, max_bytes, limit_note(Limit::ImagePixels));
  return decode_image(read_regular_file(path, "image", max_bytes), path);
}

Image to_rgb(const RawImage& raw) {
  PIXOOD_CHECK(raw.channels >= 1 && raw.channels <= 4, "to_rgb: {} channels (1 to 4 supported)", raw.channels);
  PIXOOD_CHECK(raw.bit_depth == 8 || raw.bit_depth == 16, "to_rgb: bit depth {}", raw.bit_depth);
  check_image_size(raw.width, raw.height, "to_rgb");
  const size_t pixels = static_cast<size_t>(raw.width) * static_cast<size_t>(raw.height);
  const auto channels = static_cast<size_t>(raw.channels);
  PIXOOD_CHECK(raw.samples.size() == pixels * channels, "to_rgb: {} samples for a {}x{}x{} image",
               raw.samples.size(), raw.width, raw.height, raw.channels);
  Image img;
  img.width = raw.width;
  img.height = raw.height;
  img.planes.resize(3 * pixels);
  // Division, not a reciprocal multiply: torchvision's to_tensor divides by 255.
  const float max_value = raw.bit_depth == 8 ? 255.0f : 65535.0f;
  const bool gray = raw.channels <= 2;
  for (size_t c = 0; c < 3; ++c) {
    const size_t src = gray ? 0 : c;
    float* dst = img.planes.data() + c * pixels;
    for (size_t i = 0; i < pixels; ++i) dst[i] = static_cast<float>(raw.samples[i * channels + src]) / max_value;
  }
  return img;
}

Image load_rgb(const std::string& path) { return to_rgb(read_image(path)); }

void write_png(const std::string& path, const RawImage& image) {
  const std::vector<uint8_t> bytes = encode_png(image);
  // Temp file + rename: a run killed mid-write never leaves a truncated PNG under the final name.
  write_file_atomic(path, std::as_bytes(std::span(bytes)));
}

void write_png_rgb8(const std::string& path, int width, int height, std::span<const uint8_t> rgb) {
  PIXOOD_CHECK(width > 0 && height > 0, "write_png_rgb8 {}: zero-size image ({}x{})", path, width, height);
  PIXOOD_CHECK(rgb.size() == static_cast<size_t>(width) * static_cast<size_t>(height) * 3,
               "write_png_rgb8 {}: {} bytes for a {}x{} RGB image", path, rgb.size(), width, height);
  RawImage raw;
  raw.width = width;
  raw.height = height;
  raw.channels = 3;
  raw.bit_depth = 8;
  raw.samples.assign(rgb.begin(), rgb.end());
  write_png(path, raw);
}

}  // namespace pixood
