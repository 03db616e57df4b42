// Short synthetic videos for the video tests, and an independent decode of a file's frames to RGB (the tests'
// reference for "frame k as an image"), written against FFmpeg directly rather than through src/video/decoder.
#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace pixood::test {

struct SyntheticVideo {
  int width = 64, height = 48, frames = 10;
  double fps = 10;
  std::string codec = "mpeg4";  // or "libx264"
  bool faststart = false;       // MP4: index at the front (a truncated copy keeps its first frames readable)
};
// Frame k: a diagonal gradient shifted by k and a bright square moving across it.
std::vector<uint8_t> synthetic_frame(int width, int height, int k);
void write_synthetic_video(const std::filesystem::path& path, const SyntheticVideo& spec);

struct ReferenceFrame {
  double time = 0;
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;
};
// Every frame of the file's best video stream, decoded with libavcodec and converted by swscale with the flags
// pixood documents (video/av_util.h kSwsFlags).
std::vector<ReferenceFrame> reference_decode(const std::filesystem::path& path);

}  // namespace pixood::test
