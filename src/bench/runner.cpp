// The benchmark loop.
#include "bench/runner.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <string_view>

#include "bench/baseline.h"
#include "core/check.h"
#include "core/limits.h"
#include "core/stopwatch.h"
#include "core/threads.h"
#include "model/pixood_file.h"
#include "pixood/detector.h"
#include "pixood/model.h"
#include "pixood/numbers.h"
#include "pixood/runtime.h"
#include "stages/preprocess.h"

namespace pixood::bench {

namespace {

std::string iso_date() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  localtime_r(&now, &tm);
  char buf[64];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%S%z", &tm);
  return buf;
}

double load_average() {
  double l[1];
  return getloadavg(l, 1) == 1 ? l[0] : -1.0;
}

std::vector<uint8_t> read_bytes(const std::string& path) {
  PIXOOD_CHECK(std::filesystem::is_regular_file(path), "--image '{}' does not exist or is not a file", path);
  std::ifstream f(path, std::ios::binary);
  PIXOOD_CHECK(f.good(), "--image '{}' cannot be read", path);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

// Per-iteration series of one pipeline: the decode, each of StageTimes' stages (kStageTimeFields order), the
// inference and the whole frame.
struct Series {
  std::vector<double> decode, end_to_end, whole;
  std::array<std::vector<double>, std::size(kStageTimeFields)> stages;
  void add(double decode_ms, const StageTimes& t, double whole_ms) {
    decode.push_back(decode_ms);
    for (size_t i = 0; i < stages.size(); ++i) stages[i].push_back(t.*kStageTimeFields[i].ms);
    end_to_end.push_back(std::max(0.0, t.total_ms - t.preprocess_ms));
    whole.push_back(whole_ms);
  }
};

// The FLOP of a stage (0: memory-bound, not counted).
double stage_flop(const StageWork& w, std::string_view stage) {
  if (stage == "backbone") return w.backbone;
  if (stage == "decoder") return w.decoder;
  if (stage == "prototypes") return w.prototypes;
  return 0;
}

PipelineResult summarise(const std::string& name, const Series& s, const StageWork& w) {
  PipelineResult r;
  r.name = name;
  r.frames = static_cast<int>(s.whole.size());
  r.stages = {{"decode", latency_stats(s.decode), 0}};
  for (size_t i = 0; i < s.stages.size(); ++i) {
    const char* stage = kStageTimeFields[i].name;
    r.stages.push_back({stage, latency_stats(s.stages[i]), stage_flop(w, stage)});
  }
  r.end_to_end = latency_stats(s.end_to_end);
  r.whole_frame = latency_stats(s.whole);
  return r;
}

// The window just timed: `sensor` was started before it (null when there is no sensor).
EnergyResult energy_result(EnergySensor* sensor, const std::vector<std::string>& unavailable, const PipelineResult& p,
                           bool pipeline_on_gpu) {
  EnergyResult e;
  if (!sensor) {
    for (const std::string& u : unavailable) e.absent_reason += (e.absent_reason.empty() ? "" : "; ") + u;
    if (e.absent_reason.empty()) e.absent_reason = "no energy sensor";
    return e;
  }
  std::string reason;
  e.reading = sensor->stop(&reason);
  if (!e.reading) {
    e.absent_reason = sensor->name() + ": " + reason;
    return e;
  }
  EnergyReading& r = *e.reading;
  if (r.sensor == "nvml" && !pipeline_on_gpu)
    r.notes.push_back("the pipeline runs on the CPU: this is the GPU board's draw during the run, not the pipeline's energy");
  if (r.mean_power_w) {
    e.j_per_frame = *r.mean_power_w * p.end_to_end.mean_ms * 1e-3;
    e.j_per_frame_whole = *r.mean_power_w * p.whole_frame.mean_ms * 1e-3;
  }
  if (r.total_mean_power_w) e.total_j_per_frame = *r.total_mean_power_w * p.end_to_end.mean_ms * 1e-3;
  if (r.counter_energy_j && p.frames > 0) e.j_per_frame_counter = *r.counter_energy_j / p.frames;
  return e;
}

void tick(const ProgressFn& progress, const char* phase, int64_t done, int64_t total) {
  if (progress) progress(phase, done, total);
}

}  // namespace

std::vector<uint8_t> generated_frame_png(int width, int height) {
  PIXOOD_CHECK(width >= 16 && height >= 16, "generated frame {}x{} is too small", width, height);
  RawImage img;
  img.width = width;
  img.height = height;
  img.channels = 3;
  img.samples.resize(static_cast<size_t>(width) * static_cast<size_t>(height) * 3);
  uint32_t h = 0x9e3779b9u;
  const int horizon = height * 2 / 5;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      h ^= h << 13;
      h ^= h >> 17;
      h ^= h << 5;
      const int noise = static_cast<int>(h % 17) - 8;  // sensor-like noise, so the PNG does not compress to nothing
      int r, g, b;
      if (y < horizon) {  // sky, brighter towards the horizon
        r = 110 + 90 * y / horizon;
        g = 150 + 70 * y / horizon;
        b = 220 + 20 * y / horizon;
      } else {
        const double depth = static_cast<double>(y - horizon) / (height - horizon);
        const double half_road = (0.05 + 0.45 * depth) * width;
        const double dx = x - 0.5 * width;
        const bool road = std::abs(dx) < half_road;
        const bool lane = road && std::abs(std::abs(dx) - 0.5 * half_road) < 2 + 6 * depth && ((y / 24) % 2 == 0);
        if (lane) {
          r = g = b = 230;
        } else if (road) {
          r = g = 95 + static_cast<int>(30 * depth);
          b = r + 5;
        } else {  // verges
          r = 70 + (x * 7 + y * 3) % 40;
          g = 110 + (x * 5 + y * 11) % 50;
          b = 60;
        }
      }
      uint16_t* px = img.samples.data() + (static_cast<size_t>(y) * width + x) * 3;
      px[0] = static_cast<uint16_t>(std::clamp(r + noise, 0, 255));
      px[1] = static_cast<uint16_t>(std::clamp(g + noise, 0, 255));
      px[2] = static_cast<uint16_t>(std::clamp(b + noise, 0, 255));
    }
  }
  return encode_png(img);
}

