// JPEG encoding: libjpeg errors jump back (setjmp) and become pixood::Error.
#include "synth/jpeg_writer.h"

#include <cstdio>
// jpeglib.h needs FILE declared first.
#include <jpeglib.h>

#include <csetjmp>
#include <cstdlib>
#include <cstring>
#include <fstream>

#include "core/check.h"
#include "io/atomic_file.h"

namespace pixood::synth {
namespace {

// Trivially destructible: longjmp skips the frames between libjpeg's error exit and the setjmp.
struct Errors {
  jpeg_error_mgr mgr;  // first member: libjpeg hands the callback a pointer to it
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};

[[noreturn]] void on_error_exit(j_common_ptr cinfo) {
  auto* errors = reinterpret_cast<Errors*>(cinfo->err);
  cinfo->err->format_message(cinfo, errors->message);
  std::longjmp(errors->jump, 1);
}

// Runs the whole compression between one setjmp and its return; only plain data lives across the jump.
bool compress(jpeg_compress_struct* cinfo, Errors* errors, int width, int height, const uint8_t* rgb, int quality,
              unsigned char** out, unsigned long* size) {
  if (setjmp(errors->jump)) {
    jpeg_destroy_compress(cinfo);
    return false;
  }
  jpeg_create_compress(cinfo);
  jpeg_mem_dest(cinfo, out, size);
  cinfo->image_width = static_cast<JDIMENSION>(width);
  cinfo->image_height = static_cast<JDIMENSION>(height);
  cinfo->input_components = 3;
  cinfo->in_color_space = JCS_RGB;
  jpeg_set_defaults(cinfo);
  jpeg_set_quality(cinfo, quality, TRUE);
  jpeg_start_compress(cinfo, TRUE);
  while (cinfo->next_scanline < cinfo->image_height) {
    JSAMPROW row = const_cast<JSAMPROW>(rgb + static_cast<size_t>(cinfo->next_scanline) * static_cast<size_t>(width) * 3);
    jpeg_write_scanlines(cinfo, &row, 1);
  }
  jpeg_finish_compress(cinfo);
  jpeg_destroy_compress(cinfo);
  return true;
}

}  // namespace

std::vector<uint8_t> encode_jpeg_rgb8(int width, int height, std::span<const uint8_t> rgb, int quality) {
  PIXOOD_CHECK(width > 0 && height > 0 && width <= 65500 && height <= 65500, "encode_jpeg: bad size {}x{}", width, height);
  PIXOOD_CHECK(rgb.size() == static_cast<size_t>(width) * static_cast<size_t>(height) * 3,
               "encode_jpeg: {} bytes for a {}x{} RGB image", rgb.size(), width, height);
  PIXOOD_CHECK(quality >= 1 && quality <= 100, "encode_jpeg: quality {} outside 1..100", quality);
  jpeg_compress_struct cinfo{};
  Errors errors{};
  cinfo.err = jpeg_std_error(&errors.mgr);
  errors.mgr.error_exit = on_error_exit;
  unsigned char* out = nullptr;
  unsigned long size = 0;
  const bool ok = compress(&cinfo, &errors, width, height, rgb.data(), quality, &out, &size);
  std::vector<uint8_t> bytes;
  if (ok && out) bytes.assign(out, out + size);
  std::free(out);
  PIXOOD_CHECK(ok, "encode_jpeg: {}", errors.message);
  return bytes;
}

void write_jpeg_rgb8(const std::string& path, int width, int height, std::span<const uint8_t> rgb, int quality) {
  const std::vector<uint8_t> bytes = encode_jpeg_rgb8(width, height, rgb, quality);
  write_file_atomic(path, std::as_bytes(std::span(bytes)));
}

}  // namespace pixood::synth
