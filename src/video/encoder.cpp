// RGB24 → sws_scale → YUV 4:2:0 → encoder → muxer, on a millisecond clock.
#include "video/encoder.h"

extern "C" {
#include <libavutil/opt.h>
}

#include <algorithm>
#include <cmath>

#include "core/check.h"
#include "video/av_util.h"

namespace pixood::video {

namespace {

struct FreeOutput {
  void operator()(AVFormatContext* f) const {
    if (f->pb && !(f->oformat->flags & AVFMT_NOFILE)) avio_closep(&f->pb);
    avformat_free_context(f);
  }
};

constexpr AVRational kClock{1, 1000};

}  // namespace

struct Encoder::Impl {
  std::string path;
  std::unique_ptr<AVFormatContext, FreeOutput> format;
  CodecPtr codec;
  SwsPtr sws;
  FramePtr frame{av_frame_alloc()};
  PacketPtr packet{av_packet_alloc()};
  AVStream* stream = nullptr;
  int out_w = 0, out_h = 0, in_w = 0, in_h = 0;
  int64_t frames = 0, last_pts = -1;
  int64_t interval = 40;  // ms between the last two frames: the last packet's duration (MP4 would drop it at 0)
  bool header = false, finished = false;

  void drain(bool flush) {
    if (flush) avcodec_send_frame(codec.get(), nullptr);
    for (;;) {
      const int rc = avcodec_receive_packet(codec.get(), packet.get());
      if (rc == AVERROR(EAGAIN) || rc == AVERROR_EOF) return;
      PIXOOD_CHECK(rc >= 0, "{}: encoding failed: {}", path, av_error_text(rc));
      if (packet->duration <= 0) packet->duration = interval;
      av_packet_rescale_ts(packet.get(), codec->time_base, stream->time_base);
      packet->stream_index = stream->index;
      const int w = av_interleaved_write_frame(format.get(), packet.get());
      PIXOOD_CHECK(w >= 0, "{}: writing failed: {}", path, av_error_text(w));
    }
  }
};

Encoder::Encoder(const std::string& path, int width, int height, const EncoderOptions& o)
    : impl_(std::make_unique<Impl>()) {
  quiet_ffmpeg_log();
  Impl& e = *impl_;
  e.path = path;
  PIXOOD_CHECK(width > 0 && height > 0, "{}: bad video size {}x{}", path, width, height);
  AVFormatContext* fc = nullptr;
  const int rc = avformat_alloc_output_context2(&fc, nullptr, nullptr, path.c_str());
  PIXOOD_CHECK(rc >= 0 && fc != nullptr, "{}: no video container for this file name (use .mp4, .mkv or .avi)", path);
  e.format.reset(fc);
  const AVCodec* enc = nullptr;
  if (o.codec.empty()) {
    enc = avcodec_find_encoder_by_name("libx264");
    if (!enc) enc = avcodec_find_encoder(AV_CODEC_ID_MPEG4);
  } else {
    enc = avcodec_find_encoder_by_name(o.codec.c_str());
  }
  PIXOOD_CHECK(enc != nullptr, "{}: this FFmpeg build has no encoder '{}'", path, o.codec.empty() ? "mpeg4" : o.codec);
  e.in_w = width, e.in_h = height;
  e.out_w = (width + 1) & ~1, e.out_h = (height + 1) & ~1;
  e.codec.reset(avcodec_alloc_context3(enc));
  AVCodecContext* c = e.codec.get();
  c->width = e.out_w;
  c->height = e.out_h;
  c->pix_fmt = AV_PIX_FMT_YUV420P;
  c->time_base = kClock;
  c->framerate = {0, 1};
  c->gop_size = 12;
  c->thread_count = 1;
  if (fc->oformat->flags & AVFMT_GLOBALHEADER) c->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  if (o.quality > 0 && std::string(enc->name) == "libx264") {
    av_opt_set(c->priv_data, "crf", std::to_string(o.quality).c_str(), 0);
  } else if (o.quality > 0) {
    c->flags |= AV_CODEC_FLAG_QSCALE;
    c->global_quality = FF_QP2LAMBDA * o.quality;
  }
  if (std::string(enc->name) == "libx264") av_opt_set(c->priv_data, "preset", "veryfast", 0);
  if (const int r = avcodec_open2(c, enc, nullptr); r < 0)
    fail("{}: cannot open the {} encoder: {}{}", path, enc->name, av_error_text(r), ffmpeg_detail());
  e.stream = avformat_new_stream(fc, nullptr);
  PIXOOD_CHECK(e.stream != nullptr, "{}: cannot add a video stream", path);
  e.stream->time_base = kClock;
  avcodec_parameters_from_context(e.stream->codecpar, c);
  if (!(fc->oformat->flags & AVFMT_NOFILE)) {
    const int r = avio_open(&fc->pb, path.c_str(), AVIO_FLAG_WRITE);
    PIXOOD_CHECK(r >= 0, "{}: cannot create the file: {}", path, av_error_text(r));
  }
  AVDictionary* opts = nullptr;
  if (o.faststart) av_dict_set(&opts, "movflags", "+faststart", 0);
  const int h = avformat_write_header(fc, &opts);
  av_dict_free(&opts);
  PIXOOD_CHECK(h >= 0, "{}: cannot write the header: {}", path, av_error_text(h));
  e.header = true;
  e.frame->format = c->pix_fmt;
  e.frame->width = c->width;
  e.frame->height = c->height;
  PIXOOD_CHECK(av_frame_get_buffer(e.frame.get(), 0) >= 0, "{}: out of memory for a frame", path);
}

Encoder::~Encoder() {
  try {
    finish();
  } catch (const Error&) {  // finish() was not called: its error has no one to go to
  }
}

void Encoder::write(std::span<const uint8_t> rgb, int width, int height, double time) {
  Impl& e = *impl_;
  PIXOOD_CHECK(!e.finished, "{}: write after finish", e.path);
  PIXOOD_CHECK(rgb.size() == static_cast<size_t>(width) * static_cast<size_t>(height) * 3,
               "{}: a frame of {} bytes is not {}x{} RGB", e.path, rgb.size(), width, height);
  // The frame fills the encoder's picture, scaled when its size differs from the first frame's.
  const bool same = width == e.in_w && height == e.in_h;
  const int dst_w = same ? width : e.out_w, dst_h = same ? height : e.out_h;
  e.sws.reset(sws_getCachedContext(e.sws.release(), width, height, AV_PIX_FMT_RGB24, dst_w, dst_h,
                                   AV_PIX_FMT_YUV420P, kSwsFlags, nullptr, nullptr, nullptr));
  PIXOOD_CHECK(e.sws != nullptr, "{}: cannot convert RGB to YUV", e.path);
  PIXOOD_CHECK(av_frame_make_writable(e.frame.get()) >= 0, "{}: out of memory for a frame", e.path);
  const uint8_t* src[1] = {rgb.data()};
  const int stride[1] = {3 * width};
  sws_scale(e.sws.get(), src, stride, 0, height, e.frame->data, e.frame->linesize);
  if (dst_w < e.out_w || dst_h < e.out_h) {  // odd sizes: repeat the last column / row into the padding
    AVFrame* f = e.frame.get();
    for (int p = 0; p < 3; ++p) {
      const int pw = p ? (e.out_w + 1) / 2 : e.out_w, ph = p ? (e.out_h + 1) / 2 : e.out_h;
      const int sw = p ? (dst_w + 1) / 2 : dst_w, sh = p ? (dst_h + 1) / 2 : dst_h;
      for (int y = 0; y < ph; ++y) {
        uint8_t* row = f->data[p] + static_cast<ptrdiff_t>(y) * f->linesize[p];
        if (y >= sh) std::copy_n(f->data[p] + static_cast<ptrdiff_t>(sh - 1) * f->linesize[p], sw, row);
        for (int x = sw; x < pw; ++x) row[x] = row[sw - 1];
      }
    }
  }
  int64_t pts = std::llround(time * 1000.0);
  if (pts <= e.last_pts) pts = e.last_pts + 1;  // the muxer needs strictly increasing times
  if (e.last_pts >= 0) e.interval = pts - e.last_pts;
  e.last_pts = pts;
  e.frame->pts = pts;
  const int rc = avcodec_send_frame(e.codec.get(), e.frame.get());
  PIXOOD_CHECK(rc >= 0, "{}: encoding failed: {}", e.path, av_error_text(rc));
  e.drain(false);
  ++e.frames;
}

void Encoder::finish() {
  Impl& e = *impl_;
  if (e.finished || !e.header) return;
  e.finished = true;
  e.drain(true);
  const int rc = av_write_trailer(e.format.get());
  PIXOOD_CHECK(rc >= 0, "{}: cannot finish the file: {}", e.path, av_error_text(rc));
}

std::string Encoder::codec_name() const { return impl_->codec->codec->name; }
int64_t Encoder::frames() const { return impl_->frames; }

}  // namespace pixood::video
