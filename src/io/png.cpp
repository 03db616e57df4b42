// PNG decoding and encoding with libpng; libpng's longjmp errors become pixood::Error, its warnings are dropped.
#include <png.h>

#include <algorithm>
#include <csetjmp>
#include <cstring>

#include "core/check.h"
#include "io/image_codecs.h"

namespace pixood {
namespace {

// What the libpng callbacks share with us. Trivially destructible: longjmp may skip frames that point at it.
struct PngContext {
  const uint8_t* data = nullptr;
  size_t size = 0;
  size_t pos = 0;
  bool truncated = false;
  bool out_of_memory = false;
  std::vector<uint8_t>* sink = nullptr;  // encoding only
  char message[256] = {};
};

[[noreturn]] void on_png_error(png_structp png, png_const_charp msg) {
  auto* ctx = static_cast<PngContext*>(png_get_error_ptr(png));
  if (ctx) std::snprintf(ctx->message, sizeof(ctx->message), "%s", msg ? msg : "unknown libpng error");
  png_longjmp(png, 1);
}

void on_png_warning(png_structp, png_const_charp) {}

void read_bytes(png_structp png, png_bytep out, size_t n) {
  auto* ctx = static_cast<PngContext*>(png_get_io_ptr(png));
  if (n > ctx->size - ctx->pos) {
    ctx->truncated = true;
    png_error(png, "unexpected end of file");
  }
  std::memcpy(out, ctx->data + ctx->pos, n);
  ctx->pos += n;
}

void write_bytes(png_structp png, png_bytep in, size_t n) {
  auto* ctx = static_cast<PngContext*>(png_get_io_ptr(png));
  bool failed = false;
  try {
    ctx->sink->insert(ctx->sink->end(), in, in + n);
  } catch (...) {
    failed = true;
  }
  if (failed) {
    ctx->out_of_memory = true;
    png_error(png, "out of memory");
  }
}

void flush_bytes(png_structp) {}

// Runs `f` (libpng calls only, nothing with a destructor) and reports whether libpng longjmp'ed out of it.
template <class F>
bool png_try(png_structp png, F&& f) {
  if (setjmp(png_jmpbuf(png))) return false;
  f();
  return true;
}

uint32_t be32(const uint8_t* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | uint32_t{p[3]};
}

class ReadGuard {
 public:
  explicit ReadGuard(PngContext* ctx) {
    png_ = png_create_read_struct(PNG_LIBPNG_VER_STRING, ctx, on_png_error, on_png_warning);
    if (png_) info_ = png_create_info_struct(png_);
  }
  ~ReadGuard() { png_destroy_read_struct(&png_, info_ ? &info_ : nullptr, nullptr); }
  ReadGuard(const ReadGuard&) = delete;
  ReadGuard& operator=(const ReadGuard&) = delete;
  png_structp png() const { return png_; }
  png_infop info() const { return info_; }

 private:
  png_structp png_ = nullptr;
  png_infop info_ = nullptr;
};

class WriteGuard {
 public:
  explicit WriteGuard(PngContext* ctx) {
    png_ = png_create_write_struct(PNG_LIBPNG_VER_STRING, ctx, on_png_error, on_png_warning);
    if (png_) info_ = png_create_info_struct(png_);
  }
  ~WriteGuard() { png_destroy_write_struct(&png_, info_ ? &info_ : nullptr); }
  WriteGuard(const WriteGuard&) = delete;
  WriteGuard& operator=(const WriteGuard&) = delete;
  png_structp png() const { return png_; }
  png_infop info() const { return info_; }

