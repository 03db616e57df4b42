// Video throughput: decode + detect + encode (video::detect_video, the `pixood detect --input VIDEO` pipeline)
// against detect alone (Session::detect over the same frames, decoded beforehand into memory), and decode alone
// and encode alone for where the difference goes. Rounds alternate the two, medians and their ratio are printed.
//
// usage: bench_video [--model M.pixood] [--width 640] [--height 320] [--frames 30] [--rounds 3] [--threads 2]
//                    [--label S]
// Without --model: a random DINOv3 ViT-S/16 (12 blocks, 19 classes x 100 prototypes, label 320: the frames'
// own height at the default size).
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "benchmarks/micro/program_util.h"
#include "model/random_model.h"
#include "pixood/model.h"
#include "video/decoder.h"
#include "detect/detect_folder.h"
#include "video/detect_video.h"
#include "video/encoder.h"
#include "video/synth_video.h"

namespace fs = std::filesystem;
using pixood::bench_program::Clock;
using pixood::bench_program::median;
using pixood::bench_program::seconds_since;

int main(int argc, char** argv) {
  using namespace pixood;
  std::map<std::string, std::string> opt = {{"--model", ""},    {"--width", "640"},  {"--height", "320"},
                                             {"--frames", "30"}, {"--rounds", "3"},   {"--threads", "2"},
                                             {"--label", "0"}};
  if (!bench_program::parse_options(argc, argv, "bench_video", opt)) return 2;
  std::string model_path = opt["--model"];
  const int width = std::stoi(opt["--width"]), height = std::stoi(opt["--height"]),
            frames = std::stoi(opt["--frames"]), rounds = std::stoi(opt["--rounds"]),
            threads = std::stoi(opt["--threads"]), label = std::stoi(opt["--label"]);
  const fs::path dir = fs::temp_directory_path() / fmt::format("pixood-bench-video-{}", getpid());
  fs::create_directories(dir);
  if (model_path.empty()) {
    RandomModelSpec s;
    s.arch = "dinov3_vits16";
    s.classes = 19;
    s.prototypes_per_class = 100;
    s.label = 320;
    model_path = (dir / "random.pixood").string();
    write_model(model_path, make_random_model(s));
  }
  const std::string input = (dir / "drive.mp4").string();
  video::SynthVideoOptions sv;
  sv.width = width, sv.height = height, sv.frames = frames, sv.anomalies = true;
  const std::string codec = video::write_synth_video(input, sv);

  // The decoded frames in memory: detect alone runs on exactly these.
  std::vector<video::DecodedFrame> decoded;
  std::vector<double> t_decode, t_encode, t_detect, t_pipeline;
  for (int r = 0; r < rounds; ++r) {
    decoded.clear();
    const auto t0 = Clock::now();
    video::Decoder d(input);
    for (video::DecodedFrame f; d.next(f);) decoded.push_back(f);
    t_decode.push_back(seconds_since(t0));
    const auto t1 = Clock::now();
    {
      video::Encoder e((dir / "encode.mp4").string(), width, height);
      for (const auto& f : decoded) e.write(f.rgb, f.width, f.height, f.time);
      e.finish();
    }
    t_encode.push_back(seconds_since(t1));
  }
  const Model model = Model::open(model_path);
  SessionOptions so;
  so.threads = threads;
  so.label = label;
  so.class_map = true;  // the overlay video's scoring region, as pixood detect --video-out
  Session session = model.session(so);
  Detection det;
  session.detect(ImageView::rgb8(decoded[0].rgb.data(), width, height), det);  // the plan, outside the timings
  video::VideoDetectOptions vo;
  vo.input = input;
  vo.video_out = (dir / "overlay.mp4").string();
  vo.caption = detect::overlay_caption(model.info(), session.classes(), -1);
  vo.num_classes = static_cast<int>(model.info().classes.size());
  int64_t detected = 0;
  for (int r = 0; r < rounds; ++r) {
    const auto t0 = Clock::now();
    for (const auto& f : decoded) session.detect(ImageView::rgb8(f.rgb.data(), f.width, f.height), det);
    t_detect.push_back(seconds_since(t0));
    const auto t1 = Clock::now();
    detected = video::detect_video(session, vo).detected;
    t_pipeline.push_back(seconds_since(t1));
  }
  const double n = static_cast<double>(decoded.size());
  const double fps_detect = n / median(t_detect), fps_pipe = static_cast<double>(detected) / median(t_pipeline);
  fmt::print("video {}x{}, {} frames ({}), model {} label {}, {} thread(s), {} round(s), medians:\n", width, height,
             decoded.size(), codec, model_path, session.label(), threads, rounds);
  fmt::print("  decode alone            {:8.1f} frames/s\n", n / median(t_decode));
  fmt::print("  encode alone            {:8.1f} frames/s\n", n / median(t_encode));
  fmt::print("  detect alone            {:8.2f} frames/s\n", fps_detect);
  // Each round's own ratio too: the two runs of one round are seconds apart, the rounds minutes on a busy machine.
  std::vector<double> ratios;
  std::string each;
  for (size_t r = 0; r < t_detect.size(); ++r) {
    ratios.push_back(t_detect[r] * static_cast<double>(detected) / (t_pipeline[r] * n));
    each += fmt::format("{}{:.3f}", r ? " " : "", ratios.back());
  }
  fmt::print("  decode+detect+encode    {:8.2f} frames/s  ({:.3f} x detect alone; per round {}, median {:.3f})\n",
             fps_pipe, fps_pipe / fps_detect, each, median(ratios));
  fs::remove_all(dir);
  return 0;
}
