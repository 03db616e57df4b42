// Session.detect_video: video::detect_video (pixood_tools) as a StreamFrames iterator (stream_run.h) of
// (time in seconds, Detection).
#include <nanobind/nanobind.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>

#include "bindings.h"
#include "stream_run.h"
#include "video/detect_video.h"

namespace nb = nanobind;
using namespace nb::literals;

namespace pixood::py {

namespace {

struct VideoItem {
  double time;
  std::shared_ptr<Detection> d;
};
using VideoFrames = StreamFrames<VideoItem, video::VideoDetectResult>;

}  // namespace

nb::object detect_video(nb::handle session, const std::string& path, int every, bool live) {
  if (every < 1) throw ArgumentError("every: " + std::to_string(every) + " is not a positive number");
  video::VideoDetectOptions o;
  o.input = path, o.every = every, o.live = live;
  using Run = StreamRun<VideoItem, video::VideoDetectResult>;
  auto* frames = new VideoFrames(session, "detect_video", [o](Session& s, Run& run) {
    return video::detect_video(s, o, [&run](const video::VideoFrameResult& f) {
      run.push({f.time, std::make_shared<Detection>(*f.detection)});
    });
  });
  frames->to_python = [](VideoItem&& f) { return nb::make_tuple(f.time, PyDetection{std::move(f.d)}); };
  return nb::cast(frames, nb::rv_policy::take_ownership);
}

void bind_video(nb::module_& m) {
  nb::class_<VideoFrames> c(m, "VideoFrames",
                            "The frames of Session.detect_video as they are detected: iterate for (time in seconds, "
                            "Detection). close() (or leaving the loop) stops the decoder and frees the session.");
  bind_stream_protocol(c, "def __iter__(self) -> VideoFrames", "def __next__(self) -> tuple[float, Detection]",
                       "def __enter__(self) -> VideoFrames");
  c.def_prop_ro("stats", [](const VideoFrames& f) -> std::optional<nb::dict> {
    if (!f.result) return std::nullopt;
    nb::dict d;
    d["decoded"] = f.result->decoded, d["detected"] = f.result->detected, d["skipped"] = f.result->skipped;
    d["dropped"] = f.result->dropped, d["seconds"] = f.result->seconds;
    return d;
  },
     "Once the frames ran out: decoded, detected, skipped (every), dropped (live: to keep up with the source's\n"
     "clock) frames and the run's wall seconds; None before, or after a failed or stopped run.");
}

}  // namespace pixood::py
