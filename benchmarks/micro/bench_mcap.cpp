// Robot-log throughput: `pixood detect --input LOG.mcap` (robotlog::detect_mcap) against `pixood detect --input
// FOLDER` (detect::detect_folder) on the same frames — the folder holds them as PNG files, the log as sensor_msgs/Image
// rgb8 messages in zstd chunks — with the same outputs (each frame's .anomaly.npy and .overlay.png), and the log
// path writing an output log (--out-mcap) instead. Rounds run the three one after the other (interleaved, so the
// machine's load changes touch all three alike; every other round in reverse order); medians, and each round's
// log / folder frame-rate ratio.
//
// usage: bench_mcap [--model M.pixood] [--width 640] [--height 320] [--frames 20] [--rounds 3] [--threads 2]
// Without --model: a random DINOv3 ViT-S/16 (12 blocks, 19 classes x 100 prototypes, label 320), as bench_video.
#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "benchmarks/micro/program_util.h"
#include "model/random_model.h"
#include "pixood/detector.h"
#include "robotlog/detect_mcap.h"
#include "robotlog/mcap_writer.h"
#include "robotlog/ros_image.h"
#include "detect/detect_folder.h"
#include "synth/synth.h"

namespace fs = std::filesystem;
using pixood::bench_program::Clock;
using pixood::bench_program::median;
using pixood::bench_program::seconds_since;

int main(int argc, char** argv) {
  using namespace pixood;
  std::map<std::string, std::string> opt = {{"--model", ""},    {"--width", "640"}, {"--height", "320"},
                                             {"--frames", "20"}, {"--rounds", "3"},  {"--threads", "2"}};
  if (!bench_program::parse_options(argc, argv, "bench_mcap", opt)) return 2;
  std::string model_path = opt["--model"];
  const int width = std::stoi(opt["--width"]), height = std::stoi(opt["--height"]),
            frames = std::stoi(opt["--frames"]), rounds = std::stoi(opt["--rounds"]),
            threads = std::stoi(opt["--threads"]);
  const fs::path dir = fs::temp_directory_path() / fmt::format("pixood-bench-mcap-{}", getpid());
  fs::create_directories(dir / "frames");
  if (model_path.empty()) {
    RandomModelSpec s;
    s.arch = "dinov3_vits16";
    s.classes = 19;
    s.prototypes_per_class = 100;
    s.label = 320;
    model_path = (dir / "random.pixood").string();
    write_model(model_path, make_random_model(s));
  }
  // The same frames as PNG files and as the messages of one topic, 100 ms apart.
  const std::string log = (dir / "drive.mcap").string(), topic = "/camera/front/image_raw";
  {
    robotlog::McapWriter w(log);
    const auto schema = robotlog::ros_schema_text(robotlog::RosImageKind::Image);
    const uint16_t channel = w.add_channel(
        topic, w.add_schema(std::string(robotlog::kImageType), "ros2msg", std::as_bytes(std::span(schema))), "cdr");
    for (int i = 0; i < frames; ++i) {
      const SynthFrame f = render_synth_frame(SynthKind::City, width, height, static_cast<uint64_t>(i), true);
      write_png_rgb8((dir / "frames" / fmt::format("f{:04d}.png", i)).string(), width, height, f.rgb);
      const uint64_t t = 1'700'000'000'000'000'000 + static_cast<uint64_t>(i) * 100'000'000;
      const robotlog::RosHeader h{static_cast<int32_t>(t / 1'000'000'000), static_cast<uint32_t>(t % 1'000'000'000),
                                  "front"};
      w.write(channel, static_cast<uint32_t>(i), t, t,
              robotlog::encode_ros_image(h, "rgb8", width, height, static_cast<uint32_t>(3 * width), false,
                                         std::as_bytes(std::span(f.rgb))));
    }
    w.finish();
  }
  DetectorOptions o;
  o.threads = threads;
  o.class_map = true;  // the overlays' scoring region, in both paths
  Detector det = Detector::open(model_path, o);
  det.session().detect(load_rgb((dir / "frames" / "f0000.png").string()));  // the plan, outside the timings
  detect::DetectFolderOptions fo;
  fo.input = (dir / "frames").string();
  fo.output = (dir / "out-folder").string();
  robotlog::McapDetectOptions mo;
  mo.input = log;
  mo.topics = {topic};
  mo.caption = detect::overlay_caption(det.info(), det.classes(), -1);
  mo.num_classes = static_cast<int>(det.info().classes.size());
  std::vector<double> t_folder, t_log, t_out_log;
  const auto run_folder = [&] {
    fs::remove_all(dir / "out-folder");
    const auto t0 = Clock::now();
    const int64_t n = detect::detect_folder(det, fo).run.processed;
    t_folder.push_back(seconds_since(t0));
    return n;
  };
  const auto run_log = [&](bool to_log) {
    fs::remove_all(dir / "out-log");
    fs::remove(dir / "out.mcap");
    mo.output = to_log ? "" : (dir / "out-log").string();
    mo.output_mcap = to_log ? (dir / "out.mcap").string() : "";
    const auto t0 = Clock::now();
    const int64_t n = robotlog::detect_mcap(det.session(), mo).detected;
    (to_log ? t_out_log : t_log).push_back(seconds_since(t0));
    return n;
  };
  for (int r = 0; r < rounds; ++r) {
    // Odd rounds run the three in the other order: what one run leaves behind (page cache, writeback) touches
    // each path alike.
    const bool forward = r % 2 == 0;
    const int64_t a = forward ? run_folder() : run_log(true);
    const int64_t b = run_log(false);
    const int64_t c = forward ? run_log(true) : run_folder();
    if (a != frames || b != frames || c != frames) {
      fmt::print(stderr, "bench_mcap: {} / {} / {} frames detected of {}\n", a, b, c, frames);
      return 1;
    }
  }
  const double n = frames;
  fmt::print("{} frames {}x{}, model {} label {}, {} thread(s), {} round(s), medians:\n", frames, width, height,
             model_path, det.session().label(), threads, rounds);
  const auto row = [&](const char* what, const std::vector<double>& t) {
    std::string each;
    std::vector<double> ratios;
    for (size_t r = 0; r < t.size(); ++r) {
      ratios.push_back(t_folder[r] / t[r]);
      each += fmt::format("{}{:.3f}", r ? " " : "", ratios.back());
    }
    fmt::print("  {:<44} {:7.3f} frames/s  ({:.3f} x the folder; per round {}, median {:.3f})\n", what,
               n / median(t), median(t_folder) / median(t), each, median(ratios));
  };
  row("folder of PNGs -> .npy + .overlay.png", t_folder);
  row("MCAP log -> .npy + .overlay.png (--out)", t_log);
  row("MCAP log -> output log (--out-mcap)", t_out_log);
  fs::remove_all(dir);
  return 0;
}
