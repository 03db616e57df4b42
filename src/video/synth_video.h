// `pixood synth --video FILE`: a stand-in drive for `pixood detect --input` where no recording can be shipped —
// synthetic frames (synth/synth.h, independent scenes, with unknown objects on the road when asked) encoded as a
// video at a fixed frame rate.
#pragma once
#include <cstdint>
#include <functional>
#include <string>

#include "synth/synth.h"

namespace pixood::video {

inline constexpr int kMaxSynthVideoFrames = 1'000'000;  // a day at 10 fps

struct SynthVideoOptions {
  SynthKind kind = SynthKind::City;
  int width = 0, height = 0;  // 0: the kind's default
  int frames = 60;
  double fps = 10;
  bool anomalies = false;
  uint64_t seed = 0;
};

// Renders and encodes frame by frame (the same bytes for the same options); returns the encoder's name.
std::string write_synth_video(const std::string& path, const SynthVideoOptions& options,
                              const std::function<void(int done, int total)>& progress = {});

}  // namespace pixood::video
