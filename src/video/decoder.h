// Video decoding with libavformat / libavcodec: a file, a stream URL or a camera, frame by frame to 8-bit RGB.
//
// Contract: frames come in presentation order with their index (0, 1, ... over every decoded frame) and their
// time in seconds from the stream's start. Corrupt data (a bad packet, a decoder error: the decoder is told to
// fail rather than conceal) and a file that ends before the frame count its container declares throw
// pixood::Error naming the input and how many frames were good. Not thread-safe; one thread at a time.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pixood/image.h"
#include "video/source.h"

namespace pixood::video {

struct VideoInfo {
  int width = 0, height = 0;
  double fps = 0;        // the stream's average frame rate; 0 when unknown
  int64_t frames = -1;   // the frame count the container declares (or duration × fps); -1 when unknown
  std::string codec, container;
};

struct DecodedFrame {
  int64_t index = 0;
  double time = 0;  // seconds from the stream's start
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // [height, width, 3]; empty when the frame was not converted
  ImageView view() const { return ImageView::rgb8(rgb.data(), width, height); }
};

class Decoder {
 public:
  explicit Decoder(const std::string& input);
  ~Decoder();
  Decoder(const Decoder&) = delete;
  Decoder& operator=(const Decoder&) = delete;

  const VideoInfo& info() const;
  SourceKind kind() const;
  // The next frame; false at the end of the stream. `convert` = false skips the RGB conversion (a skipped frame).
  bool next(DecodedFrame& out, bool convert = true);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pixood::video
