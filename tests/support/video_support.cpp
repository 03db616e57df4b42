#include "support/video_support.h"

#include <gtest/gtest.h>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libswscale/swscale.h>
}

#include "video/av_util.h"
#include "video/encoder.h"

namespace pixood::test {

std::vector<uint8_t> synthetic_frame(int w, int h, int k) {
  std::vector<uint8_t> rgb(static_cast<size_t>(w) * static_cast<size_t>(h) * 3);
  const int sx = (k * 5) % std::max(1, w - 12), sy = (k * 3) % std::max(1, h - 12);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      uint8_t* p = &rgb[(static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x)) * 3];
      const bool square = x >= sx && x < sx + 12 && y >= sy && y < sy + 12;
      p[0] = square ? 250 : static_cast<uint8_t>((x * 3 + k * 7) % 256);
      p[1] = square ? 240 : static_cast<uint8_t>((y * 4 + k * 5) % 256);
      p[2] = square ? 30 : static_cast<uint8_t>((x + y + k * 11) % 256);
    }
  return rgb;
}

void write_synthetic_video(const std::filesystem::path& path, const SyntheticVideo& s) {
  video::EncoderOptions o;
  o.codec = s.codec;
  o.faststart = s.faststart;
  video::Encoder enc(path.string(), s.width, s.height, o);
  for (int k = 0; k < s.frames; ++k)
    enc.write(synthetic_frame(s.width, s.height, k), s.width, s.height, k / s.fps);
  enc.finish();
}

std::vector<ReferenceFrame> reference_decode(const std::filesystem::path& path) {
  std::vector<ReferenceFrame> out;
  AVFormatContext* fc = nullptr;
  if (avformat_open_input(&fc, path.c_str(), nullptr, nullptr) < 0) {
    ADD_FAILURE() << "cannot open " << path;
    return out;
  }
  avformat_find_stream_info(fc, nullptr);
  const AVCodec* dec = nullptr;
  const int si = av_find_best_stream(fc, AVMEDIA_TYPE_VIDEO, -1, -1, &dec, 0);
  AVCodecContext* c = avcodec_alloc_context3(dec);
  avcodec_parameters_to_context(c, fc->streams[si]->codecpar);
  avcodec_open2(c, dec, nullptr);
  const AVStream* st = fc->streams[si];
  const int64_t start = st->start_time != AV_NOPTS_VALUE ? st->start_time : 0;
  AVPacket* pkt = av_packet_alloc();
  AVFrame* f = av_frame_alloc();
  auto take = [&] {
    while (avcodec_receive_frame(c, f) == 0) {
      ReferenceFrame r;
      r.width = f->width;
      r.height = f->height;
      r.time = static_cast<double>(f->best_effort_timestamp - start) * av_q2d(st->time_base);
      r.rgb.resize(static_cast<size_t>(r.width) * static_cast<size_t>(r.height) * 3);
      SwsContext* sws = sws_getContext(r.width, r.height, static_cast<AVPixelFormat>(f->format), r.width, r.height,
                                       AV_PIX_FMT_RGB24, video::kSwsFlags, nullptr, nullptr, nullptr);
      uint8_t* dst[1] = {r.rgb.data()};
      const int stride[1] = {3 * r.width};
      sws_scale(sws, f->data, f->linesize, 0, r.height, dst, stride);
      sws_freeContext(sws);
      out.push_back(std::move(r));
      av_frame_unref(f);
    }
  };
  while (av_read_frame(fc, pkt) >= 0) {
    if (pkt->stream_index == si) avcodec_send_packet(c, pkt);
    av_packet_unref(pkt);
    take();
  }
  avcodec_send_packet(c, nullptr);
  take();
  av_frame_free(&f);
  av_packet_free(&pkt);
  avcodec_free_context(&c);
  avformat_close_input(&fc);
  return out;
}

}  // namespace pixood::test
