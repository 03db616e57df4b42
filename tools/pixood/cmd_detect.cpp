// `pixood detect`: anomaly maps, overlays and class maps for one image or a folder tree (run/detect_folder.h), or
// a video file, stream or camera (video/detect_video.h).
#include <fmt/format.h>

#include <chrono>
#include <memory>

#include "cli_util.h"
#include "commands.h"
#include "pixood/detector.h"
#include "progress.h"
#include "run/detect_folder.h"
#ifdef PIXOOD_HAVE_VIDEO
#include "video/detect_video.h"
#endif
#include "video/source.h"

namespace pixood::cli {

namespace {

struct DetectArgs {
  std::string model, input, output = "detect-out";
  DetectorOptions options;
  float threshold = -1;
  bool save_classes = false, save_heatmap = false, keep_going = false;
  std::string video_out;
  int every = 1;
  bool live = false, save_maps = false;
};

// Options of one kind of input only, refused for the other (rather than silently ignored).
void check_input_options(const DetectArgs& a, bool video) {
  const std::vector<std::pair<const char*, bool>> video_only = {
      {"--video-out", !a.video_out.empty()}, {"--every", a.every != 1}, {"--live", a.live}, {"--save-maps", a.save_maps}};
  const std::vector<std::pair<const char*, bool>> images_only = {
      {"--save-classes", a.save_classes}, {"--save-heatmap", a.save_heatmap}, {"--keep-going", a.keep_going}};
  for (const auto& [flag, set] : video ? images_only : video_only)
    if (set)
      fail("{} applies to {} inputs only; '{}' is {}", flag, video ? "image and folder" : "video", a.input,
           video ? "a video" : "an image or a folder (video files end in " + video::video_extensions_text() + ")");
}

void run_detect_video(const DetectArgs& a) {
#ifndef PIXOOD_HAVE_VIDEO
  fail("{}: this build reads no video (configured with -DPIXOOD_VIDEO=OFF: no FFmpeg)", a.input);
#else
  DetectorOptions opt = a.options;
  opt.class_map = !a.video_out.empty();  // the overlay video's scoring region, as on the image overlays
  Detector det = Detector::open(a.model, opt);
  video::VideoDetectOptions o;
  o.input = a.input;
  o.output = a.output;
  o.video_out = a.video_out;
  o.every = a.every;
  o.live = a.live;
  o.save_maps = a.save_maps;
  o.caption = run::overlay_caption(det.info(), det.classes(), a.threshold);
  o.num_classes = static_cast<int>(det.info().classes.size());
  std::unique_ptr<Progress> progress;
  const auto start = std::chrono::steady_clock::now();
  auto last_line = start;
  int64_t detected = 0;
  o.progress = [&](int64_t done, int64_t total) {
    ++detected;
    const auto now = std::chrono::steady_clock::now();
    const double rate = static_cast<double>(detected) / std::chrono::duration<double>(now - start).count();
    if (total > 0) {  // the length is known: a bar with its ETA
      if (!progress) progress = std::make_unique<Progress>("detect", total);
      progress->tick(std::min(done, total), fmt::format("{:.1f} frames/s", rate));
    } else if (now - last_line >= std::chrono::seconds(5)) {
      last_line = now;
      fmt::print(stderr, "detect: {} frames, {:.1f} frames/s\n", detected, rate);
    }
  };
  const video::VideoDetectResult r = video::detect_video(det.session(), o);
  const double rate = r.seconds > 0 ? static_cast<double>(r.detected) / r.seconds : 0.0;
  if (progress) {  // the bar's end, also when --every left out the last frames (a line already drawn is not repeated)
    progress->tick(std::min(r.decoded, r.info.frames), fmt::format("{:.1f} frames/s", rate));
    progress->finish();
  }
  StageSeries series;
  for (const StageTimes& t : r.times) series.add(t);
  fmt::print("{} frame(s) of {} -> {} ({} decoded, {} skipped by --every, {} dropped to keep up; {:.1f} frames/s; "
             "{} {}x{} at {:.2f} frames/s)\n",
             r.detected, a.input, a.output, r.decoded, r.skipped, r.dropped, rate, r.info.codec, r.info.width,
             r.info.height, r.info.fps);
  if (!a.video_out.empty()) fmt::print("overlay video: {} ({})\n", a.video_out, r.encoder);
  if (!r.times.empty()) fmt::print("{}\n", series.summary());
#endif
}

void run_detect(const DetectArgs& a) {
  const bool video = video::is_video_input(a.input);
  check_input_options(a, video);
  if (video) return run_detect_video(a);
  DetectorOptions opt = a.options;
  opt.class_map = true;  // the overlay's scoring region
  Detector det = Detector::open(a.model, opt);
  run::DetectFolderOptions o;
  o.input = a.input;
  o.output = a.output;
  o.threshold = a.threshold;
  o.save_heatmap = a.save_heatmap;
  o.save_classes = a.save_classes;
  o.keep_going = a.keep_going;
  o.settings = {{"model", run::file_identity(a.model)}, {"scoring", name(opt.scoring)},
                {"classes", opt.classes.text()}, {"backend", name(opt.backend)},
                {"precision", name(opt.precision)}, {"size", opt.label}};
  std::unique_ptr<Progress> progress;
  o.progress = [&](int64_t done, int64_t total, const std::string& frame) {
    if (!progress) progress = std::make_unique<Progress>("detect", total);
    progress->tick(done, frame);
  };
  const run::DetectFolderResult r = run::detect_folder(det, o);
  if (progress) progress->finish();
  StageSeries series;
  for (const StageTimes& t : r.times) series.add(t);
  if (r.run.settings_changed) fmt::print("{}: an earlier run had other settings; every frame was redone\n", a.output);
  if (r.run.changed > 0)
    fmt::print("{} frame(s) done by an earlier run were redone: their input file changed since\n", r.run.changed);
  fmt::print("{} image(s) -> {} ({} computed, {} already done{}; threshold {:.3f}, scoring {}, classes {})\n",
             r.listing.items.size(), a.output, r.run.processed, r.run.reused,
             r.run.redrawn ? fmt::format(", {} redrawn for the threshold", r.run.redrawn) : std::string(),
             r.threshold, name(opt.scoring), join_ints(det.classes()));
  if (r.listing.excluded > 0)
    fmt::print("{} path(s) below the output folder or named like outputs were not read as inputs\n", r.listing.excluded);
  if (!r.times.empty()) fmt::print("{}\n", series.summary());
  if (!r.run.failed.empty()) {
    fmt::print(stderr, "{} file(s) failed and were skipped (--keep-going):\n", r.run.failed.size());
    for (const run::FailedFrame& f : r.run.failed) fmt::print(stderr, "  {}: {}\n", f.path, f.message);
    fail("{} of {} file(s) failed; rerun after fixing them (finished frames are kept and skipped)",
         r.run.failed.size(), r.listing.items.size() + r.listing.unsupported.size() + r.listing.unreadable.size());
  }
}

}  // namespace

void add_detect_command(CLI::App& app) {
  auto a = std::make_shared<DetectArgs>();
  auto* cmd = app.add_subcommand(
      "detect", "Anomaly maps (NAME.anomaly.npy) and overlays (NAME.overlay.png) for an image or a folder tree; "
               "per-frame results and an overlay video for a video file, stream or camera");
  cmd->add_option("-m,--model", a->model, "Model file (.pixood)")->required()->check(CLI::ExistingFile);
  cmd->add_option("-i,--input", a->input,
                  "An image (PNG/JPEG) or a folder, searched recursively (outputs mirror its subfolders); or a video "
                  "file (.mp4, .mkv, .avi, ...), a stream URL (rtsp://...) or a camera (/dev/video0): docs/video.md")
      ->required()
      ->check(CLI::Validator(
          [](std::string& path) {
            return video::source_kind(path) == video::SourceKind::Url ? std::string() : CLI::ExistingPath(path);
          },
          "PATH|URL"));
  cmd->add_option("-o,--out,--output", a->output,
                  "Output folder (default detect-out, created if missing; --output: the same); a rerun over images "
                  "skips the frames whose input and outputs are unchanged, and another --threshold only redraws the "
                  "pictures (a video run starts over)");
  cmd->add_option("--size", a->options.label, "Resolution label S (default: the model's)")->check(positive());
  add_scoring_option(cmd, a->options.scoring);
  add_classes_option(cmd, a->options.classes);
  cmd->add_option("--threshold", a->threshold, "Overlay threshold on the anomaly score (default: the model's)")
      ->check(between(0, 1));
  cmd->add_flag("--save-classes", a->save_classes,
                "Also write NAME.classes.png (arg-max class, Cityscapes/RailSem19 colours by name, with a legend)");
  cmd->add_flag("--save-heatmap", a->save_heatmap,
                "Also write NAME.heatmap.png (the anomaly map in a colour map, with a colour bar)");
  cmd->add_flag("--keep-going", a->keep_going,
                "Skip files that fail (unreadable, unsupported format), list them at the end and exit 1");
  cmd->add_option("--video-out", a->video_out,
                  "Video input: also write the overlay video (each frame as NAME.overlay.png draws an image: dimmed, "
                  "the scoring region's line, scores above the threshold painted, the legend below) to this file "
                  "(.mp4, .mkv or .avi; H.264 where FFmpeg has libx264, else MPEG-4)");
  cmd->add_option("--every", a->every, "Video input: detect every N-th frame (default 1)")->check(positive());
  cmd->add_flag("--live", a->live,
                "Video input: keep up with the source's clock (a file plays at its frame rate) by dropping the "
                "frames the detector has no time for; the count is reported");
  cmd->add_flag("--save-maps", a->save_maps,
                "Video input: also write each frame's anomaly map as frame_INDEX_TIMEs.anomaly.npy");
  add_backend_option(cmd, a->options.backend);
  add_precision_option(cmd, a->options.precision);
  add_attention_option(cmd, a->options.attention);
  cmd->add_option("--threads", a->options.threads, "Threads (default: all cores)")->check(non_negative());
  cmd->add_option_function<int64_t>(
         "--max-frame-mib",
         [a](int64_t mib) { a->options.plans.max_frame_bytes = static_cast<size_t>(mib) << 20; },
         "Refuse a frame whose working memory would exceed this many MiB, before allocating (default 4096; 0 = no "
         "limit)")
      ->check(non_negative());
  cmd->callback([a] {
    check_output_folder(a->output, "--out");
    if (!a->video_out.empty()) {
      check_output_file(a->video_out, "--video-out");
      check_not_an_input(a->video_out, a->input, "--video-out");
    }
    if (checks_only()) return;
    run_detect(*a);
  });
}

}  // namespace pixood::cli
