#include "robotlog/chunk_codec.h"

#include <lz4frame.h>
#include <zstd.h>

#include <memory>

#include "core/check.h"

namespace pixood::robotlog {

bool known_compression(const std::string& c) { return c.empty() || c == "zstd" || c == "lz4"; }

namespace {

std::vector<std::byte> lz4_decompress(std::span<const std::byte> data, uint64_t size, const std::string& where) {
  LZ4F_dctx* raw = nullptr;
  PIXOOD_CHECK(!LZ4F_isError(LZ4F_createDecompressionContext(&raw, LZ4F_VERSION)), "{}: lz4: out of memory", where);
  const std::unique_ptr<LZ4F_dctx, decltype(&LZ4F_freeDecompressionContext)> ctx(raw, LZ4F_freeDecompressionContext);
  std::vector<std::byte> out(static_cast<size_t>(size));
  size_t in_pos = 0, out_pos = 0, hint = 1;
  // One frame or several back to back; the loop ends when the input is used up.
  while (in_pos < data.size()) {
    size_t in_n = data.size() - in_pos, out_n = out.size() - out_pos;
    hint = LZ4F_decompress(ctx.get(), out.data() + out_pos, &out_n, data.data() + in_pos, &in_n, nullptr);
    if (LZ4F_isError(hint)) fail("{}: corrupt lz4 data ({})", where, LZ4F_getErrorName(hint));
    in_pos += in_n;
    out_pos += out_n;
    if (in_n == 0 && out_n == 0)
      fail("{}: lz4 data decompresses to more than the {} bytes the chunk declares", where, size);
  }
  if (hint != 0) fail("{}: lz4 data ends inside a frame (truncated)", where);
  if (out_pos != size) fail("{}: lz4 data decompresses to {} bytes; the chunk declares {}", where, out_pos, size);
  return out;
}

}  // namespace

std::vector<std::byte> decompress_chunk(const std::string& compression, std::span<const std::byte> data,
                                        uint64_t size, const std::string& where) {
  if (compression.empty()) {
    if (data.size() != size) fail("{}: {} uncompressed bytes; the chunk declares {}", where, data.size(), size);
    return {data.begin(), data.end()};
  }
  if (compression == "lz4") return lz4_decompress(data, size, where);
  if (compression != "zstd")
    fail("{}: compression '{}' is not one MCAP defines (none, zstd, lz4)", where, compression);
  std::vector<std::byte> out(static_cast<size_t>(size));
  const size_t n = ZSTD_decompress(out.data(), out.size(), data.data(), data.size());
  if (ZSTD_isError(n)) fail("{}: corrupt zstd data ({})", where, ZSTD_getErrorName(n));
  if (n != size) fail("{}: zstd data decompresses to {} bytes; the chunk declares {}", where, n, size);
  return out;
}

std::vector<std::byte> compress_chunk(const std::string& compression, std::span<const std::byte> data, int level) {
  if (compression.empty()) return {data.begin(), data.end()};
  if (compression == "zstd") {
    std::vector<std::byte> out(ZSTD_compressBound(data.size()));
    const size_t n = ZSTD_compress(out.data(), out.size(), data.data(), data.size(), level > 0 ? level : 3);
    PIXOOD_CHECK(!ZSTD_isError(n), "zstd: {}", ZSTD_getErrorName(n));
    out.resize(n);
    return out;
  }
  PIXOOD_CHECK(compression == "lz4", "MCAP writer: compression '{}' (none, zstd or lz4)", compression);
  LZ4F_preferences_t prefs{};
  prefs.frameInfo.contentSize = data.size();
  std::vector<std::byte> out(LZ4F_compressFrameBound(data.size(), &prefs));
  const size_t n = LZ4F_compressFrame(out.data(), out.size(), data.data(), data.size(), &prefs);
  PIXOOD_CHECK(!LZ4F_isError(n), "lz4: {}", LZ4F_getErrorName(n));
  out.resize(n);
  return out;
}

}  // namespace pixood::robotlog
