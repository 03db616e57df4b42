// MCAP chunk compression: "" (none), "zstd" (libzstd) and "lz4" (the LZ4 frame format, liblz4).
#pragma once
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace pixood::robotlog {

// True for "", "zstd" and "lz4".
bool known_compression(const std::string& compression);
// Exactly `uncompressed_size` bytes, or an Error starting with `where` (corrupt data, a size other than declared,
// an unknown compression).
std::vector<std::byte> decompress_chunk(const std::string& compression, std::span<const std::byte> data,
                                        uint64_t uncompressed_size, const std::string& where);
// level: zstd 1..19 (0 = its default, 3); lz4 ignores it.
std::vector<std::byte> compress_chunk(const std::string& compression, std::span<const std::byte> data, int level = 0);

}  // namespace pixood::robotlog
