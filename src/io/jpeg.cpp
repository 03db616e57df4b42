// JPEG decoding with libjpeg-turbo; error_exit and the "corrupt data" warnings become pixood::Error, quietly.
#include <cstdio>
// jpeglib.h needs FILE declared first, jerror.h needs jpeglib.h's configuration.
#include <jpeglib.h>
// (keep this order)
#include <jerror.h>

#include <csetjmp>

#include "core/check.h"
#include "io/image_codecs.h"

namespace pixood {
namespace {

// libjpeg's tool fuzzers stop at 500 scans too: more is a denial-of-service pattern, not an image.
constexpr int kMaxScans = 500;
// Lets progressive images of the largest accepted size decode while bounding what a hostile header can claim.
constexpr long kMaxDecoderMemory = 1L << 30;

// Trivially destructible: longjmp skips the frames between libjpeg's error exit and jpeg_try.
struct JpegErrors {
  jpeg_error_mgr mgr;  // first member: libjpeg hands our callbacks a pointer to it
  std::jmp_buf jump;
  bool truncated;
  char message[JMSG_LENGTH_MAX];
};

struct JpegProgress {
  jpeg_progress_mgr mgr;  // first member, as above
  JpegErrors* errors;
};

[[noreturn]] void jump_out(j_common_ptr cinfo) {
  auto* errors = reinterpret_cast<JpegErrors*>(cinfo->err);
  std::longjmp(errors->jump, 1);
}

[[noreturn]] void on_error_exit(j_common_ptr cinfo) {
  auto* errors = reinterpret_cast<JpegErrors*>(cinfo->err);
  cinfo->err->format_message(cinfo, errors->message);
  jump_out(cinfo);
}

// Warnings (level −1) that mean the entropy data is damaged: libjpeg would fill the rest with grey. Pillow
// fails on the premature end too; these are errors here, the other warnings are ignored as Pillow does.
void on_emit_message(j_common_ptr cinfo, int level) {
  if (level >= 0) return;
  const int code = cinfo->err->msg_code;
  bool damaged = code == JWRN_JPEG_EOF || code == JWRN_HIT_MARKER || code == JWRN_MUST_RESYNC ||
                 code == JWRN_HUFF_BAD_CODE;
#if defined(C_ARITH_CODING_SUPPORTED) || defined(D_ARITH_CODING_SUPPORTED)
  damaged = damaged || code == JWRN_ARITH_BAD_CODE;
#endif
  if (!damaged) return;
  auto* errors = reinterpret_cast<JpegErrors*>(cinfo->err);
  errors->truncated = code == JWRN_JPEG_EOF;
  cinfo->err->format_message(cinfo, errors->message);
  jump_out(cinfo);
}

void on_output_message(j_common_ptr) {}

void on_progress(j_common_ptr cinfo) {
  if (!cinfo->is_decompressor) return;
  if (reinterpret_cast<j_decompress_ptr>(cinfo)->input_scan_number <= kMaxScans) return;
  auto* progress = reinterpret_cast<JpegProgress*>(cinfo->progress);
  std::snprintf(progress->errors->message, sizeof(progress->errors->message), "more than %d scans", kMaxScans);
  jump_out(cinfo);
}

// Runs `f` (libjpeg calls and code on objects owned outside it) and reports whether libjpeg jumped out.
template <class F>
bool jpeg_try(JpegErrors& errors, F&& f) {
  if (setjmp(errors.jump)) return false;
  f();
  return true;
}

class DecompressGuard {
 public:
  explicit DecompressGuard(jpeg_decompress_struct* cinfo) : cinfo_(cinfo) {}
  ~DecompressGuard() {
    if (created) jpeg_destroy_decompress(cinfo_);
  }
  DecompressGuard(const DecompressGuard&) = delete;
  DecompressGuard& operator=(const DecompressGuard&) = delete;
  bool created = false;

 private:
  jpeg_decompress_struct* cinfo_;
};

}  // namespace

RawImage decode_jpeg(std::span<const uint8_t> bytes, const std::string& name) {
  jpeg_decompress_struct cinfo{};
  JpegErrors errors{};
  JpegProgress progress{};
  cinfo.err = jpeg_std_error(&errors.mgr);
  errors.mgr.error_exit = on_error_exit;
  errors.mgr.emit_message = on_emit_message;
  errors.mgr.output_message = on_output_message;
  progress.mgr.progress_monitor = on_progress;
  progress.errors = &errors;
  DecompressGuard guard(&cinfo);

  auto fail_jpeg = [&](const char* stage) -> void {
    if (errors.truncated) fail("{}: truncated JPEG file ({})", name, errors.message);
    const int code = errors.mgr.msg_code;
    if (code == JERR_NO_BACKING_STORE || code == JERR_OUT_OF_MEMORY)
      fail("{}: JPEG needs more than the decoder's {} MiB of working memory", name, kMaxDecoderMemory >> 20);
    fail("{}: corrupt JPEG ({}): {}", name, stage, errors.message);
  };

  int header = 0;
  const bool header_ok = jpeg_try(errors, [&] {
    jpeg_create_decompress(&cinfo);
    guard.created = true;
    cinfo.mem->max_memory_to_use = kMaxDecoderMemory;
    cinfo.progress = &progress.mgr;
    jpeg_mem_src(&cinfo, bytes.data(), static_cast<unsigned long>(bytes.size()));
    header = jpeg_read_header(&cinfo, TRUE);
  });
  if (!header_ok) fail_jpeg("header");
  if (header != JPEG_HEADER_OK) fail("{}: JPEG holds no image (tables only)", name);
  check_image_size(cinfo.image_width, cinfo.image_height, name);
  int channels = 3;
  switch (cinfo.jpeg_color_space) {
    case JCS_GRAYSCALE:
      cinfo.out_color_space = JCS_GRAYSCALE;
      channels = 1;
      break;
    case JCS_CMYK:
    case JCS_YCCK:
      fail("{}: unsupported JPEG colour space (CMYK/YCCK)", name);
    default:
      cinfo.out_color_space = JCS_RGB;
  }

  RawImage out;
  out.channels = channels;
  out.bit_depth = 8;
  std::vector<JSAMPLE> row;
  // Rows are appended as they decode, so memory follows the data actually present, not what the header claims.
  const bool body_ok = jpeg_try(errors, [&] {
    jpeg_start_decompress(&cinfo);
    if (cinfo.output_components != channels) return;
    row.resize(static_cast<size_t>(cinfo.output_width) * static_cast<size_t>(channels));
    while (cinfo.output_scanline < cinfo.output_height) {
      JSAMPROW rows[1] = {row.data()};
      if (jpeg_read_scanlines(&cinfo, rows, 1) != 1) return;
      out.samples.insert(out.samples.end(), row.begin(), row.end());
    }
    jpeg_finish_decompress(&cinfo);
  });
  if (!body_ok) fail_jpeg("image data");
  if (cinfo.output_components != channels || out.samples.size() != row.size() * cinfo.output_height)
    fail("{}: corrupt JPEG: decoded {} samples, expected {}x{}x{}", name, out.samples.size(), cinfo.output_width,
         cinfo.output_height, channels);
  out.width = static_cast<int>(cinfo.output_width);
  out.height = static_cast<int>(cinfo.output_height);
  return out;
}

}  // namespace pixood
