#include "robotlog/log_writer.h"

#include <fmt/format.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <optional>
#include <thread>

#include "core/check.h"
#include "core/tensor.h"
#include "io/atomic_file.h"
#include "io/npy.h"
#include "detect/bounded_queue.h"
#include "detect/detect_folder.h"

namespace pixood::robotlog {

namespace fs = std::filesystem;

std::string LogWriter::topic_folder(const std::string& topic) {
  std::string out, part;
  const auto flush = [&] {
    if (!part.empty() && part != "." && part != "..") out += (out.empty() ? "" : "/") + part;
    part.clear();
  };
  for (char c : topic) {
    if (c == '/') {
      flush();
      continue;
    }
    const bool keep = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
                      c == '-' || c == '.';
    part += keep ? c : '_';
  }
  flush();
  return out.empty() ? "_" : out;
}

struct LogWriter::Impl {
  struct Item {
    LogFrame frame;
    Detection d;
  };
  McapDetectOptions o;
  std::vector<ImageTopic> topics;
  std::unique_ptr<McapWriter> mcap;
  std::vector<std::pair<uint16_t, uint16_t>> out_channels;  // per topic: T/anomaly, T/overlay
  std::unique_ptr<McapReader> copy;
  std::map<uint16_t, uint16_t> copy_channels;  // input → output
  std::optional<McapMessage> pending;
  bool copy_done = true;
  fs::path folder;
  std::ofstream csv;
  detect::BoundedQueue<Item> queue{4};
  std::thread thread;
  std::string error;
  std::atomic<bool> failed{false};
  uint64_t written = 0, copied = 0;

  Impl(const McapDetectOptions& options, const McapReader& input, const std::vector<ImageTopic>& t, uint64_t start,
       uint64_t end)
      : o(options), topics(t), folder(options.output) {
    if (!o.output.empty()) {
      for (const ImageTopic& topic : topics) fs::create_directories(folder / topic_folder(topic.topic));
      csv.open(folder / "frames.csv", std::ios::trunc);
      PIXOOD_CHECK(csv.good(), "{}: cannot write", (folder / "frames.csv").string());
      csv << "topic,index,log_time,stamp,anomaly_max,anomaly_mean,detect_ms\n";
    }
    if (!o.output_mcap.empty()) open_log(input, start, end);
    thread = std::thread([this] {
      try {
        while (std::optional<Item> item = queue.pop()) write(*item);
      } catch (const std::exception& e) {
        error = e.what();
        failed = true;
        queue.close();
      }
    });
  }

  void open_log(const McapReader& input, uint64_t start, uint64_t end) {
    std::set<std::string> outputs;
    for (const ImageTopic& t : topics) outputs.insert({t.topic + "/anomaly", t.topic + "/overlay"});
    if (o.copy_topics)
      for (const auto& [id, c] : input.channels())
        PIXOOD_CHECK(!outputs.count(c.topic),
                     "--copy-topics: {} already has a topic {}, which pixood would write into the output log "
                     "(detect on its source topic without copying, or on a log without pixood's outputs)",
                     input.path(), c.topic);
    mcap = std::make_unique<McapWriter>(o.output_mcap, o.writer);
    const auto image = ros_schema_text(RosImageKind::Image);
    const auto compressed = ros_schema_text(RosImageKind::Compressed);
    const uint16_t image_schema =
        mcap->add_schema(std::string(kImageType), "ros2msg", std::as_bytes(std::span(image)));
    const uint16_t compressed_schema =
        mcap->add_schema(std::string(kCompressedImageType), "ros2msg", std::as_bytes(std::span(compressed)));
    for (const ImageTopic& t : topics) {
      // The QoS the camera offered, so that `ros2 bag play` republishes the outputs the same way.
      const auto& meta = input.channels().at(t.channels.front()).metadata;
      const auto qos = meta.find("offered_qos_profiles");
      const std::map<std::string, std::string> m = {{"offered_qos_profiles", qos == meta.end() ? "" : qos->second}};
      const uint16_t anomaly = mcap->add_channel(t.topic + "/anomaly", image_schema, "cdr", m);
      out_channels.emplace_back(anomaly, mcap->add_channel(t.topic + "/overlay", compressed_schema, "cdr", m));
    }
    if (!o.copy_topics) return;
    copy = std::make_unique<McapReader>(o.input, McapReadOptions{o.keep_going});
    McapSelection all;
    all.start = start, all.end = end;
    for (const auto& [id, c] : copy->channels()) {
      uint16_t schema = 0;
      if (c.schema != nullptr) schema = mcap->add_schema(c.schema->name, c.schema->encoding, c.schema->data);
      copy_channels[id] = mcap->add_channel(c.topic, schema, c.message_encoding, c.metadata);
      all.channels.insert(id);
    }
    copy->select(all);
    copy_done = false;
  }

