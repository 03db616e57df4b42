#include "robotlog/log_topics.h"

#include <fmt/format.h>

#include <algorithm>
#include <map>

#include "core/check.h"

namespace pixood::robotlog {

namespace {

bool ros2_schema(const McapChannel& c) {
  return c.schema != nullptr && (c.schema->encoding == "ros2msg" || c.schema->encoding == "ros2idl") &&
         c.message_encoding == "cdr";
}

constexpr uint64_t kNs = 1'000'000'000;
constexpr uint64_t kEpochFrom = 1'000'000'000;  // seconds: a bound from here on is a ROS time

}  // namespace

std::vector<ImageTopic> image_topics(const McapReader& reader) {
  std::map<std::string, ImageTopic> by_name;
  for (const auto& [id, c] : reader.channels()) {
    if (!ros2_schema(c)) continue;
    const auto kind = ros_image_kind(c.schema->name);
    if (!kind) continue;
    ImageTopic& t = by_name[c.topic];
    t.topic = c.topic, t.kind = *kind;
    t.channels.push_back(id);
    t.messages += c.messages;
  }
  std::vector<ImageTopic> out;
  for (auto& [name, t] : by_name) out.push_back(std::move(t));
  return out;
}

std::string topic_listing(const std::vector<ImageTopic>& topics) {
  if (topics.empty()) return "  (none)";
  size_t width = 0;
  for (const ImageTopic& t : topics) width = std::max(width, t.topic.size());
  std::string s;
  for (const ImageTopic& t : topics)
    s += fmt::format("{}  {:<{}}  {:<31}  {} message(s)", s.empty() ? "" : "\n", t.topic, width, ros_type_name(t.kind),
                     t.messages);
  return s;
}

std::vector<ImageTopic> resolve_topics(const McapReader& reader, const std::vector<std::string>& names) {
  const std::vector<ImageTopic> images = image_topics(reader);
  std::vector<ImageTopic> out;
  for (const std::string& name : names) {
    if (std::any_of(out.begin(), out.end(), [&](const ImageTopic& t) { return t.topic == name; })) continue;
    const auto it = std::find_if(images.begin(), images.end(), [&](const ImageTopic& t) { return t.topic == name; });
    if (it != images.end()) {
      out.push_back(*it);
      continue;
    }
    // Not an image topic: say why, from its first channel.
    const McapChannel* channel = nullptr;
    for (const auto& [id, c] : reader.channels())
      if (c.topic == name) {
        channel = &c;
        break;
      }
    if (channel == nullptr)
      fail("{}: no topic '{}'; the image topics of this log are:\n{}", reader.path(), name,
           topic_listing(images));
    if (channel->schema == nullptr)
      fail("{}: topic '{}' has no schema (schema id {}), so its messages cannot be decoded", reader.path(), name,
           channel->schema_id);
    if (!ros2_schema(*channel))
      fail("{}: topic '{}' has schema encoding '{}' and message encoding '{}'; pixood reads ROS 2 messages (schema "
           "encoding ros2msg or ros2idl, message encoding cdr)", reader.path(), name, channel->schema->encoding,
           channel->message_encoding);
    fail("{}: topic '{}' holds {} messages, not images ({} or {}); the image topics of this log are:\n{}",
         reader.path(), name, channel->schema->name, kImageType, kCompressedImageType, topic_listing(images));
  }
  return out;
}

uint64_t parse_time_bound(const std::string& text, uint64_t log_start, uint64_t if_empty, const std::string& option) {
  if (text.empty()) return if_empty;
  const auto bad = [&] {
    fail("{}: '{}' is not a time (seconds from the log's first message, e.g. 12.5, or a ROS time in seconds since "
         "the epoch, e.g. 1700000000.25)", option, text);
  };
  const size_t dot = text.find('.');
  const std::string whole = text.substr(0, dot);
  const std::string frac = dot == std::string::npos ? "" : text.substr(dot + 1);
  if (whole.empty() && frac.empty()) bad();
  const auto digits = [](const std::string& s) { return std::all_of(s.begin(), s.end(), ::isdigit); };
  if (!digits(whole) || !digits(frac) || whole.size() > 11 || frac.size() > 9) bad();
  const uint64_t sec = whole.empty() ? 0 : std::stoull(whole);
  PIXOOD_CHECK(sec < UINT64_MAX / kNs, "{}: '{}' lies past the largest log time (about 18446744073 s)", option, text);
  uint64_t ns = 0;
  for (size_t i = 0; i < 9; ++i) ns = ns * 10 + (i < frac.size() ? static_cast<uint64_t>(frac[i] - '0') : 0);
  const uint64_t t = sec * kNs + ns;
  if (sec >= kEpochFrom) return t;
  PIXOOD_CHECK(log_start <= UINT64_MAX - t, "{}: {} s from the log's start lies past the largest log time", option,
               text);
  return log_start + t;
}

std::string format_log_time(uint64_t t) { return fmt::format("{}.{:09d}", t / kNs, t % kNs); }

}  // namespace pixood::robotlog
