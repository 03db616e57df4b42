// The log as a frame source of detect/frame_stream.h (decoding in the reader thread), detection in the caller's,
// outputs in LogWriter's.
#include "robotlog/detect_mcap.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>

#include "core/check.h"
#include "io/atomic_file.h"
#include "robotlog/log_writer.h"
#include "detect/frame_stream.h"

namespace pixood::robotlog {

namespace fs = std::filesystem;

namespace {

// The selected messages, decoded to planar RGB; with keep_going an undecodable message is skipped and listed.
class LogSource : public detect::FrameSource<LogFrame> {
 public:
  LogSource(McapReader& reader, const std::vector<ImageTopic>& topics, uint64_t start, bool keep_going)
      : reader_(reader), topics_(topics), start_(start), keep_going_(keep_going) {
    for (size_t i = 0; i < topics.size(); ++i)
      for (uint16_t c : topics[i].channels) topic_of_[c] = i;
  }

  bool next(LogFrame& f) override {
    McapMessage m;
    while (reader_.next(m)) {
      ++read_;
      const size_t t = topic_of_.at(m.channel_id);
      const std::string what = fmt::format("{}: {} message {} (log time {})", reader_.path(), topics_[t].topic,
                                           m.index, format_log_time(m.log_time));
      try {
        RosImage img = decode_ros_image(topics_[t].kind, m.data, what);
        f.image = to_rgb(img.image);
        f.header = std::move(img.header);
      } catch (const Error& e) {
        if (!keep_going_) throw;
        std::lock_guard lock(mutex_);
        skipped_.push_back({0, e.what()});
        continue;
      }
      f.time = static_cast<double>(m.log_time - std::min(m.log_time, start_)) * 1e-9;
      f.log_time = m.log_time, f.publish_time = m.publish_time, f.sequence = m.sequence;
      f.topic = t, f.index = m.index, f.read = read_;
      return true;
    }
    return false;
  }
  std::vector<McapDamage> skipped() {
    std::lock_guard lock(mutex_);
    return skipped_;
  }

