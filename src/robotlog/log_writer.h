// The outputs of detect_mcap (robotlog/detect_mcap.h), written in a thread of their own: the output log
// (T/anomaly, T/overlay, and with copy_topics the input's messages merged in log time order) and the folder
// (frames.csv, TOPIC/SEC.NSEC.anomaly.npy and .overlay.png).
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pixood/image.h"
#include "robotlog/detect_mcap.h"

namespace pixood::robotlog {

// One decoded message on its way through the pipeline (detect/frame_stream.h's Frame).
struct LogFrame {
  double time = 0;  // seconds from the window's start: the --live clock
  uint64_t log_time = 0, publish_time = 0;
  uint32_t sequence = 0;
  size_t topic = 0;  // into the resolved topics
  int64_t index = 0;
  int64_t read = 0;  // messages the source had read when it delivered this one (skipped ones included)
  RosHeader header;
  Image image;
  ImageView view() const { return image; }
};

class LogWriter {
 public:
  LogWriter(const McapDetectOptions& options, const McapReader& input, const std::vector<ImageTopic>& topics,
            uint64_t start, uint64_t end);
  ~LogWriter();
  LogWriter(const LogWriter&) = delete;
  LogWriter& operator=(const LogWriter&) = delete;

  // Queues the frame's outputs; false once the writer has failed (finish() then throws why).
  bool put(LogFrame&& frame, const Detection& detection);
  // Writes what is queued, copies the rest of the window (copy_topics) and finishes the files; throws the writer's
  // error. input_failed: the input was damaged, so copying stops quietly where the damage begins.
  void finish(bool input_failed);
  uint64_t written() const;
  uint64_t copied() const;

  // A topic's folder under the output: the topic without its leading '/', characters other than letters, digits,
  // '_', '-', '.' and '/' replaced by '_', no empty, '.' or '..' parts.
  static std::string topic_folder(const std::string& topic);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pixood::robotlog
