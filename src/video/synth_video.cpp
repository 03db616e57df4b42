#include "video/synth_video.h"

#include "core/check.h"
#include "pixood/numbers.h"
#include "synth/noise.h"
#include "video/encoder.h"

namespace pixood::video {

std::string write_synth_video(const std::string& path, const SynthVideoOptions& o,
                              const std::function<void(int, int)>& progress) {
  const int w = o.width > 0 ? o.width : synth_default_width(o.kind);
  const int h = o.height > 0 ? o.height : synth_default_height(o.kind);
  check_in_range(o.frames, "synth --video: --frames", 1, kMaxSynthVideoFrames);
  check_in_range(o.fps, "synth --video: --fps", 0.001, 1000);
  check_in_range(w, "synth --video: --width", 32, 8192);
  check_in_range(h, "synth --video: --height", 32, 8192);
  Encoder enc(path, w, h);
  for (int i = 0; i < o.frames; ++i) {
    // The video's own seeds (0x766964 = "vid"), apart from the dataset's frames.
    const uint64_t seed = synth::mix64(synth::mix64(o.seed) ^ (0x766964ull << 40) ^ static_cast<uint64_t>(i));
    const SynthFrame f = render_synth_frame(o.kind, w, h, seed, o.anomalies);
    enc.write(f.rgb, f.width, f.height, i / o.fps);
    if (progress) progress(i + 1, o.frames);
  }
  enc.finish();
  return enc.codec_name();
}

}  // namespace pixood::video
