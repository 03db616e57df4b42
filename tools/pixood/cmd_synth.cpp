// `pixood synth`: writes a procedural city or railway world in the Cityscapes / RailSem19 layouts, with an optional
// anomaly split (LostAndFound layout / OSDaR-AR-style masks) for `pixood fit` and `pixood eval`.
#include <fmt/format.h>

#include <chrono>

#include "cli_util.h"
#include "commands.h"
#include "progress.h"
#include "synth/synth.h"
#ifdef PIXOOD_HAVE_VIDEO
#include "video/synth_video.h"
#endif

namespace pixood::cli {

void add_synth_command(CLI::App& app) {
  auto o = std::make_shared<SynthOptions>();
  auto kind = std::make_shared<std::string>("city");
  auto video = std::make_shared<std::string>();
  auto fps = std::make_shared<double>(10);
  auto* cmd = app.add_subcommand(
      "synth", "Generate a synthetic world (city streets or railway lines) in the real dataset layouts, optionally "
               "with an anomaly split of unknown objects on the road / track (docs/synthetic-world.md)");
  cmd->add_option("-o,--out,--output", o->out, "Output folder (new, empty, or an earlier synth output, which is replaced)")->required();
  cmd->add_option("--kind", *kind, "city (Cityscapes + LostAndFound layouts) or rail (RailSem19 + OSDaR-AR-style masks)");
  cmd->add_option("--frames", o->frames, "Training frames (default 60)");
  cmd->add_option("--val-frames", o->val_frames, "Validation frames (default: frames / 5, at least 1)");
  cmd->add_flag("--anomalies", o->anomalies, "Also write the anomaly split under <out>/anomalies");
  cmd->add_option("--anomaly-frames", o->anomaly_frames, "Anomaly frames (default: frames / 3, at least 1)");
  cmd->add_option("--seed", o->seed, "Random seed (same seed, same bytes)");
  cmd->add_option("--width", o->width, "Frame width (default 640)");
  cmd->add_option("--height", o->height, "Frame height (default: city 320, rail 360)");
  cmd->add_option("--video", *video,
                  "Also write a stand-in drive for `pixood detect --input`: --frames synthetic frames (independent "
                  "scenes; objects on the road with --anomalies) as a video at --fps frames/s (.mp4, .mkv, .avi)");
  cmd->add_option("--fps", *fps, "Frames per second of the --video (default 10; up to 1000)");
  cmd->callback([o, kind, video, fps, cmd] {
    o->kind = parse_synth_kind(*kind);
    if (!(*fps > 0 && *fps <= 1000)) fail("--fps: {} is not in (0, 1000]", *fps);
    if (cmd->count("--fps") > 0 && video->empty()) fail("--fps applies to --video only");
    check_output_folder(o->out, "--out");
    if (!video->empty()) check_output_file(*video, "--video");
#ifndef PIXOOD_HAVE_VIDEO
    if (!video->empty()) fail("--video: this build writes no video (configured with -DPIXOOD_VIDEO=OFF: no FFmpeg)");
#endif
    (void)plan_synthetic_world(*o);
    if (checks_only()) return;
    const auto start = std::chrono::steady_clock::now();
    std::unique_ptr<Progress> progress;
    const SynthSummary s = write_synthetic_world(*o, [&](int done, int total) {
      if (!progress) progress = std::make_unique<Progress>("synth", total);
      progress->tick(done);
    });
    if (progress) progress->finish();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    fmt::print("wrote {} ({} {}x{}: {} train, {} val frames) in {:.1f} s\n", s.root, *kind, s.width, s.height, s.train,
               s.val, seconds);
    if (!s.anomaly_root.empty()) fmt::print("wrote {} ({} anomaly frames)\n", s.anomaly_root, s.anomaly);
#ifdef PIXOOD_HAVE_VIDEO
    if (!video->empty()) {
      video::SynthVideoOptions v;
      v.kind = o->kind;
      v.width = s.width, v.height = s.height, v.frames = s.train, v.anomalies = o->anomalies, v.seed = o->seed;
      v.fps = *fps;
      Progress bar("video", v.frames);
      const std::string codec = video::write_synth_video(*video, v, [&](int done, int) { bar.tick(done); });
      bar.finish();
      fmt::print("wrote {} ({} frames, {}x{} at {} frames/s, {})\n", *video, v.frames, v.width, v.height, v.fps, codec);
    }
#endif
  });
}

}  // namespace pixood::cli