BenchReport run_bench(const BenchOptions& o, const ProgressFn& progress) {
  check_in_range(o.iters, "--iters", 1, kMaxBenchIters);
  check_in_range(o.warmup, "--warmup", 0, kMaxBenchIters);
  check_in_range(o.baseline_iters, "--baseline-iters", 0, kMaxBenchIters);
  check_thread_count(o.threads, "--threads");
  check_in_range(o.size, "--size", 0, kMaxModelLabel);
  check_in_range(o.sessions, "--sessions", 1, kMaxBenchSessions);
  check_thread_count(static_cast<int64_t>(o.threads) * o.sessions, "--threads x --sessions");
  check_in_range(o.soak, "--soak", 0, kMaxSoakFrames);
  check_in_range(o.soak_window, "--soak-window", std::max(1, o.soak / 100'000), kMaxSoakFrames);
  PIXOOD_CHECK(o.soak == 0 || (!o.baseline && !o.accuracy && o.sessions == 1),
               "--soak runs alone: leave out --baseline, --accuracy and --sessions");
  PIXOOD_CHECK(std::filesystem::is_regular_file(o.model), "--model '{}' does not exist or is not a file", o.model);
  PIXOOD_CHECK(o.dataset.empty() == o.root.empty(), "--dataset and --root go together (the labelled split of --accuracy)");
  PIXOOD_CHECK(o.dataset.empty() || o.accuracy, "--dataset and --root are the labelled split of --accuracy: add --accuracy");
  PIXOOD_CHECK(o.energy.tegrastats_log.empty() || std::filesystem::is_regular_file(o.energy.tegrastats_log),
               "--tegrastats-log '{}' does not exist or is not a file", o.energy.tegrastats_log);
  BenchReport rep;
  rep.options = o;
  rep.machine = machine_info();
  rep.date = iso_date();
  rep.load_before = load_average();

  // The frame, encoded: decoded again in every iteration, so the whole-frame figure includes the decode.
  const std::vector<uint8_t> bytes = o.image.empty() ? generated_frame_png(o.frame_width, o.frame_height) : read_bytes(o.image);
  const std::string image_name = o.image.empty() ? std::string("generated frame") : o.image;
  rep.encoded_bytes = bytes.size();
  const Image first = to_rgb(decode_image(bytes, image_name));
  rep.image_width = first.width;
  rep.image_height = first.height;
  rep.image_source = o.image.empty() ? fmt::format("generated {}x{} street-like frame, PNG in memory ({} bytes)",
                                                   first.width, first.height, bytes.size())
                                     : fmt::format("{} ({} bytes, decoded from memory each iteration)", o.image, bytes.size());

  // The work per frame (read before the Detector so that its transient memory does not add to the peak).
  {
    const PixoodFile m = read_model(o.model);
    const ArchConfig arch = model_backbone_arch(o.model, m);
    const InputSize in = target_size(first.height, first.width, o.size > 0 ? o.size : m.label, arch.patch, m.rounding);
    rep.input_width = in.width;
    rep.input_height = in.height;
    rep.work = count_work(arch, m, in.height, in.width);
    rep.arch = arch.name;
  }

  DetectorOptions dopt;
  dopt.scoring = o.scoring;
  dopt.classes = o.classes;
  dopt.backend = o.backend;
  dopt.precision = o.precision;
  dopt.attention = o.attention;
  dopt.threads = o.threads;
  dopt.label = o.size;
  Detector det = Detector::open(o.model, dopt);
  rep.threads = o.threads > 0 ? o.threads : default_threads();
  rep.classes = det.classes();
  rep.label = det.session().label();

  EnergyOptions eo = o.energy;
  eo.pipeline_on_gpu = o.backend == BackendKind::Cuda;  // cuda-emu, cpu and ref compute on the CPU
  SensorChoice choice = open_energy_sensor(eo);
  rep.sensors_unavailable = choice.unavailable;
  if (choice.sensor) rep.sensor = choice.sensor->description();

  // One timed loop; `pipeline` runs one decoded frame and returns its stage times.
  auto loop = [&](const char* warm_phase, const char* phase, int iters, auto&& pipeline) {
    for (int i = 0; i < o.warmup; ++i) {
      pipeline(to_rgb(decode_image(bytes, image_name)));
      tick(progress, warm_phase, i + 1, o.warmup);
    }
    Series s;
    if (choice.sensor) choice.sensor->start();
    for (int i = 0; i < iters; ++i) {
      const auto t0 = Clock::now();
      const Image img = to_rgb(decode_image(bytes, image_name));
      const auto t1 = Clock::now();
      const StageTimes t = pipeline(img);
      const auto t2 = Clock::now();
      s.add(ms_between(t0, t1), t, ms_between(t0, t2));
      tick(progress, phase, i + 1, iters);
    }
    PipelineResult r = summarise(phase, s, rep.work);
    r.energy = energy_result(choice.sensor.get(), choice.unavailable, r, eo.pipeline_on_gpu);
    return r;
  };

  if (o.soak > 0) {
    const std::vector<Image> frames = soak_frames(first);
    rep.soak = run_soak(det.session(), frames, o.soak, o.soak_window, o.warmup,
                        [&](int64_t done, int64_t total) { tick(progress, "soak", done, total); });
    rep.memory = memory_usage();
    rep.load_after = load_average();
    return rep;
  }

  Detection d;
  rep.pixood = loop("warm-up", "pixood", o.iters, [&](const Image& img) {
    det.detect(img, d);
    return d.times;
  });
  rep.plans = det.session().plan_stats();
  rep.memory = memory_usage();

  if (o.baseline) {
    BaselinePipeline base(o.model, dopt);
    std::vector<float> anomaly;
    rep.baseline = loop("baseline warm-up", "baseline", o.baseline_iters > 0 ? o.baseline_iters : o.iters,
                        [&](const Image& img) {
                          StageTimes t;
                          base.run(img, anomaly, t);
                          return t;
                        });
  }
  if (o.sessions > 1) {
    const Model model = Model::open(o.model);
    rep.sessions = run_sessions(model, dopt, o.sessions, o.iters, o.warmup, first,
                                [&](int64_t done, int64_t total) { tick(progress, "sessions", done, total); });
  }
  if (o.accuracy) {
    tick(progress, "accuracy vs fp32", 0, 1);
    rep.accuracy = compare_with_fp32(o.model, dopt, to_rgb(decode_image(bytes, image_name)));
    tick(progress, "accuracy vs fp32", 1, 1);
  }
  if (o.accuracy && !o.dataset.empty()) {
    FidelityOptions f{o.model, o.dataset, o.root, o.subset, o.protocol, dopt, {}};
    rep.fidelity = measure_fidelity(f, [&](int64_t done, int64_t total) { tick(progress, "fidelity", done, total); });
  }
  rep.load_after = load_average();
  return rep;
}

}  // namespace pixood::bench
