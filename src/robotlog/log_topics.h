// What `pixood detect` needs to know of a log before it reads a message: its image topics (the listing shown
// without --topic), the channels of the topics asked for (checked: they exist, are ROS 2 CDR, are images), and
// the time window of --start / --end.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "robotlog/mcap_reader.h"
#include "robotlog/ros_image.h"

namespace pixood::robotlog {

struct ImageTopic {
  std::string topic;
  RosImageKind kind = RosImageKind::Image;
  std::vector<uint16_t> channels;  // a topic may span several channel records
  uint64_t messages = 0;
};

// The topics of ROS 2 image messages (schema sensor_msgs/msg/Image or CompressedImage, encoding cdr), by name.
std::vector<ImageTopic> image_topics(const McapReader& reader);
// "  /camera/image_raw  sensor_msgs/msg/Image  120 message(s)" lines (no newline after the last), or "  (none)".
std::string topic_listing(const std::vector<ImageTopic>& topics);
// The image topics named; an Error naming the log for a topic that does not exist (listing those that do), one that
// is not ROS 2 CDR (its schema and message encodings), or one that holds no images (its type).
std::vector<ImageTopic> resolve_topics(const McapReader& reader, const std::vector<std::string>& names);

// --start / --end: "" (the log's own start or end), seconds from the log's first message ("12.5"), or a ROS time in
// seconds since the epoch ("1700000000.25", anything from 10^9 s on), exact to the nanosecond. Errors name
// `option`.
uint64_t parse_time_bound(const std::string& text, uint64_t log_start, uint64_t if_empty, const std::string& option);
// A log time as "1700000000.250000000" (seconds.nanoseconds).
std::string format_log_time(uint64_t t);

}  // namespace pixood::robotlog
