// The three-stage video pipeline: the decoder as the frame source of detect/frame_stream.h (its reader thread), the
// caller's thread (Session::detect and the per-frame files), a writer thread (Encoder) behind a bounded queue.
#include "video/detect_video.h"

#include <fmt/format.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <thread>

#include "core/check.h"
#include "core/tensor.h"
#include "io/atomic_file.h"
#include "io/npy.h"
#include "detect/frame_stream.h"
#include "video/overlay.h"

namespace pixood::video {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

// The decoder as a frame source: every `every`-th frame converted to RGB, the others only counted.
class DecoderSource : public detect::FrameSource<DecodedFrame> {
 public:
  DecoderSource(Decoder& decoder, int every) : decoder_(decoder), every_(every) {}
  bool next(DecodedFrame& f) override {
    for (;;) {
      const bool wanted = decoded % every_ == 0;
      if (!decoder_.next(f, wanted)) return false;
      ++decoded;
      if (wanted) return true;
      ++skipped;
    }
  }
  std::atomic<int64_t> decoded{0}, skipped{0};

 private:
  Decoder& decoder_;
  int every_;
};

struct Picture {
  std::vector<uint8_t> rgb;
  int width = 0, height = 0;
  double time = 0;
};

void write_summary(const fs::path& path, const VideoDetectOptions& o, const VideoDetectResult& r,
                   const std::string& error) {
  nlohmann::json j = {{"input", o.input}, {"width", r.info.width}, {"height", r.info.height}, {"fps", r.info.fps},
                      {"source_frames", r.info.frames}, {"codec", r.info.codec}, {"container", r.info.container},
                      {"every", o.every}, {"live", o.live}, {"decoded", r.decoded}, {"detected", r.detected},
                      {"skipped", r.skipped}, {"dropped", r.dropped}, {"seconds", r.seconds},
                      {"video_out", o.video_out}, {"encoder", r.encoder}};
  j["error"] = error.empty() ? nlohmann::json() : nlohmann::json(error);
  const std::string text = j.dump(2) + "\n";
  AtomicFile f(path.string());
  f.write(text.data(), text.size());
  f.commit();
}

}  // namespace

std::string frame_map_name(int64_t index, double time) {
  return fmt::format("frame_{:06d}_{:.3f}s.anomaly.npy", index, time);
}

VideoDetectResult detect_video(Session& session, const VideoDetectOptions& o,
                               const std::function<void(const VideoFrameResult&)>& on_frame) {
  PIXOOD_CHECK(o.every >= 1, "--every: {} is not a positive number", o.every);
  PIXOOD_CHECK(!o.save_maps || !o.output.empty(), "--save-maps needs an output folder");
  const auto start = Clock::now();
  VideoDetectResult r;
  Decoder decoder(o.input);
  r.info = decoder.info();
  const fs::path out(o.output);
  std::ofstream csv;
  if (!o.output.empty()) {
    fs::create_directories(out);
    csv.open(out / "frames.csv", std::ios::trunc);
    PIXOOD_CHECK(csv.good(), "{}: cannot write", (out / "frames.csv").string());
    csv << "index,time_s,anomaly_max,anomaly_mean,detect_ms\n";
  }
  std::unique_ptr<Encoder> encoder;
  if (!o.video_out.empty()) {
    int w = 0, h = 0;
    overlay_size(r.info.width, r.info.height, o.caption, &w, &h);
    encoder = std::make_unique<Encoder>(o.video_out, w, h, o.encoder);
    r.encoder = encoder->codec_name();
  }

  detect::BoundedQueue<Picture> pictures(4);
  std::string encode_error;
  std::thread writer;
  if (encoder) {
    writer = std::thread([&] {
      try {
        while (std::optional<Picture> p = pictures.pop()) encoder->write(p->rgb, p->width, p->height, p->time);
      } catch (const std::exception& e) {
        encode_error = e.what();
        pictures.close();
      }
    });
  }
  // Whatever ends the stream (an error included), the writer is stopped and joined before its queue goes.
  struct Join {
    detect::BoundedQueue<Picture>& pictures;
    std::thread& writer;
    void now() {
      pictures.close();
      if (writer.joinable()) writer.join();
    }
    ~Join() { now(); }
  } join{pictures, writer};

  DecoderSource source(decoder, o.every);
  const detect::StreamResult sr = detect::detect_stream<DecodedFrame>(
      session, source, {o.live, o.queue}, [&](DecodedFrame& f, const Detection& d) {
        r.times.push_back(d.times);
        ++r.detected;
        if (csv.is_open()) {
          double sum = 0;
          float mx = 0;
          for (float v : d.anomaly) {
            sum += v;
            mx = std::max(mx, v);
          }
          csv << fmt::format("{},{:.6f},{:.6f},{:.6f},{:.3f}\n", f.index, f.time, mx,
                             sum / static_cast<double>(std::max<size_t>(d.anomaly.size(), 1)), d.times.total_ms);
          csv.flush();
        }
        if (o.save_maps)
          write_npy((out / frame_map_name(f.index, f.time)).string(),
                    Tensor::from_f32({d.height, d.width}, d.anomaly));
        if (encoder) {
          Picture p;
          overlay_frame(f.rgb, f.width, f.height, d, o.num_classes, o.caption, p.rgb, &p.width, &p.height);
          p.time = f.time;
          if (!pictures.push(std::move(p))) return false;  // the writer failed: encode_error says why
        }
        if (on_frame) on_frame({f.index, f.time, f.width, f.height, f.rgb, &d});
        if (o.progress) o.progress(f.index + 1, r.info.frames);
        return true;
      });
  const std::string& read_error = sr.read_error;
  join.now();
  if (encoder && encode_error.empty()) {
    try {
      encoder->finish();
    } catch (const Error& e) {
      encode_error = e.what();
    }
  }
  r.decoded = source.decoded.load();
  r.skipped = source.skipped.load();
  r.dropped = sr.dropped;
  r.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  const std::string error = !read_error.empty() ? read_error : encode_error;
  if (!o.output.empty()) write_summary(out / "video.json", o, r, error);
  if (!read_error.empty()) {
    const std::string where = o.output.empty() ? "" : " into " + o.output;
    fail("{}; the {} frame(s) before it were detected and written{}", read_error, r.detected, where);
  }
  PIXOOD_CHECK(encode_error.empty(), "{}", encode_error);
  return r;
}

}  // namespace pixood::video
