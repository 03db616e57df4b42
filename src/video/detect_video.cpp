// The three-stage video pipeline: a reader thread (Decoder), the caller's thread (Session::detect and the
// per-frame files), a writer thread (Encoder), joined by bounded queues.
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
#include "video/bounded_queue.h"
#include "video/overlay.h"

namespace pixood::video {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

struct Item {
  DecodedFrame frame;
  std::optional<std::string> error;  // the reader failed here: every frame before it is in the queue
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

  BoundedQueue<Item> frames(o.live ? 1 : o.queue);
  BoundedQueue<Picture> pictures(4);
  std::atomic<int64_t> decoded{0}, skipped{0};
  std::string encode_error;
  std::thread reader([&] {
    try {
      std::optional<double> first;
      const auto wall0 = Clock::now();
      for (;;) {
        DecodedFrame f;
        const bool wanted = decoded.load() % o.every == 0;
        if (!decoder.next(f, wanted)) break;
        ++decoded;
        if (!wanted) {
          ++skipped;
          continue;
        }
        if (o.live) {  // a file plays at its own rate; a live source waits here no longer than its clock
          if (!first) first = f.time;
          std::this_thread::sleep_until(wall0 + std::chrono::duration_cast<Clock::duration>(
                                                    std::chrono::duration<double>(f.time - *first)));
          if (!frames.push_latest({std::move(f), {}})) return;
        } else if (!frames.push({std::move(f), {}})) {
          return;
        }
      }
    } catch (const std::exception& e) {
      frames.push({{}, std::string(e.what())});
    }
    frames.close();
  });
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
  // Whatever ends the loop (an error included), both threads are stopped and joined before the queues go.
  struct Join {
    BoundedQueue<Item>& frames;
    BoundedQueue<Picture>& pictures;
    std::thread &reader, &writer;
    void now() {
      pictures.close();
      if (writer.joinable()) writer.join();
      frames.close();
      if (reader.joinable()) reader.join();
    }
    ~Join() { now(); }
  } join{frames, pictures, reader, writer};

  std::string read_error;
  Detection d;
  while (std::optional<Item> item = frames.pop()) {
    if (item->error) {
      read_error = *item->error;
      break;
    }
    const DecodedFrame& f = item->frame;
    session.detect(ImageView::rgb8(f.rgb.data(), f.width, f.height), d);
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
      write_npy((out / frame_map_name(f.index, f.time)).string(), Tensor::from_f32({d.height, d.width}, d.anomaly));
    if (encoder) {
      Picture p;
      overlay_frame(f.rgb, f.width, f.height, d, o.num_classes, o.caption, p.rgb, &p.width, &p.height);
      p.time = f.time;
      if (!pictures.push(std::move(p))) break;  // the writer failed: encode_error says why
    }
    if (on_frame) on_frame({f.index, f.time, f.width, f.height, f.rgb, &d});
    if (o.progress) o.progress(f.index + 1, r.info.frames);
  }
  join.now();
  if (encoder && encode_error.empty()) {
    try {
      encoder->finish();
    } catch (const Error& e) {
      encode_error = e.what();
    }
  }
  r.decoded = decoded.load();
  r.skipped = skipped.load();
  r.dropped = frames.dropped();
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