 private:
  png_structp png_ = nullptr;
  png_infop info_ = nullptr;
};

[[noreturn]] void fail_png(const PngContext& ctx, const std::string& name) {
  if (ctx.truncated) fail("{}: truncated PNG file (data ends early)", name);
  fail("{}: corrupt PNG: {}", name, ctx.message);
}

}  // namespace

RawImage decode_png(std::span<const uint8_t> bytes, const std::string& name) {
  // Read the IHDR ourselves first: clear messages for bad sizes, and a bound before any large allocation.
  constexpr size_t kIhdrEnd = 8 + 8 + 13;
  if (bytes.size() < kIhdrEnd) fail("{}: truncated PNG file ({} bytes, no complete header)", name, bytes.size());
  if (std::memcmp(bytes.data() + 12, "IHDR", 4) != 0 || be32(bytes.data() + 8) != 13)
    fail("{}: corrupt PNG: the first chunk is not a 13-byte IHDR", name);
  const int64_t width = be32(bytes.data() + 16);
  const int64_t height = be32(bytes.data() + 20);
  check_image_size(width, height, name);
  const int file_depth = bytes[24], file_color = bytes[25];
  const int file_channels = file_color == 0 ? 1 : file_color == 2 ? 3 : file_color == 3 ? 1 : file_color == 4 ? 2 : 4;
  // Deflate expands at most 1032:1, so a file this small cannot hold this many pixels.
  const int64_t raw_bytes = height * ((width * file_channels * std::clamp(file_depth, 1, 16) + 7) / 8 + 1);
  if (raw_bytes > 1032 * static_cast<int64_t>(bytes.size()) + 65536)
    fail("{}: truncated or corrupt PNG: {}x{} pixels cannot fit in {} bytes", name, width, height, bytes.size());

  PngContext ctx;
  ctx.data = bytes.data();
  ctx.size = bytes.size();
  ReadGuard guard(&ctx);
  png_structp png = guard.png();
  png_infop info = guard.info();
  if (!png || !info) fail("{}: out of memory creating the PNG decoder", name);
  png_set_read_fn(png, &ctx, read_bytes);

  int channels = 0, depth = 0;
  size_t rowbytes = 0;
  const bool header_ok = png_try(png, [&] {
    png_set_user_limits(png, 0x7fffffff, 0x7fffffff);  // our own limit is checked above
    png_read_info(png, info);
    const int color = png_get_color_type(png, info);
    const int bits = png_get_bit_depth(png, info);
    if (color == PNG_COLOR_TYPE_PALETTE) {
      png_set_palette_to_rgb(png);
      if (png_get_valid(png, info, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(png);
    }
    if ((color == PNG_COLOR_TYPE_GRAY || color == PNG_COLOR_TYPE_GRAY_ALPHA) && bits < 8)
      png_set_expand_gray_1_2_4_to_8(png);
    png_set_interlace_handling(png);
    png_read_update_info(png, info);
    channels = png_get_channels(png, info);
    depth = png_get_bit_depth(png, info);
    rowbytes = png_get_rowbytes(png, info);
  });
  if (!header_ok) fail_png(ctx, name);
  if ((depth != 8 && depth != 16) || channels < 1 || channels > 4 ||
      rowbytes != static_cast<size_t>(width) * static_cast<size_t>(channels) * static_cast<size_t>(depth / 8))
    fail("{}: unsupported PNG layout ({} channels at {} bits)", name, channels, depth);

  std::vector<uint8_t> buffer(rowbytes * static_cast<size_t>(height));
  std::vector<png_bytep> rows(static_cast<size_t>(height));
  for (size_t y = 0; y < rows.size(); ++y) rows[y] = buffer.data() + y * rowbytes;
  const bool body_ok = png_try(png, [&] {
    png_read_image(png, rows.data());
    png_read_end(png, nullptr);
  });
  if (!body_ok) fail_png(ctx, name);

  RawImage out;
  out.width = static_cast<int>(width);
  out.height = static_cast<int>(height);
  out.channels = channels;
  out.bit_depth = depth;
  out.samples.resize(buffer.size() / static_cast<size_t>(depth / 8));
  if (depth == 8) {
    std::copy(buffer.begin(), buffer.end(), out.samples.begin());
  } else {
    for (size_t i = 0; i < out.samples.size(); ++i)
      out.samples[i] = static_cast<uint16_t>((buffer[2 * i] << 8) | buffer[2 * i + 1]);
  }
  return out;
}

}  // namespace pixood

namespace pixood {

std::vector<uint8_t> encode_png(const RawImage& image) {
  PIXOOD_CHECK(image.channels >= 1 && image.channels <= 4, "encode_png: {} channels (1 to 4 supported)",
               image.channels);
  PIXOOD_CHECK(image.bit_depth == 8 || image.bit_depth == 16, "encode_png: bit depth {} (8 or 16 supported)",
               image.bit_depth);
  // Not the decoders' pixel limit: that bounds what an untrusted file makes pixood allocate, while a picture
  // pixood writes (an input's overlay with its footer below) exists already and may exceed it.
  PIXOOD_CHECK(image.width > 0 && image.height > 0, "encode_png: zero-size image ({}x{})", image.width,
               image.height);
  const size_t row_samples = static_cast<size_t>(image.width) * static_cast<size_t>(image.channels);
  PIXOOD_CHECK(image.samples.size() == row_samples * static_cast<size_t>(image.height),
               "encode_png: {} samples for a {}x{}x{} image", image.samples.size(), image.width, image.height,
               image.channels);
  if (image.bit_depth == 8) {
    const auto it = std::find_if(image.samples.begin(), image.samples.end(), [](uint16_t v) { return v > 255; });
    PIXOOD_CHECK(it == image.samples.end(), "encode_png: sample value {} does not fit 8 bits", *it);
  }
  const size_t bytes_per_sample = static_cast<size_t>(image.bit_depth / 8);
  std::vector<uint8_t> buffer(row_samples * bytes_per_sample * static_cast<size_t>(image.height));
  for (size_t i = 0; i < image.samples.size(); ++i) {
    if (bytes_per_sample == 1) {
      buffer[i] = static_cast<uint8_t>(image.samples[i]);
    } else {
      buffer[2 * i] = static_cast<uint8_t>(image.samples[i] >> 8);
      buffer[2 * i + 1] = static_cast<uint8_t>(image.samples[i] & 0xff);
    }
  }
  std::vector<png_bytep> rows(static_cast<size_t>(image.height));
  for (size_t y = 0; y < rows.size(); ++y) rows[y] = buffer.data() + y * row_samples * bytes_per_sample;

  std::vector<uint8_t> out;
  PngContext ctx;
  ctx.sink = &out;
  WriteGuard guard(&ctx);
  png_structp png = guard.png();
  png_infop info = guard.info();
  PIXOOD_CHECK(png && info, "encode_png: out of memory creating the PNG encoder");
  static constexpr int kColorTypes[] = {PNG_COLOR_TYPE_GRAY, PNG_COLOR_TYPE_GRAY_ALPHA, PNG_COLOR_TYPE_RGB,
                                        PNG_COLOR_TYPE_RGB_ALPHA};
  const bool ok = png_try(png, [&] {
    png_set_write_fn(png, &ctx, write_bytes, flush_bytes);
    png_set_user_limits(png, 0x7fffffff, 0x7fffffff);  // libpng's default 1e6 px per side would refuse wide pictures
    png_set_IHDR(png, info, static_cast<png_uint_32>(image.width), static_cast<png_uint_32>(image.height),
                 image.bit_depth, kColorTypes[image.channels - 1], PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    png_write_image(png, rows.data());
    png_write_end(png, nullptr);
  });
  if (!ok) fail("encode_png: {}", ctx.out_of_memory ? "out of memory" : ctx.message);
  return out;
}

}  // namespace pixood
