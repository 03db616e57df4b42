// Demux → decode → sws_scale to RGB24. Errors name the input and the frames decoded so far.
#include "video/decoder.h"

extern "C" {
#include <libavdevice/avdevice.h>
}

#include <algorithm>
#include <cmath>
#include <mutex>

#include "core/check.h"
#include "core/limits.h"
#include "io/regular_file.h"
#include "video/av_util.h"

namespace pixood::video {

namespace {

struct FreeFormat {
  void operator()(AVFormatContext* f) const { avformat_close_input(&f); }
};

const char* what_of(SourceKind k) {
  switch (k) {
    case SourceKind::Url: return "stream";
    case SourceKind::Device: return "camera (video4linux2)";
    default: return "video file";
  }
}

}  // namespace

struct Decoder::Impl {
  std::string input;
  SourceKind kind = SourceKind::File;
  VideoInfo info;
  std::unique_ptr<AVFormatContext, FreeFormat> format;
  CodecPtr codec;
  SwsPtr sws;
  FramePtr frame{av_frame_alloc()};
  PacketPtr packet{av_packet_alloc()};
  int stream = -1;
  AVRational time_base{1, 1};
  int64_t start_pts = 0;
  int64_t origin = AV_NOPTS_VALUE;  // the pts of time 0, fixed by the first frame that carries one
  double last_time = 0;
  int64_t decoded = 0;
  bool flushing = false, ended = false;
  std::string read_error;  // set when reading failed: raised once the decoder's frames are out
  int sws_w = 0, sws_h = 0, sws_fmt = -1;

  // Seconds since the stream's start. A frame without a timestamp comes one frame period after the one before
  // (an RTSP stream's first frame has none until the sender's clock is known); frames before the first stamped
  // one count one period each, so the times match the same stream read from its file.
  double frame_time(int64_t pts) {
    const double period = info.fps > 0 ? 1.0 / info.fps : 0.0;
    if (pts == AV_NOPTS_VALUE) return decoded == 0 ? 0.0 : last_time + period;
    if (origin == AV_NOPTS_VALUE) {
      const auto back = static_cast<int64_t>(std::llround(static_cast<double>(decoded) * period / av_q2d(time_base)));
      origin = std::min(start_pts, pts - back);
    }
    return static_cast<double>(pts - origin) * av_q2d(time_base);
  }

  [[noreturn]] void fail_after(const std::string& what) const {
    fail("{}: {} after {} good frame(s){}", input, what, decoded, ffmpeg_detail());
  }

  void open() {
    const AVInputFormat* fmt = nullptr;
    AVDictionary* opts = nullptr;
    if (kind == SourceKind::Device) {
      static std::once_flag once;
      std::call_once(once, [] { avdevice_register_all(); });
      fmt = av_find_input_format("video4linux2");
      PIXOOD_CHECK(fmt != nullptr, "{}: this FFmpeg build has no video4linux2 input for cameras", input);
    }
    if (kind == SourceKind::File) require_regular_file(input, "--input");  // a FIFO would block the demuxer
    if (kind == SourceKind::Url) {
      // A stream that stops answering ends with an error instead of a hang (microseconds).
      av_dict_set(&opts, "rw_timeout", "10000000", 0);
      if (input.rfind("rtsp://", 0) == 0) av_dict_set(&opts, "timeout", "10000000", 0);
    }
    AVFormatContext* fc = nullptr;
    const int rc = avformat_open_input(&fc, input.c_str(), fmt, &opts);
    av_dict_free(&opts);
    if (rc < 0) {
      if (kind == SourceKind::File && rc == AVERROR_INVALIDDATA)
        fail("{}: not a video this build can read ({}){}", input, av_error_text(rc), ffmpeg_detail());
      fail("{}: cannot open the {}: {}{}", input, what_of(kind), av_error_text(rc), ffmpeg_detail());
    }
    format.reset(fc);
    if (const int r = avformat_find_stream_info(fc, nullptr); r < 0)
      fail("{}: cannot read the {}'s streams: {}{}", input, what_of(kind), av_error_text(r), ffmpeg_detail());
    const AVCodec* dec = nullptr;
    stream = av_find_best_stream(fc, AVMEDIA_TYPE_VIDEO, -1, -1, &dec, 0);
    if (stream == AVERROR_DECODER_NOT_FOUND) fail("{}: no decoder in this FFmpeg build for its video codec", input);
    PIXOOD_CHECK(stream >= 0, "{}: holds no video stream", input);
    const AVStream* st = fc->streams[stream];
    codec.reset(avcodec_alloc_context3(dec));
    PIXOOD_CHECK(avcodec_parameters_to_context(codec.get(), st->codecpar) >= 0, "{}: bad codec parameters", input);
    codec->thread_count = 1;                   // the decode thread is one of the pipeline's; inference takes the cores
    codec->err_recognition |= AV_EF_EXPLODE;    // fail on corrupt data rather than conceal it
    if (const int r = avcodec_open2(codec.get(), dec, nullptr); r < 0)
      fail("{}: cannot open the {} decoder: {}{}", input, dec->name, av_error_text(r), ffmpeg_detail());
    PIXOOD_CHECK(codec->width > 0 && codec->height > 0, "{}: the video stream declares no frame size", input);
    const uint64_t pixels = static_cast<uint64_t>(codec->width) * static_cast<uint64_t>(codec->height);
    PIXOOD_CHECK(within_limit(Limit::ImagePixels, pixels), "{}: video frames too large ({}x{} = {} pixels; {})", input,
                 codec->width, codec->height, pixels, limit_note(Limit::ImagePixels));
    time_base = st->time_base;
    start_pts = st->start_time != AV_NOPTS_VALUE ? st->start_time : 0;
    info.width = codec->width;
    info.height = codec->height;
    info.codec = dec->name;
    info.container = fc->iformat->name;
    // The average rate, else the rate the timestamps imply (a short RTSP stream's probe finds no average).
    if (st->avg_frame_rate.num > 0 && st->avg_frame_rate.den > 0) {
      info.fps = av_q2d(st->avg_frame_rate);
    } else if (st->r_frame_rate.num > 0 && st->r_frame_rate.den > 0) {
      info.fps = av_q2d(st->r_frame_rate);
    }
    if (st->nb_frames > 0) {
      info.frames = st->nb_frames;
    } else if (st->duration != AV_NOPTS_VALUE && st->duration > 0 && info.fps > 0) {
      info.frames = static_cast<int64_t>(static_cast<double>(st->duration) * av_q2d(time_base) * info.fps + 0.5);
    }
  }

