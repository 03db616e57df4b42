// Small helpers over FFmpeg's C API: owning pointers with the right free functions and error text.
#pragma once
extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/error.h>
#include <libavutil/frame.h>
#include <libswscale/swscale.h>
}

#include <memory>
#include <string>

namespace pixood::video {

// FFmpeg's own log is not printed (pixood's messages say what failed, and its lines would come before them);
// its error lines are kept instead, for ffmpeg_detail(). Once per process; PIXOOD_FFMPEG_LOG=error|info|verbose|
// debug prints FFmpeg's log as it comes, down to that level.
void quiet_ffmpeg_log();
// "; FFmpeg: <its last error lines>" (cleared by the call), or "" when FFmpeg said nothing since.
std::string ffmpeg_detail();

inline std::string av_error_text(int code) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, buf, sizeof buf);
  return buf;
}

struct FreeFrame {
  void operator()(AVFrame* f) const { av_frame_free(&f); }
};
struct FreePacket {
  void operator()(AVPacket* p) const { av_packet_free(&p); }
};
struct FreeCodec {
  void operator()(AVCodecContext* c) const { avcodec_free_context(&c); }
};
struct FreeSws {
  void operator()(SwsContext* s) const { sws_freeContext(s); }
};
using FramePtr = std::unique_ptr<AVFrame, FreeFrame>;
using PacketPtr = std::unique_ptr<AVPacket, FreePacket>;
using CodecPtr = std::unique_ptr<AVCodecContext, FreeCodec>;
using SwsPtr = std::unique_ptr<SwsContext, FreeSws>;

// The colour conversion of every decoded frame to 8-bit RGB (and of RGB to the encoder's YUV): tests that decode
// a frame themselves use the same flags to get the same bytes.
inline constexpr int kSwsFlags = SWS_BILINEAR | SWS_ACCURATE_RND;

}  // namespace pixood::video
