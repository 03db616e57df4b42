// `pixood detect` over a ROS 2 log (MCAP) as a library call (the CLI and the Python module): the image topics'
// messages in log time order, decoded ahead in the reader thread of detect/frame_stream.h (the pipeline video inputs
// use: --live paces by log time), detected in the calling thread, their outputs written by a writer thread.
//
// Outputs (docs/robot-logs.md):
// - output_mcap: per input topic T, T/anomaly (sensor_msgs/msg/Image, 32FC1, the map at the image's size) and
//   T/overlay (sensor_msgs/msg/CompressedImage, PNG: the picture of NAME.overlay.png), each message with the input
//   message's header (stamp, frame id), log time, publish time and sequence; zstd chunks, indexed, with the ROS 2
//   schemas. copy_topics copies every message of the input within the window too, in log time order.
// - output (a folder): frames.csv (one row per detected message, appended as they finish), and per message
//   TOPIC/SEC.NSEC.anomaly.npy and .overlay.png, named by the topic and the log time; mcap.json at the end.
// Errors: a bad log, topic or window throws before any frame. Damage found later (robotlog/mcap_reader.h) throws
// after every message before it was detected and written, the output log finished so that it opens; with
// keep_going damaged chunks and undecodable messages are skipped and listed in the result.
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "io/visualize.h"
#include "pixood/session.h"
#include "robotlog/log_topics.h"
#include "robotlog/mcap_writer.h"

namespace pixood::robotlog {

// By name: a path ending in .mcap.
bool is_mcap_input(const std::string& path);
// A rosbag2 bag folder (metadata.yaml beside .mcap files): its one .mcap file; "" for any other path. A bag split
// into several files is an Error listing them (each is a log of its own: --input one of them).
std::string bag_folder_log(const std::string& path);

struct McapDetectOptions {
  std::string input;                // an .mcap file, or a rosbag2 bag folder holding one
  std::vector<std::string> topics;  // image topics to detect (at least one)
  std::string start, end;           // parse_time_bound's forms; "" = the log's ends
  int every = 1;                    // every N-th message of each topic
  bool live = false;                // keep the log's clock, dropping frames the detector has no time for
  bool keep_going = false;          // skip damaged chunks and undecodable messages (listed in the result)
  std::string output;               // folder ("" = none)
  std::string output_mcap;          // file ("" = none)
  bool copy_topics = false;         // output_mcap: also every input message in the window
  // The overlay picture (output, output_mcap): the session must fill class maps.
  OverlayCaption caption;
  int num_classes = 0;
  size_t queue = 4;  // decoded frames kept ahead of the detector
  McapWriterOptions writer;
  // After each detected message: (messages read so far — dropped and skipped ones too —, selected, its log time).
  std::function<void(int64_t done, int64_t total, uint64_t log_time)> progress;
};

struct McapFrameResult {
  uint64_t log_time = 0;
  std::string_view topic;
  int64_t index = 0;  // among the topic's selected messages
  const RosHeader* header = nullptr;
  const Image* image = nullptr;  // the decoded message, planar float RGB
  const Detection* detection = nullptr;
};

struct McapTopicResult {
  std::string topic;
  RosImageKind kind = RosImageKind::Image;
  int64_t detected = 0;
};

struct McapDetectResult {
  std::vector<McapTopicResult> topics;
  uint64_t start = 0, end = 0;  // the window, in log time
  bool indexed = false;         // read through the log's index
  int64_t selected = 0;         // messages in the window (after every)
  int64_t detected = 0, dropped = 0;
  std::vector<McapDamage> skipped;  // keep_going: damaged chunks and undecodable messages
  uint64_t written = 0, copied = 0;  // messages in output_mcap
  double seconds = 0;
  std::vector<StageTimes> times;
};

// Calls on_frame (if set) in the calling thread after each detection; an exception from it stops the run.
McapDetectResult detect_mcap(Session& session, const McapDetectOptions& options,
                             const std::function<void(const McapFrameResult&)>& on_frame = {});

// The image topics of a log, for the listing shown without --topic.
std::vector<ImageTopic> list_image_topics(const std::string& path);

}  // namespace pixood::robotlog