  // True when a frame was received; false when the decoder needs input (or has ended: `ended`).
  bool receive() {
    const int rc = avcodec_receive_frame(codec.get(), frame.get());
    if (rc == 0) {
      if (frame->flags & AV_FRAME_FLAG_CORRUPT) fail_after("a corrupt frame");
      return true;
    }
    if (rc == AVERROR_EOF) {
      ended = true;
      return false;
    }
    if (rc != AVERROR(EAGAIN)) fail_after(fmt::format("corrupt video data ({})", av_error_text(rc)));
    return false;
  }

  void feed() {
    if (flushing) {
      ended = true;  // the decoder asked for input after the flush: nothing more
      return;
    }
    for (;;) {
      const int rc = av_read_frame(format.get(), packet.get());
      if (rc == AVERROR_EOF) {
        flushing = true;
        avcodec_send_packet(codec.get(), nullptr);
        return;
      }
      if (rc < 0) {
        // A dropped connection or a failing disk: the frames the decoder holds are good, so they come out first
        // (the flush), then the error (next()).
        read_error = fmt::format("read error ({})", av_error_text(rc));
        flushing = true;
        avcodec_send_packet(codec.get(), nullptr);
        return;
      }
      if (packet->stream_index != stream) {
        av_packet_unref(packet.get());
        continue;
      }
      const bool corrupt = (packet->flags & AV_PKT_FLAG_CORRUPT) != 0;
      const int sent = corrupt ? 0 : avcodec_send_packet(codec.get(), packet.get());
      av_packet_unref(packet.get());
      if (corrupt) fail_after("a corrupt or truncated packet");
      if (sent < 0 && sent != AVERROR(EAGAIN)) fail_after(fmt::format("corrupt video data ({})", av_error_text(sent)));
      return;
    }
  }

  void convert(DecodedFrame& out) {
    const int w = frame->width, h = frame->height;
    if (!sws || w != sws_w || h != sws_h || frame->format != sws_fmt) {
      sws.reset(sws_getContext(w, h, static_cast<AVPixelFormat>(frame->format), w, h, AV_PIX_FMT_RGB24, kSwsFlags,
                               nullptr, nullptr, nullptr));
      PIXOOD_CHECK(sws != nullptr, "{}: cannot convert its pixel format to RGB", input);
      sws_w = w, sws_h = h, sws_fmt = frame->format;
    }
    out.rgb.resize(static_cast<size_t>(w) * static_cast<size_t>(h) * 3);
    uint8_t* dst[1] = {out.rgb.data()};
    const int stride[1] = {3 * w};
    sws_scale(sws.get(), frame->data, frame->linesize, 0, h, dst, stride);
  }
};

Decoder::Decoder(const std::string& input) : impl_(std::make_unique<Impl>()) {
  quiet_ffmpeg_log();
  impl_->input = input;
  impl_->kind = source_kind(input);
  if (impl_->kind == SourceKind::NotVideo) impl_->kind = SourceKind::File;
  impl_->open();
}

Decoder::~Decoder() = default;
const VideoInfo& Decoder::info() const { return impl_->info; }
SourceKind Decoder::kind() const { return impl_->kind; }

bool Decoder::next(DecodedFrame& out, bool convert) {
  Impl& d = *impl_;
  while (!d.ended) {
    if (!d.receive()) {
      if (!d.ended) d.feed();
      continue;
    }
    out.index = d.decoded;
    out.time = d.frame_time(d.frame->best_effort_timestamp);
    d.last_time = out.time;
    out.width = d.frame->width;
    out.height = d.frame->height;
    if (convert) {
      d.convert(out);
    } else {
      out.rgb.clear();
    }
    av_frame_unref(d.frame.get());
    ++d.decoded;
    return true;
  }
  if (!d.read_error.empty()) d.fail_after(d.read_error);
  if (d.kind == SourceKind::File && d.info.frames > 0 && d.decoded < d.info.frames && d.format->streams[d.stream]->nb_frames > 0)
    d.fail_after(fmt::format("the file ended early (truncated?): its container declares {} frames", d.info.frames));
  return false;
}

}  // namespace pixood::video
