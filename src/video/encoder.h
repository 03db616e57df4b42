// Video encoding with libavcodec / libavformat: 8-bit RGB frames with their times → a video file (container by
// the file's extension; H.264 via libx264 where this FFmpeg has it, else MPEG-4 Part 2).
//
// Contract: frames keep the times they are given (variable frame rate is fine: the encoder clock counts
// milliseconds); a frame of another size than the first is scaled to it; odd sizes are padded up to even ones
// (4:2:0 chroma). finish() writes the trailer (the destructor does too, swallowing errors): call it so that a
// failed write is an Error. Errors name the file.
#pragma once
#include <cstdint>
#include <memory>
#include <span>
#include <string>

namespace pixood::video {

struct EncoderOptions {
  std::string codec;  // an FFmpeg encoder name; "" = libx264 when present, else mpeg4
  int quality = 0;    // 0 = the codec's default; mpeg4: qscale 2..31 (lower is better); libx264: CRF 0..51
  bool faststart = false;  // MP4/MOV: the index at the front (readable while truncated; rewrites the file once)
};

class Encoder {
 public:
  Encoder(const std::string& path, int width, int height, const EncoderOptions& options = {});
  ~Encoder();
  Encoder(const Encoder&) = delete;
  Encoder& operator=(const Encoder&) = delete;

  // rgb: [height, width, 3] of the given size; `time` in seconds, increasing.
  void write(std::span<const uint8_t> rgb, int width, int height, double time);
  void finish();
  std::string codec_name() const;
  int64_t frames() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pixood::video
