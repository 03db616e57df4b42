#include "robotlog/chunk_codec.h"

#include <lz4frame.h>
#include <zstd.h>

#include <algorithm>
#include <memory>

#include "core/check.h"

namespace pixood::robotlog {

bool known_compression(const std::string& c) { return c.empty() || c == "zstd" || c == "lz4"; }

namespace {

// The output grows with what the data really decompresses to (from a few times the input, doubling), never past
// the declared size: a chunk that lies about its size costs no more memory than its data produces.
class Output {
 public:
  Output(uint64_t declared, size_t input) : declared_(declared) {
    out_.resize(static_cast<size_t>(std::min<uint64_t>(declared, std::max<uint64_t>(uint64_t{1} << 16, input * 4))));
  }
  std::byte* at() { return out_.data() + pos_; }
  size_t room() const { return out_.size() - pos_; }
  void advance(size_t n) { pos_ += n; }
  // More room; false when the declared size is reached.
  bool grow() {
    if (out_.size() >= declared_) return false;
    out_.resize(static_cast<size_t>(std::min<uint64_t>(declared_, uint64_t{out_.size()} * 2)));
    return true;
  }
  size_t size() const { return pos_; }
  std::vector<std::byte> take() {
    out_.resize(pos_);
    return std::move(out_);
  }

 private:
  uint64_t declared_;
  std::vector<std::byte> out_;
  size_t pos_ = 0;
};

std::vector<std::byte> lz4_decompress(std::span<const std::byte> data, uint64_t size, const std::string& where) {
  LZ4F_dctx* raw = nullptr;
  PIXOOD_CHECK(!LZ4F_isError(LZ4F_createDecompressionContext(&raw, LZ4F_VERSION)), "{}: lz4: out of memory", where);
  const std::unique_ptr<LZ4F_dctx, decltype(&LZ4F_freeDecompressionContext)> ctx(raw, LZ4F_freeDecompressionContext);
  Output out(size, data.size());
  size_t in_pos = 0;
  // One frame or several back to back.
  for (;;) {
    if (out.room() == 0) out.grow();
    size_t in_n = data.size() - in_pos, out_n = out.room();
    const size_t hint = LZ4F_decompress(ctx.get(), out.at(), &out_n, data.data() + in_pos, &in_n, nullptr);
    if (LZ4F_isError(hint)) fail("{}: corrupt lz4 data ({})", where, LZ4F_getErrorName(hint));
    in_pos += in_n;
    out.advance(out_n);
    if (in_pos == data.size() && hint == 0) break;  // every frame decoded
    if (in_n == 0 && out_n == 0) {
      if (out.room() == 0) fail("{}: lz4 data decompresses to more than the {} bytes the chunk declares", where, size);
      fail("{}: lz4 data ends inside a frame (truncated)", where);
    }
  }
  if (out.size() != size) fail("{}: lz4 data decompresses to {} bytes; the chunk declares {}", where, out.size(), size);
  return out.take();
}

std::vector<std::byte> zstd_decompress(std::span<const std::byte> data, uint64_t size, const std::string& where) {
  const std::unique_ptr<ZSTD_DStream, decltype(&ZSTD_freeDStream)> ctx(ZSTD_createDStream(), ZSTD_freeDStream);
  PIXOOD_CHECK(ctx != nullptr, "{}: zstd: out of memory", where);
  Output out(size, data.size());
  ZSTD_inBuffer in{data.data(), data.size(), 0};
  for (;;) {  // one frame or several back to back
    if (out.room() == 0) out.grow();
    ZSTD_outBuffer o{out.at(), out.room(), 0};
    const size_t in_before = in.pos;
    const size_t left = ZSTD_decompressStream(ctx.get(), &o, &in);
    if (ZSTD_isError(left)) fail("{}: corrupt zstd data ({})", where, ZSTD_getErrorName(left));
    out.advance(o.pos);
    if (in.pos == in.size && left == 0) break;  // every frame decoded
    if (o.pos == 0 && in.pos == in_before) {
      if (out.room() == 0) fail("{}: zstd data decompresses to more than the {} bytes the chunk declares", where, size);
      fail("{}: zstd data ends inside a frame (truncated)", where);
    }
  }
  if (out.size() != size) fail("{}: zstd data decompresses to {} bytes; the chunk declares {}", where, out.size(), size);
  return out.take();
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
  return zstd_decompress(data, size, where);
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
