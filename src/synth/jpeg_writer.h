// Baseline JPEG encoding of 8-bit RGB with libjpeg-turbo (for the RailSem19 layout, whose frames are JPEGs).
#pragma once
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace pixood::synth {

// rgb: [height, width, 3] interleaved; quality 1..100 (4:2:0 chroma subsampling, libjpeg defaults otherwise).
std::vector<uint8_t> encode_jpeg_rgb8(int width, int height, std::span<const uint8_t> rgb, int quality);
void write_jpeg_rgb8(const std::string& path, int width, int height, std::span<const uint8_t> rgb, int quality);

}  // namespace pixood::synth
