// Internal entry points of the image codecs behind pixood/image.h: format sniffing, PNG and JPEG.
#pragma once
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include "pixood/image.h"

namespace pixood {

enum class ImageFormat { Png, Jpeg, Unknown };

// From the first bytes. `detail` names a recognised but unsupported format ("GIF", "TIFF", ...) or is empty.
ImageFormat sniff_image_format(std::span<const uint8_t> bytes, std::string_view* detail = nullptr);

RawImage decode_png(std::span<const uint8_t> bytes, const std::string& name);
RawImage decode_jpeg(std::span<const uint8_t> bytes, const std::string& name);

// Throws unless 0 < width, height and width·height <= the image pixel limit (core/limits.h); `what` names the file.
void check_image_size(int64_t width, int64_t height, const std::string& what);

}  // namespace pixood