 private:
  McapReader& reader_;
  const std::vector<ImageTopic>& topics_;
  uint64_t start_;
  bool keep_going_;
  std::map<uint16_t, size_t> topic_of_;
  int64_t read_ = 0;
  std::mutex mutex_;
  std::vector<McapDamage> skipped_;  // offset 0: the message names its log time
};

void write_summary(const fs::path& path, const McapDetectOptions& o, const McapDetectResult& r,
                   const std::string& error) {
  nlohmann::json topics = nlohmann::json::array();
  for (const McapTopicResult& t : r.topics)
    topics.push_back({{"topic", t.topic}, {"type", ros_type_name(t.kind)}, {"detected", t.detected}});
  nlohmann::json skipped = nlohmann::json::array();
  for (const McapDamage& d : r.skipped) skipped.push_back(d.message);
  nlohmann::json j = {{"input", o.input}, {"topics", topics}, {"start", format_log_time(r.start)},
                      {"end", format_log_time(r.end)}, {"every", o.every}, {"live", o.live},
                      {"indexed", r.indexed}, {"selected", r.selected}, {"detected", r.detected},
                      {"dropped", r.dropped}, {"skipped", skipped}, {"output_mcap", o.output_mcap},
                      {"written", r.written}, {"copied", r.copied}, {"seconds", r.seconds}};
  j["error"] = error.empty() ? nlohmann::json() : nlohmann::json(error);
  write_file_atomic(path.string(), j.dump(2) + "\n");
}

}  // namespace

bool is_mcap_input(const std::string& path) {
  return path.size() > 5 && path.compare(path.size() - 5, 5, ".mcap") == 0;
}

std::string bag_folder_log(const std::string& path) {
  std::error_code ec;
  if (!fs::is_directory(path, ec) || !fs::exists(fs::path(path) / "metadata.yaml", ec)) return "";
  std::vector<std::string> logs;
  for (const auto& e : fs::directory_iterator(path, ec))
    if (e.is_regular_file(ec) && is_mcap_input(e.path().string())) logs.push_back(e.path().string());
  std::sort(logs.begin(), logs.end());
  if (logs.empty()) return "";
  std::string list;
  for (const std::string& l : logs) list += "\n  " + l;
  PIXOOD_CHECK(logs.size() == 1, "{} is a rosbag2 bag split into {} MCAP files; detect each with option input FILE:{}", path,
               logs.size(), list);
  return logs.front();
}

std::vector<ImageTopic> list_image_topics(const std::string& path) { return image_topics(McapReader(path)); }

McapDetectResult detect_mcap(Session& session, const McapDetectOptions& options,
                             const std::function<void(const McapFrameResult&)>& on_frame) {
  McapDetectOptions o = options;
  if (const std::string log = bag_folder_log(o.input); !log.empty()) o.input = log;
  PIXOOD_CHECK(o.every >= 1, "option every: {} is not a positive number", o.every);
  PIXOOD_CHECK(!o.topics.empty(), "{}: no topic to detect (option topic)", o.input);
  const auto t0 = std::chrono::steady_clock::now();
  McapReader reader(o.input, {o.keep_going});
  const std::vector<ImageTopic> topics = resolve_topics(reader, o.topics);
  McapDetectResult r;
  r.indexed = reader.indexed();
  const uint64_t log_start = reader.message_start_time();
  r.start = parse_time_bound(o.start, log_start, log_start, "option start");
  r.end = parse_time_bound(o.end, log_start, reader.message_end_time(), "option end");
  PIXOOD_CHECK(r.start <= r.end, "option start {} lies after option end {} (log times {} > {})", o.start, o.end,
               format_log_time(r.start), format_log_time(r.end));
  McapSelection sel;
  sel.start = r.start, sel.end = r.end, sel.every = o.every;
  std::string names;
  for (const ImageTopic& t : topics) {
    sel.channels.insert(t.channels.begin(), t.channels.end());
    r.topics.push_back({t.topic, t.kind, 0});
    names += (names.empty() ? "" : ", ") + t.topic;
  }
  reader.select(sel);
  r.selected = static_cast<int64_t>(reader.selected());
  PIXOOD_CHECK(r.selected > 0, "{}: no message of {} between log times {} and {} (the log spans {} .. {})", o.input,
               names, format_log_time(r.start), format_log_time(r.end), format_log_time(log_start),
               format_log_time(reader.message_end_time()));

  std::unique_ptr<LogWriter> writer;
  if (!o.output.empty() || !o.output_mcap.empty())
    writer = std::make_unique<LogWriter>(o, reader, topics, r.start, r.end);
  LogSource source(reader, topics, r.start, o.keep_going);
  detect::StreamResult sr;
  std::exception_ptr stopped;  // an exception from on_frame or the detector: outputs are still finished
  try {
    sr = detect::detect_stream<LogFrame>(session, source, {o.live, o.queue}, [&](LogFrame& f, const Detection& d) {
      r.times.push_back(d.times);
      ++r.detected;
      ++r.topics[f.topic].detected;
      if (on_frame) on_frame({f.log_time, topics[f.topic].topic, f.index, &f.header, &f.image, &d});
      if (o.progress) o.progress(f.read, r.selected, f.log_time);
      return !writer || writer->put(std::move(f), d);
    });
  } catch (...) {
    stopped = std::current_exception();
  }
  r.dropped = sr.dropped;
  std::string error = sr.read_error;
  if (writer) {
    try {
      writer->finish(!sr.read_error.empty() || stopped != nullptr);
      r.written = writer->written(), r.copied = writer->copied();
    } catch (const Error& e) {
      if (error.empty()) error = e.what();
    }
  }
  r.skipped = reader.damage();
  for (McapDamage& d : source.skipped()) r.skipped.push_back(std::move(d));
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!o.output.empty()) write_summary(fs::path(o.output) / "mcap.json", o, r, error);
  if (stopped) std::rethrow_exception(stopped);
  if (!sr.read_error.empty()) {
    std::string where = o.output.empty() ? "" : " into " + o.output;
    if (!o.output_mcap.empty()) where += (where.empty() ? " into " : " and ") + o.output_mcap;
    fail("{}; the {} message(s) before it were detected{}{}", sr.read_error, r.detected,
         writer ? " and written" : "", where);
  }
  PIXOOD_CHECK(error.empty(), "{}", error);
  return r;
}

}  // namespace pixood::robotlog
