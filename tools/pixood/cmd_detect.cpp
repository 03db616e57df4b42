// `pixood detect`: anomaly maps, overlays and class maps for one image or a folder tree (detect/detect_folder.h), a
// video file, stream or camera (video/detect_video.h), or the image topics of a ROS 2 log (robotlog/detect_mcap.h).
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <memory>

#include "cli_util.h"
#include "commands.h"
#include "pixood/detector.h"
#include "progress.h"
#include "robotlog/detect_mcap.h"
#include "detect/detect_folder.h"
#ifdef PIXOOD_HAVE_VIDEO
#include "video/detect_video.h"
#endif
#include "video/source.h"

namespace pixood::cli {

namespace {

constexpr uint64_t kMaxFrameMib = uint64_t{1} << 24;  // 16 TiB

struct DetectArgs {
  std::string model, input, output = "detect-out";
  DetectorOptions options;
  float threshold = -1;
  bool save_classes = false, save_heatmap = false, keep_going = false;
  std::string video_out;
  int every = 1;
  uint64_t max_frame_mib = 4096;
  bool live = false, save_maps = false;
  std::vector<std::string> topics;
  std::string start, end, output_mcap;
  bool copy_topics = false, output_given = false;
};

enum class InputKind { Images, Video, Log };

// Options of some kinds of input only, refused for the others (rather than silently ignored).
void check_input_options(const DetectArgs& a, InputKind kind) {
  using K = InputKind;
  struct Rule {
    const char* flag;
    bool set;
    std::vector<K> kinds;
  };
  const std::vector<Rule> rules = {
      {"--video-out", !a.video_out.empty(), {K::Video}},       {"--save-maps", a.save_maps, {K::Video}},
      {"--every", a.every != 1, {K::Video, K::Log}},          {"--live", a.live, {K::Video, K::Log}},
      {"--save-classes", a.save_classes, {K::Images}},         {"--save-heatmap", a.save_heatmap, {K::Images}},
      {"--keep-going", a.keep_going, {K::Images, K::Log}},     {"--topic", !a.topics.empty(), {K::Log}},
      {"--start", !a.start.empty(), {K::Log}},                 {"--end", !a.end.empty(), {K::Log}},
      {"--out-mcap", !a.output_mcap.empty(), {K::Log}},     {"--copy-topics", a.copy_topics, {K::Log}}};
  const auto names = [](const std::vector<K>& kinds) {  // "image, folder and MCAP log"
    std::vector<std::string> words;
    for (K k : kinds) {
      if (k == K::Images) words.insert(words.end(), {"image", "folder"});
      if (k == K::Video) words.emplace_back("video");
      if (k == K::Log) words.emplace_back("MCAP log");
    }
    std::string s;
    for (size_t i = 0; i < words.size(); ++i) s += (i == 0 ? "" : i + 1 == words.size() ? " and " : ", ") + words[i];
    return s;
  };
  const std::string what = kind == K::Video ? "a video"
                           : kind == K::Log ? "an MCAP log"
                                            : "an image or a folder (video files end in " +
                                                  video::video_extensions_text() + ", robot logs in .mcap)";
  for (const Rule& r : rules)
    if (r.set && std::find(r.kinds.begin(), r.kinds.end(), kind) == r.kinds.end())
      fail("{} applies to {} inputs only; '{}' is {}", r.flag, names(r.kinds), a.input, what);
}

// The detector of runs that draw overlays: class maps give the overlay's scoring region.
Detector open_with_class_maps(const DetectArgs& a) {
  DetectorOptions opt = a.options;
  opt.class_map = true;
  return Detector::open(a.model, opt);
}

void run_detect_mcap(const DetectArgs& a) {
  if (a.topics.empty()) {
    const std::vector<robotlog::ImageTopic> topics = robotlog::list_image_topics(a.input);
    throw CLI::ValidationError("--topic", fmt::format("name the image topic(s) of {} to detect (--topic T, several "
                                                      "allowed); its image topics are:\n{}",
                                                      a.input, robotlog::topic_listing(topics)));
  }
  std::error_code ec;
  if (!a.output_mcap.empty() && std::filesystem::equivalent(a.input, a.output_mcap, ec))
    fail("--out-mcap '{}' is the input log; name another file", a.output_mcap);
  const bool folder = a.output_given || a.output_mcap.empty();
  Detector det = open_with_class_maps(a);
  robotlog::McapDetectOptions o;
  o.input = a.input;
  o.topics = a.topics;
  o.start = a.start, o.end = a.end;
  o.every = a.every;
  o.live = a.live;
  o.keep_going = a.keep_going;
  o.output = folder ? a.output : "";
  o.output_mcap = a.output_mcap;
  o.copy_topics = a.copy_topics;
  o.caption = detect::overlay_caption(det.info(), det.classes(), a.threshold);
  o.num_classes = static_cast<int>(det.info().classes.size());
  std::unique_ptr<Progress> progress;
  int64_t shown = 0;
  o.progress = [&](int64_t done, int64_t total, uint64_t log_time) {
    if (!progress) progress = std::make_unique<Progress>("detect", total);
    progress->tick(shown = done, "log time " + robotlog::format_log_time(log_time).substr(0, 14));
  };
  const robotlog::McapDetectResult r = robotlog::detect_mcap(det.session(), o);
  if (progress) {
    if (shown < r.selected) progress->tick(r.selected);  // the bar's end when --live dropped the last messages
    progress->finish();
  }
  std::string outputs = o.output;
  if (!o.output_mcap.empty()) outputs += (outputs.empty() ? "" : " and ") + o.output_mcap;
  const double rate = r.seconds > 0 ? static_cast<double>(r.detected) / r.seconds : 0.0;
  fmt::print("{} message(s) of {} -> {} ({} selected between log times {} and {}, {} dropped to keep up; {:.1f} "
             "frames/s; {})\n",
             r.detected, a.input, outputs, r.selected, robotlog::format_log_time(r.start),
             robotlog::format_log_time(r.end), r.dropped, rate,
             r.indexed ? "read through its index" : "scanned from the start");
  for (const robotlog::McapTopicResult& t : r.topics)
    fmt::print("  {} ({}): {} detected\n", t.topic, robotlog::ros_type_name(t.kind), t.detected);
  if (!o.output_mcap.empty())
    fmt::print("output log: {} ({} message(s) written, {} copied)\n", o.output_mcap, r.written, r.copied);
  StageSeries series;
  for (const StageTimes& t : r.times) series.add(t);
  if (!r.times.empty()) fmt::print("{}\n", series.summary());
  if (!r.skipped.empty()) {
    fmt::print(stderr, "{} damaged chunk(s) or message(s) were skipped (--keep-going):\n", r.skipped.size());
    for (const robotlog::McapDamage& d : r.skipped) fmt::print(stderr, "  {}\n", d.message);
    fail("{}: {} damaged chunk(s) or message(s) skipped; the outputs hold every other message", a.input,
         r.skipped.size());
  }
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
  o.caption = detect::overlay_caption(det.info(), det.classes(), a.threshold);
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

void run_detect(DetectArgs a) {
  // A rosbag2 bag folder is read as its log file.
  if (const std::string log = robotlog::bag_folder_log(a.input); !log.empty()) a.input = log;
  const InputKind kind = robotlog::is_mcap_input(a.input) ? InputKind::Log
                         : video::is_video_input(a.input) ? InputKind::Video
                                                          : InputKind::Images;
  check_input_options(a, kind);
  if (kind == InputKind::Log) return run_detect_mcap(a);
  if (kind == InputKind::Video) return run_detect_video(a);
  Detector det = open_with_class_maps(a);
  const DetectorOptions& opt = a.options;
  detect::DetectFolderOptions o;
  o.input = a.input;
  o.output = a.output;
  o.threshold = a.threshold;
  o.save_heatmap = a.save_heatmap;
  o.save_classes = a.save_classes;
  o.keep_going = a.keep_going;
  o.settings = {{"model", detect::file_identity(a.model)}, {"scoring", name(opt.scoring)},
                {"classes", opt.classes.text()}, {"backend", name(opt.backend)},
                {"precision", name(opt.precision)}, {"size", opt.label}};
  std::unique_ptr<Progress> progress;
  o.progress = [&](int64_t done, int64_t total, const std::string& frame) {
    if (!progress) progress = std::make_unique<Progress>("detect", total);
    progress->tick(done, frame);
  };
  const detect::DetectFolderResult r = detect::detect_folder(det, o);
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
    for (const detect::FailedFrame& f : r.run.failed) fmt::print(stderr, "  {}: {}\n", f.path, f.message);
    fail("{} of {} file(s) failed; rerun after fixing them (finished frames are kept and skipped)",
         r.run.failed.size(), r.listing.items.size() + r.listing.unsupported.size() + r.listing.unreadable.size());
  }
}

}  // namespace

void add_detect_command(CLI::App& app) {
  auto a = std::make_shared<DetectArgs>();
  auto* cmd = app.add_subcommand(
      "detect", "Anomaly maps (NAME.anomaly.npy) and overlays (NAME.overlay.png) for an image or a folder tree; "
               "per-frame results and an overlay video for a video file, stream or camera; anomaly and overlay "
               "topics for the camera topics of a ROS 2 log (.mcap)");
  cmd->add_option("-m,--model", a->model, "Model file (.pixood)")->required()->check(CLI::ExistingFile);
  cmd->add_option("-i,--input", a->input,
                  "An image (PNG/JPEG) or a folder, searched recursively (outputs mirror its subfolders); or a video "
                  "file (.mp4, .mkv, .avi, ...), a stream URL (rtsp://...) or a camera (/dev/video0): docs/video.md; or "
                  "a ROS 2 log (.mcap): docs/robot-logs.md")
      ->required()
      ->check(CLI::Validator(
          [](std::string& path) {
            return video::source_kind(path) == video::SourceKind::Url ? std::string() : CLI::ExistingPath(path);
          },
          "PATH|URL"));
  CLI::Option* output = cmd->add_option(
      "-o,--out,--output", a->output,
      "Output folder (default detect-out, created if missing; for a log given --out-mcap, only when named; "
      "--output: the same); a rerun over images skips the frames whose input and outputs are unchanged, and another "
      "--threshold only redraws the pictures (a video or log run starts over)");
  add_number_option(cmd, "--size", a->options.label, "Resolution label S (default: the model's)", 1);
  add_scoring_option(cmd, a->options.scoring);
  add_classes_option(cmd, a->options.classes);
  add_number_option(cmd, "--threshold", a->threshold, "Overlay threshold on the anomaly score (default: the model's)",
                    0.0f, 1.0f);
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
  add_number_option(cmd, "--every", a->every,
                    "Video input: detect every N-th frame; log: every N-th message of each topic (default 1)", 1);
  cmd->add_flag("--live", a->live,
                "Video or log input: keep up with the source's clock (a file plays at its frame rate, a log at its "
                "log times) by dropping the frames the detector has no time for; the count is reported");
  cmd->add_flag("--save-maps", a->save_maps,
                "Video input: also write each frame's anomaly map as frame_INDEX_TIMEs.anomaly.npy");
  cmd->add_option("--topic", a->topics,
                  "Log input: an image topic to detect (sensor_msgs/msg/Image or CompressedImage; repeat for "
                  "several); without it the image topics are listed (exit 2)");
  const auto log_time = [](const std::string& flag) {  // the form here, the value against the log later
    return CLI::Validator(
        [flag](std::string& text) {
          try {
            robotlog::parse_time_bound(text, 0, 0, flag);
            return std::string();
          } catch (const Error& e) {
            return std::string(e.what()).substr(flag.size() + 2);
          }
        },
        "TIME");
  };
  cmd->add_option("--start", a->start,
                  "Log input: first log time, in seconds from the log's first message (12.5) or a ROS time "
                  "(1700000000.25)")
      ->check(log_time("--start"));
  cmd->add_option("--end", a->end, "Log input: last log time (as --start)")->check(log_time("--end"));
  cmd->add_option("--out-mcap,--output-mcap", a->output_mcap,
                  "Log input: write an MCAP log with TOPIC/anomaly (32FC1 Image) and TOPIC/overlay (PNG "
                  "CompressedImage) for each topic, stamped as its messages");
  cmd->add_flag("--copy-topics", a->copy_topics,
                "Log input: also copy every message of the input (within --start/--end) into --out-mcap");
  add_backend_option(cmd, a->options.backend);
  add_precision_option(cmd, a->options.precision);
  add_attention_option(cmd, a->options.attention);
  add_threads_option(cmd, a->options.threads);
  // Bounded so that the conversion to bytes cannot wrap (2^44 MiB would be 0 bytes: no limit).
  add_number_option(cmd, "--max-frame-mib", a->max_frame_mib,
                    "Refuse a frame whose working memory would exceed this many MiB, before allocating (default 4096; "
                    "0 = no limit)",
                    0, kMaxFrameMib);
  cmd->callback([a, output] {
    a->output_given = output->count() > 0;
    a->options.plans.max_frame_bytes = static_cast<size_t>(a->max_frame_mib) << 20;
    check_output_folder(a->output, "--out");
    if (!a->video_out.empty()) {
      check_output_file(a->video_out, "--video-out");
      check_not_an_input(a->video_out, a->input, "--video-out");
    }
    if (!a->output_mcap.empty()) check_output_file(a->output_mcap, "--out-mcap");
    if (checks_only()) return;
    run_detect(*a);
  });
}

}  // namespace pixood::cli
