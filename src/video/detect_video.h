// `pixood detect` over a video file, a stream or a camera, as a library call (the CLI and language bindings):
// decode (ahead, in its own thread) → detect (the calling thread, one pixood::Session) → encode the overlay video
// (its own thread), joined by bounded queues.
//
// Outputs under `output` (when not empty): frames.csv (one row per detected frame: index, time, max and mean
// anomaly, detect ms; appended as frames finish), with save_maps per frame frame_IIIIII_T.TTTs.anomaly.npy
// (the frame's index and time in seconds), and video.json (the counts, written at the end, also after an error).
// Frames: every `every`-th decoded frame is detected (index % every == 0). live: the source's clock is kept — a
// file is read at its own frame rate, and a frame still waiting when a newer one arrives is dropped (counted);
// otherwise no frame is dropped and the decoder waits for the detector.
// Errors: a bad input throws before any frame; corrupt or truncated data throws after every good frame before it
// was detected, written and encoded (the overlay video is finished, so it plays), naming the input and counts.
#pragma once
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "io/visualize.h"
#include "pixood/session.h"
#include "video/decoder.h"
#include "video/encoder.h"

namespace pixood::video {

struct VideoDetectOptions {
  std::string input;           // a video file, a URL or a /dev/video* camera
  std::string output;          // output folder ("" = none)
  std::string video_out;       // overlay video file ("" = none)
  int every = 1;               // detect every N-th decoded frame
  bool live = false;           // keep up with the source's clock by dropping frames
  bool save_maps = false;      // per-frame anomaly maps (.npy) under output
  // The overlay video's picture (video/overlay.h): the threshold and what the score is over. The session should
  // make class maps (DetectorOptions::class_map) for the scoring region's line and dimming.
  OverlayCaption caption;
  int num_classes = 0;         // the model's class count (the scoring region)
  size_t queue = 8;            // decoded frames kept ahead of the detector (live: 1, the newest)
  EncoderOptions encoder;
  // After each detected frame: (source frames seen so far, the source's frame count or -1).
  std::function<void(int64_t done, int64_t total)> progress;
};

struct VideoFrameResult {
  int64_t index = 0;  // in the source, counting every decoded frame
  double time = 0;    // seconds from the source's start
  int width = 0, height = 0;
  std::span<const uint8_t> rgb;  // the decoded frame, [height, width, 3]
  const Detection* detection = nullptr;
};

struct VideoDetectResult {
  VideoInfo info;
  int64_t decoded = 0;   // frames the decoder delivered
  int64_t detected = 0;  // frames detected (and written)
  int64_t skipped = 0;   // frames left out by `every`
  int64_t dropped = 0;   // frames dropped to keep up (live)
  double seconds = 0;    // wall time of the whole run
  std::string encoder;   // the overlay video's codec, when written
  std::vector<StageTimes> times;
};

// Calls `on_frame` (if set) in the calling thread after each detection; an exception from it stops the run and
// is rethrown.
VideoDetectResult detect_video(Session& session, const VideoDetectOptions& options,
                               const std::function<void(const VideoFrameResult&)>& on_frame = {});

// The map file name of a frame: "frame_000012_0.400s.anomaly.npy".
std::string frame_map_name(int64_t index, double time);

}  // namespace pixood::video