  // Copies the input's messages up to log time t (all of them: t = UINT64_MAX).
  void copy_until(uint64_t t) {
    while (!copy_done) {
      if (!pending) {
        McapMessage m;
        if (!copy->next(m)) {
          copy_done = true;
          return;
        }
        pending = std::move(m);
      }
      if (pending->log_time > t) return;
      mcap->write(copy_channels.at(pending->channel_id), pending->sequence, pending->log_time,
                  pending->publish_time, pending->data);
      ++copied;
      pending.reset();
    }
  }

  void write(const Item& it) {
    const LogFrame& f = it.frame;
    const Detection& d = it.d;
    const std::vector<uint8_t> png = encode_png(detect::overlay_picture(f.image, d, o.caption, o.num_classes));
    const auto png_bytes = std::as_bytes(std::span(png));
    if (mcap) {
      copy_until(f.log_time);
      const auto& [anomaly, overlay] = out_channels[f.topic];
      mcap->write(anomaly, f.sequence, f.log_time, f.publish_time, encode_ros_map(f.header, d.width, d.height, d.anomaly));
      mcap->write(overlay, f.sequence, f.log_time, f.publish_time, encode_ros_compressed(f.header, "png", png_bytes));
      written += 2;
    }
    if (o.output.empty()) return;
    const std::string& topic = topics[f.topic].topic;
    const fs::path stem = folder / topic_folder(topic) / format_log_time(f.log_time);
    write_npy(stem.string() + ".anomaly.npy", Tensor::from_f32({d.height, d.width}, d.anomaly));
    write_file_atomic(stem.string() + ".overlay.png", png_bytes);
    double sum = 0;
    float mx = 0;
    for (float v : d.anomaly) {
      sum += v;
      mx = std::max(mx, v);
    }
    csv << fmt::format("{},{},{},{}.{:09d},{:.6f},{:.6f},{:.3f}\n", topic, f.index, format_log_time(f.log_time),
                       f.header.sec, f.header.nanosec, mx,
                       sum / static_cast<double>(std::max<size_t>(d.anomaly.size(), 1)), d.times.total_ms);
    csv.flush();
  }

  void stop() {
    queue.close();
    if (thread.joinable()) thread.join();
  }
};

LogWriter::LogWriter(const McapDetectOptions& options, const McapReader& input,
                     const std::vector<ImageTopic>& topics, uint64_t start, uint64_t end)
    : impl_(std::make_unique<Impl>(options, input, topics, start, end)) {}

LogWriter::~LogWriter() { impl_->stop(); }

bool LogWriter::put(LogFrame&& frame, const Detection& detection) {
  if (impl_->failed) return false;
  return impl_->queue.push({std::move(frame), detection});
}

void LogWriter::finish(bool input_failed) {
  Impl& m = *impl_;
  m.stop();
  PIXOOD_CHECK(m.error.empty(), "{}", m.error);
  if (!m.mcap) return;
  try {
    m.copy_until(UINT64_MAX);
  } catch (const Error&) {
    if (!input_failed) throw;  // the input's own error is reported by the caller
  }
  m.mcap->finish();
}

uint64_t LogWriter::written() const { return impl_->written; }
uint64_t LogWriter::copied() const { return impl_->copied; }

}  // namespace pixood::robotlog
