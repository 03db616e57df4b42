// `pixood eval` passes: pixel and segment passes over the frames with checkpoints, scores, worst-frame overlays.
#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>

#include "core/check.h"
#include "core/half.h"
#include "core/tensor.h"
#include "eval/frame_pipeline.h"
#include "eval/eval_run.h"
#include "io/npy.h"

namespace pixood::eval {

namespace {

namespace fs = std::filesystem;

constexpr size_t kCheckpointFrames = 16;
constexpr double kCheckpointSeconds = 30.0;

std::atomic<bool> g_interrupted{false};
// A second signal ends the process the default way.
extern "C" void on_signal(int sig) {
  g_interrupted.store(true);
  std::signal(sig, SIG_DFL);
}

// The segment pass's cached maps, float16 as SMIYC stores predictions.
void write_f16_map(const fs::path& path, int width, int height, const std::vector<float>& scores) {
  fs::create_directories(path.parent_path());
  Tensor t = Tensor::zeros(DType::F16, {height, width});
  auto* p = t.mutable_data_as<uint16_t>();
  for (size_t i = 0; i < scores.size(); ++i) p[i] = f32_to_f16(scores[i]);
  write_npy(path.string(), t);
}

// Counts a processed frame against --max-frames and the signal flag; false = stop now.
bool keep_going(EvalRun& s) {
  if (s.frames_left > 0) --s.frames_left;
  return !g_interrupted.load() && s.frames_left != 0;
}

void stop_if_requested(const EvalRun& s, size_t frames) {
  if (g_interrupted.load()) fail("interrupted after {} frame(s); state saved, rerun the same command to resume", frames);
  if (s.frames_left == 0) throw StopRequested{frames};
}

// Scores of frame i: the saved map, or the detector's output (checked against the labels' size).
std::vector<float> frame_scores(const EvalRun& s, const Run& run, Detector* det, size_t i, const GroundTruth& gt,
                                const Image* image) {
  const EvalFrame& f = s.dataset.frames()[i];
  if (run.maps) return read_map(run, f, gt.width, gt.height);
  PIXOOD_CHECK(det && image, "frame {}: no detector", f.id);
  Detection d = det->detect(*image);
  PIXOOD_CHECK(d.width == gt.width && d.height == gt.height, "frame {}: the image {} is {}x{} but its labels are {}x{}",
               f.id, f.image_path, d.width, d.height, gt.width, gt.height);
  apply_rescale(run, d.anomaly);
  return std::move(d.anomaly);
}

Image frame_image(const EvalRun& s, size_t i) {
  const EvalFrame& f = s.dataset.frames()[i];
  PIXOOD_CHECK(!f.image_path.empty(), "frame {}: its image was not found under {} (needed to run a model)", f.id,
               s.dataset.root());
  return load_rgb(f.image_path);
}

struct PixelItem {
  std::vector<GroundTruth> gt;
  Image image;
  std::vector<FramePixels> pixels;
};

}  // namespace

void apply_rescale(const Run& run, std::vector<float>& scores) {
  if (!run.rescale) return;
  const auto [lo, hi] = *run.rescale;
  for (float& x : scores) x = static_cast<float>((static_cast<double>(x) - lo) / (hi - lo));
}

std::vector<float> read_map(const Run& run, const EvalFrame& frame, int width, int height) {
  std::vector<float> v = run.maps->read(frame, width, height);
  if (run.model.empty()) apply_rescale(run, v);  // a model run's cached maps hold the rescaled scores already
  return v;
}

SignalGuard::SignalGuard() {
  g_interrupted.store(false);
  old_int_ = std::signal(SIGINT, on_signal);
  old_term_ = std::signal(SIGTERM, on_signal);
}

SignalGuard::~SignalGuard() {
  std::signal(SIGINT, old_int_);
  std::signal(SIGTERM, old_term_);
}

std::string safe_name(const std::string& s) {
  std::string out;
  for (char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' ||
                    c == '_' || c == '.';
    out += c == '/' ? std::string("__") : std::string(1, ok ? c : '_');
  }
  return out.empty() ? std::string("run") : out;
}

Detector open_detector(const EvalRun& s, const Run& run) {
  DetectorOptions o;
  o.scoring = parse_scoring(run.info.scoring);
  o.classes = s.args.classes;
  o.backend = s.args.backend;
  o.precision = s.args.precision;
  o.threads = s.args.threads;
  o.label = run.info.size;
  return Detector::open(run.model, o);
}

void pixel_pass(EvalRun& s, Run& run, RunState& state, Detector* det, bool cache_maps) {
  const std::vector<EvalFrame>& frames = s.dataset.frames();
  const size_t start = s.first + state.frames_done(), end = s.first + s.frame_ids.size();
  if (start == end) return;
  const std::string phase = fmt::format("eval {}{}", run.info.id, start ? fmt::format(" (from frame {})", start) : "");
  const int64_t total = static_cast<int64_t>(end - start);
  auto last = std::chrono::steady_clock::now();
  size_t since = 0;
  const bool model = det != nullptr;
  auto pixels_of = [&](size_t i, const std::vector<GroundTruth>& gt, const std::vector<float>& scores) {
    std::vector<FramePixels> out;
    for (const GroundTruth& g : gt) out.push_back(evaluate_frame_pixels(scores, g, frames[i].id, s.smiyc_bins));
    return out;
  };
  std::function<PixelItem(size_t)> produce = [&](size_t i) {
    PixelItem it;
    it.gt = s.dataset.ground_truth(i, s.protocols);
    if (model) {
      it.image = frame_image(s, i);
    } else {
      it.pixels = pixels_of(i, it.gt, frame_scores(s, run, nullptr, i, it.gt[0], nullptr));
    }
    return it;
  };
  std::function<bool(size_t, PixelItem&)> consume = [&](size_t i, PixelItem& it) {
    if (model) {
      const std::vector<float> scores = frame_scores(s, run, det, i, it.gt[0], &it.image);
      if (cache_maps) write_f16_map(run.state_dir / "maps" / (frames[i].id + ".anomaly.npy"), it.gt[0].width,
                                    it.gt[0].height, scores);
      it.pixels = pixels_of(i, it.gt, scores);
    }
    state.add_frame(frames[i].id, run.stamps.at(i - s.first), std::move(it.pixels));
    if (s.args.progress) s.args.progress(phase, static_cast<int64_t>(i + 1 - start), total, frames[i].name);
    const auto now = std::chrono::steady_clock::now();
    if (++since >= kCheckpointFrames || std::chrono::duration<double>(now - last).count() >= kCheckpointSeconds) {
      state.checkpoint(run.state_dir.string());
      since = 0;
      last = now;
    }
    return keep_going(s);
  };
  try {
    ordered_pipeline<PixelItem>(start, end, model ? 1 : s.workers, 2 * static_cast<size_t>(s.workers) + 2,
                                produce, consume);
  } catch (...) {
    state.checkpoint(run.state_dir.string());
    throw;
  }
  state.checkpoint(run.state_dir.string());
  stop_if_requested(s, state.frames_done());
}

void segment_pass(EvalRun& s, Run& run, RunState& state) {
  const std::vector<EvalFrame>& frames = s.dataset.frames();
  const size_t start = state.segment_frames_done();
  if (start == frames.size()) return;
  const std::string phase = fmt::format("segments {}", run.info.id);
  const int64_t total = static_cast<int64_t>(frames.size() - start);
  size_t since = 0;
  std::function<std::vector<FrameSegments>(size_t)> produce = [&](size_t i) {
    const std::vector<GroundTruth> gt = s.dataset.ground_truth(i, s.protocols);
    const std::vector<float> scores = read_map(run, frames[i], gt[0].width, gt[0].height);
    std::vector<FrameSegments> out;
    for (size_t k = 0; k < gt.size(); ++k)
      out.push_back(evaluate_segments(scores, gt[k].labels, gt[k].height, gt[k].width, state.segments(k).config(),
                                      frames[i].id));
    return out;
  };
  std::function<bool(size_t, std::vector<FrameSegments>&)> consume = [&](size_t i, std::vector<FrameSegments>& seg) {
    state.add_segments(frames[i].id, std::move(seg));
    if (s.args.progress) s.args.progress(phase, static_cast<int64_t>(i + 1 - start), total, frames[i].name);
    if (++since >= kCheckpointFrames) {
      state.checkpoint(run.state_dir.string());
      since = 0;
    }
    return keep_going(s);
  };
  try {
    ordered_pipeline<std::vector<FrameSegments>>(start, frames.size(), s.workers,
                                                 2 * static_cast<size_t>(s.workers) + 2, produce, consume);
  } catch (...) {
    state.checkpoint(run.state_dir.string());
    throw;
  }
  state.checkpoint(run.state_dir.string());
  stop_if_requested(s, state.segment_frames_done());
}

void overlays(EvalRun& s, Run& run, RunResult& result, Detector* det, const fs::path& out) {
  if (s.args.worst <= 0) return;
  for (ProtocolResult& p : result.protocols) {
    const size_t k = static_cast<size_t>(std::find(s.protocols.begin(), s.protocols.end(), p.protocol) -
                                         s.protocols.begin());
    const double t = p.metrics.at(0).fpr95_threshold;
    const float threshold = std::isfinite(t) ? static_cast<float>(t) : 0.5f;
    const std::vector<size_t> worst = worst_frames(p.rows, static_cast<size_t>(s.args.worst));
    for (size_t rank = 0; rank < worst.size(); ++rank) {
      const size_t i = worst[rank];  // rows follow the dataset's frame order
      const EvalFrame& f = s.dataset.frames().at(i);
      const fs::path rel = fs::path("overlays") / safe_name(run.info.id) / p.protocol /
                           fmt::format("{:02d}_{}.png", rank + 1, safe_name(f.id));
      p.worst.push_back({i, rel.generic_string()});
      if (fs::exists(out / rel)) continue;
      const GroundTruth gt = std::move(s.dataset.ground_truth(i, s.protocols)[k]);
      Image image;
      if (!f.image_path.empty()) {
        try {
          image = load_rgb(f.image_path);
        } catch (const Error&) {
          if (!run.maps) throw;  // with saved maps an undecodable image (WebP) only loses the background
        }
      }
      const std::vector<float> scores = frame_scores(s, run, det, i, gt, &image);
      fs::create_directories((out / rel).parent_path());
      write_png((out / rel).string(), frame_overlay(image, scores, gt, threshold));
    }
  }
}

}  // namespace pixood::eval
