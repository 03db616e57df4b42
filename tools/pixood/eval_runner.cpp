// `pixood eval`: settings, runs, the pixel and segment passes with checkpoints, worst-frame overlays, the report.
#include "eval_runner.h"

#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <thread>

#include "cli_util.h"
#include "core/check.h"
#include "core/half.h"
#include "core/tensor.h"
#include "eval/datasets.h"
#include "eval/eval_state.h"
#include "eval/frame_pipeline.h"
#include "eval/report.h"
#include "eval/score_maps.h"
#include "io/npy.h"
#include "pixood/detector.h"
#include "pixood/version.h"
#include "progress.h"

namespace pixood::cli {

namespace {

namespace fs = std::filesystem;
using namespace pixood::eval;

constexpr size_t kCheckpointFrames = 16;
constexpr double kCheckpointSeconds = 30.0;

std::atomic<bool> g_interrupted{false};
extern "C" void on_signal(int) { g_interrupted.store(true); }

// SIGINT / SIGTERM only raise a flag while the command runs: the passes checkpoint and stop cleanly.
class SignalGuard {
 public:
  SignalGuard() {
    g_interrupted.store(false);
    old_int_ = std::signal(SIGINT, on_signal);
    old_term_ = std::signal(SIGTERM, on_signal);
  }
  ~SignalGuard() {
    std::signal(SIGINT, old_int_);
    std::signal(SIGTERM, old_term_);
  }

 private:
  void (*old_int_)(int) = nullptr;
  void (*old_term_)(int) = nullptr;
};

struct StopRequested {
  size_t frames;
};

std::vector<std::string> split_list(const std::string& text, const std::string& option) {
  std::vector<std::string> out;
  size_t pos = 0;
  while (pos <= text.size()) {
    const size_t comma = std::min(text.find(',', pos), text.size());
    std::string item = text.substr(pos, comma - pos);
    item.erase(0, item.find_first_not_of(' '));
    item.erase(item.find_last_not_of(' ') + 1);
    PIXOOD_CHECK(!item.empty(), "{}: empty item in '{}'", option, text);
    if (std::find(out.begin(), out.end(), item) == out.end()) out.push_back(item);
    if (comma == text.size()) break;
    pos = comma + 1;
  }
  return out;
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

std::string folder_name(const std::string& path) {
  fs::path p = fs::path(path).lexically_normal();
  if (p.filename().empty()) p = p.parent_path();
  const std::string name = fs::absolute(p).filename().string();
  return name.empty() ? std::string("scores") : name;
}

nlohmann::json read_json_file(const fs::path& path) {
  std::ifstream f(path);
  if (!f) return nullptr;
  try {
    return nlohmann::json::parse(f);
  } catch (const std::exception&) {
    return nullptr;
  }
}

void write_json_file(const fs::path& path, const nlohmann::json& j) {
  fs::create_directories(path.parent_path());
  std::ofstream f(path);
  f << j.dump(2) << "\n";
  PIXOOD_CHECK(f.good(), "cannot write {}", path.string());
}

void write_f16_map(const fs::path& path, int width, int height, const std::vector<float>& scores) {
  fs::create_directories(path.parent_path());
  Tensor t = Tensor::zeros(DType::F16, {height, width});
  auto* p = t.mutable_data_as<uint16_t>();
  for (size_t i = 0; i < scores.size(); ++i) p[i] = f32_to_f16(scores[i]);
  write_npy(path.string(), t);
}

struct Run {
  RunInfo info;
  std::string model;            // model runs
  std::optional<ScoreMaps> maps;  // score runs: the folder; model runs with segments: the cached maps
  fs::path state_dir;
};

// Everything shared by the runs of one command.
struct Session {
  const EvalArgs& args;
  EvalDataset dataset;
  std::vector<std::string> protocols;
  std::vector<Compat> compat;
  bool smiyc_bins = false;
  std::string track;
  int workers = 1;
  int64_t frames_left = -1;  // --max-frames budget; -1 = unlimited
  std::vector<std::string> frame_ids;
};

// Counts a processed frame against --max-frames and the signal flag; false = stop now.
bool keep_going(Session& s) {
  if (s.frames_left > 0) --s.frames_left;
  return !g_interrupted.load() && s.frames_left != 0;
}

void stop_if_requested(const Session& s, size_t frames) {
  if (g_interrupted.load()) fail("interrupted after {} frame(s); state saved, rerun the same command to resume", frames);
  if (s.frames_left == 0) throw StopRequested{frames};
}

Detector open_detector(const Session& s, const Run& run) {
  DetectorOptions o;
  o.scoring = run.info.scoring;
  o.classes = s.args.classes;
  o.backend = s.args.backend;
  o.precision = s.args.precision;
  o.threads = s.args.threads;
  o.label = run.info.size;
  return Detector::open(run.model, o);
}

// Scores of frame i: the saved map, or the detector's output (checked against the labels' size).
std::vector<float> frame_scores(const Session& s, const Run& run, Detector* det, size_t i, const GroundTruth& gt,
                                const Image* image) {
  const EvalFrame& f = s.dataset.frames()[i];
  if (run.maps) return run.maps->read(f, gt.width, gt.height);
  PIXOOD_CHECK(det && image, "frame {}: no detector", f.id);
  Detection d = det->run(*image);
  PIXOOD_CHECK(d.width == gt.width && d.height == gt.height, "frame {}: the image {} is {}x{} but its labels are {}x{}",
               f.id, f.image_path, d.width, d.height, gt.width, gt.height);
  return std::move(d.anomaly);
}

Image frame_image(const Session& s, size_t i) {
  const EvalFrame& f = s.dataset.frames()[i];
  PIXOOD_CHECK(!f.image_path.empty(), "frame {}: its image was not found under {} (needed with --model)", f.id,
               s.dataset.root());
  return load_rgb(f.image_path);
}

struct PixelItem {
  std::vector<GroundTruth> gt;
  Image image;
  std::vector<FramePixels> pixels;
};

void pixel_pass(Session& s, Run& run, RunState& state, Detector* det, bool cache_maps) {
  const std::vector<EvalFrame>& frames = s.dataset.frames();
  const size_t start = state.frames_done();
  if (start == frames.size()) return;
  Progress progress(fmt::format("eval {}{}", run.info.id, start ? fmt::format(" (from frame {})", start) : ""),
                    static_cast<int64_t>(frames.size() - start));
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
    state.add_frame(frames[i].id, std::move(it.pixels));
    progress.tick(static_cast<int64_t>(i + 1 - start), frames[i].name);
    const auto now = std::chrono::steady_clock::now();
    if (++since >= kCheckpointFrames || std::chrono::duration<double>(now - last).count() >= kCheckpointSeconds) {
      state.checkpoint(run.state_dir.string());
      since = 0;
      last = now;
    }
    return keep_going(s);
  };
  try {
    ordered_pipeline<PixelItem>(start, frames.size(), model ? 1 : s.workers, 2 * static_cast<size_t>(s.workers) + 2,
                                produce, consume);
  } catch (...) {
    state.checkpoint(run.state_dir.string());
    throw;
  }
  state.checkpoint(run.state_dir.string());
  progress.finish();
  stop_if_requested(s, state.frames_done());
}

void segment_pass(Session& s, Run& run, RunState& state, const ScoreMaps& maps) {
  const std::vector<EvalFrame>& frames = s.dataset.frames();
  const size_t start = state.segment_frames_done();
  if (start == frames.size()) return;
  Progress progress(fmt::format("segments {}", run.info.id), static_cast<int64_t>(frames.size() - start));
  size_t since = 0;
  std::function<std::vector<FrameSegments>(size_t)> produce = [&](size_t i) {
    const std::vector<GroundTruth> gt = s.dataset.ground_truth(i, s.protocols);
    const std::vector<float> scores = maps.read(frames[i], gt[0].width, gt[0].height);
    std::vector<FrameSegments> out;
    for (size_t k = 0; k < gt.size(); ++k)
      out.push_back(evaluate_segments(scores, gt[k].labels, gt[k].height, gt[k].width, state.segments(k).config(),
                                      frames[i].id));
    return out;
  };
  std::function<bool(size_t, std::vector<FrameSegments>&)> consume = [&](size_t i, std::vector<FrameSegments>& seg) {
    state.add_segments(frames[i].id, std::move(seg));
    progress.tick(static_cast<int64_t>(i + 1 - start), frames[i].name);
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
  progress.finish();
  stop_if_requested(s, state.segment_frames_done());
}

SegmentConfig segment_config(const std::string& track, double threshold) {
  return track == "anomaly" ? SegmentConfig::anomaly_track(threshold) : SegmentConfig::obstacle_track(threshold);
}

// The run's identity for resuming: what its numbers depend on.
nlohmann::json run_fingerprint(const Session& s, const Run& run) {
  nlohmann::json j;
  j["version"] = 1;
  j["dataset"] = dataset_kind_name(s.dataset.kind());
  j["root"] = fs::absolute(s.dataset.root()).lexically_normal().string();
  j["subset"] = s.dataset.subset();
  j["frames"] = s.dataset.frames().size();
  j["protocols"] = s.protocols;
  j["roi"] = s.dataset.roi() ? s.dataset.roi()->source : "";
  j["mask_map"] = s.dataset.mask_map() ? s.dataset.mask_map()->text() : "";
  j["smiyc_bins"] = s.smiyc_bins;
  j["source"] = run.info.source;
  j["path"] = fs::absolute(run.info.path).lexically_normal().string();
  if (run.info.source == "model") {
    j["size"] = run.info.size;
    j["scoring"] = run.info.scoring;
    j["classes"] = s.args.classes;
    j["backend"] = s.args.backend;
    j["precision"] = s.args.precision;
    j["model_bytes"] = fs::file_size(run.model);
    j["model_mtime"] = fs::last_write_time(run.model).time_since_epoch().count();
  }
  return j;
}

void overlays(Session& s, Run& run, RunResult& result, Detector* det, const fs::path& out) {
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

RunResult execute_run(Session& s, Run& run, const fs::path& out) {
  fs::create_directories(run.state_dir);
  const nlohmann::json fp = run_fingerprint(s, run);
  const fs::path fp_file = run.state_dir / "settings.json";
  RunState state(s.protocols, s.smiyc_bins);
  if (read_json_file(fp_file) == fp) {
    std::string why;
    if (!state.restore(run.state_dir.string(), s.frame_ids, &why)) {
      fmt::print(stderr, "{}: saved state unusable ({}); starting over\n", run.info.id, why);
      fs::remove_all(run.state_dir);
    } else if (state.frames_done() > 0) {
      fmt::print(stderr, "{}: resuming after {} of {} frames\n", run.info.id, state.frames_done(), s.frame_ids.size());
    }
  } else if (fs::exists(fp_file)) {
    fmt::print(stderr, "{}: saved state has other settings; starting over\n", run.info.id);
    fs::remove_all(run.state_dir);
  }
  fs::create_directories(run.state_dir);
  write_json_file(fp_file, fp);

  std::optional<Detector> det;
  if (!run.model.empty()) {
    det.emplace(open_detector(s, run));
    const ModelInfo& mi = det->info();
    if (run.info.size == 0) run.info.size = mi.label;
    std::vector<std::string> class_names;
    for (int c : det->classes()) class_names.push_back(mi.classes.at(static_cast<size_t>(c)));
    run.info.details = {{"label", mi.label},
                        {"classes", class_names},
                        {"backbone", mi.backbone.arch},
                        {"backend", s.args.backend},
                        {"precision", s.args.precision}};
  }
  const bool cache_maps = s.args.segments && det.has_value();
  pixel_pass(s, run, state, det ? &*det : nullptr, cache_maps);

  if (s.args.segments) {
    std::vector<SegmentConfig> configs;
    for (size_t k = 0; k < s.protocols.size(); ++k)
      configs.push_back(segment_config(s.track, state.pixels(k).metrics(Compat::Smiyc).best_f1_threshold));
    state.start_segments(configs);
    std::string why;
    if (!state.restore_segments(run.state_dir.string(), s.frame_ids, &why)) {
      fmt::print(stderr, "{}: saved segment state unusable ({}); redoing the segment pass\n", run.info.id, why);
      for (const auto& e : fs::directory_iterator(run.state_dir))
        if (e.path().filename().string().rfind("segments_", 0) == 0) fs::remove(e.path());
    }
    if (det && state.segment_frames_done() < s.frame_ids.size())
      PIXOOD_CHECK(fs::is_directory(run.state_dir / "maps"),
                   "{}: the cached maps of the segment pass are gone ({}); delete {} to start the run over",
                   run.info.id, (run.state_dir / "maps").string(), run.state_dir.string());
    if (det && fs::is_directory(run.state_dir / "maps"))
      run.maps.emplace((run.state_dir / "maps").string(), s.dataset.frames());
    if (state.segment_frames_done() < s.frame_ids.size()) segment_pass(s, run, state, *run.maps);
  }
  RunResult result;
  result.run = run.info;
  for (size_t k = 0; k < s.protocols.size(); ++k)
    result.protocols.push_back(protocol_result(state, k, s.compat, s.args.segments ? s.track : std::string()));
  overlays(s, run, result, det ? &*det : nullptr, out);
  if (det && run.maps && !s.args.keep_maps) {
    run.maps.reset();
    fs::remove_all(run.state_dir / "maps");
  }
  return result;
}

// The ROI of LaF "full" when no --roi is given: derived once, cached as roi_derived.png in the report folder.
void prepare_roi(Session& s, const fs::path& out) {
  if (!s.dataset.needs_derived_roi(s.protocols)) return;
  const fs::path png = out / "roi_derived.png", meta = out / "state" / "roi_derived.json";
  nlohmann::json key = {{"root", fs::absolute(s.dataset.root()).lexically_normal().string()},
                        {"subset_split", s.dataset.subset().substr(0, 4)},
                        {"band_divisor", kRoiBandDivisor}};
  if (fs::exists(png) && read_json_file(meta) == key) {
    RoiMask roi = read_roi(png.string());
    roi.source = "derived";
    s.dataset.set_roi(std::move(roi));
    return;
  }
  std::optional<Progress> progress;
  RoiMask roi = s.dataset.derive_roi([&](int64_t done, int64_t total) {
    if (!progress) progress.emplace("deriving the full-frame ROI", total);
    progress->tick(done);
  });
  if (progress) progress->finish();
  RawImage img;
  img.width = roi.width;
  img.height = roi.height;
  img.channels = 1;
  img.samples.resize(roi.inside.size());
  for (size_t i = 0; i < roi.inside.size(); ++i) img.samples[i] = roi.inside[i] ? 255 : 0;
  write_png(png.string(), img);
  write_json_file(meta, key);
  s.dataset.set_roi(std::move(roi));
}

std::vector<Run> make_runs(const EvalArgs& a, const fs::path& out) {
  std::vector<std::string> sources = a.models.empty() ? a.scores : a.models;
  PIXOOD_CHECK(a.names.empty() || a.names.size() == sources.size(), "--name: {} name(s) for {} source(s)",
               a.names.size(), sources.size());
  std::vector<int> sizes = {0};
  if (!a.sizes.empty()) {
    sizes = parse_int_list(a.sizes, "--sizes");
    for (int v : sizes) PIXOOD_CHECK(v > 0, "--sizes: {} is not a positive resolution label", v);
  }
  const std::vector<std::string> scorings = split_list(a.scoring, "--scoring");
  for (const std::string& v : scorings)
    PIXOOD_CHECK(v == "lut" || v == "exact" || v == "baseline", "--scoring: '{}' is not lut, exact or baseline", v);
  std::vector<Run> runs;
  for (size_t k = 0; k < sources.size(); ++k) {
    const std::string& src = sources[k];
    const bool model = !a.models.empty();
    const std::string name = !a.names.empty() ? a.names[k] : model ? fs::path(src).stem().string() : folder_name(src);
    if (!model) {
      Run r;
      r.info = {name, name, "scores", src, 0, "", nlohmann::json::object()};
      runs.push_back(std::move(r));
      continue;
    }
    PIXOOD_CHECK(fs::is_regular_file(src), "--model '{}' does not exist", src);
    for (int size : sizes)
      for (const std::string& scoring : scorings) {
        Run r;
        r.model = src;
        const std::string id = size ? fmt::format("{}-s{}-{}", name, size, scoring) : fmt::format("{}-{}", name, scoring);
        r.info = {id, name, "model", src, size, scoring, nlohmann::json::object()};
        runs.push_back(std::move(r));
      }
  }
  for (size_t i = 0; i < runs.size(); ++i) {  // ids unique and file-name safe
    std::string id = safe_name(runs[i].info.id);
    for (int n = 2; std::any_of(runs.begin(), runs.begin() + static_cast<ptrdiff_t>(i),
                                [&](const Run& o) { return o.info.id == id; });
         ++n)
      id = fmt::format("{}-{}", safe_name(runs[i].info.id), n);
    runs[i].info.id = id;
    runs[i].state_dir = out / "state" / id;
  }
  return runs;
}

nlohmann::json settings_json(const EvalArgs& a, const Session& s) {
  nlohmann::json compat = nlohmann::json::array();
  for (Compat c : s.compat) compat.push_back(compat_name(c));
  return {{"pixood_version", version()},
          {"dataset", a.dataset},
          {"root", fs::absolute(a.root).lexically_normal().string()},
          {"subset", s.dataset.subset()},
          {"protocols", s.protocols},
          {"roi", a.roi},
          {"mask_map", a.mask_map},
          {"mask_suffix", a.mask_suffix},
          {"laf_root", a.laf_root},
          {"models", a.models},
          {"scores", a.scores},
          {"names", a.names},
          {"sizes", a.sizes},
          {"scoring", a.models.empty() ? "" : a.scoring},
          {"classes", a.classes},
          {"backend", a.backend},
          {"precision", a.precision},
          {"compat", compat},
          {"segments", a.segments},
          {"track", a.segments ? s.track : ""},
          {"worst", a.worst},
          {"threads", a.threads},
          {"score_quantisation", "float16 histograms (exact for float16 scores)"}};
}

}  // namespace

void run_eval(const EvalArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  PIXOOD_CHECK(!(a.models.empty() && a.scores.empty()), "give --model M.pixood or --scores DIR");
  PIXOOD_CHECK(a.models.empty() || a.scores.empty(),
               "--scores and --model are exclusive: evaluate saved maps or run a model, not both");
  if (!a.scores.empty())
    for (const std::string& o : a.model_only_given) fail("{} applies to --model runs only", o);
  const DatasetKind kind = parse_dataset_kind(a.dataset);
  EvalDatasetOptions dopt;
  dopt.subset = a.subset;
  dopt.roi_path = a.roi;
  dopt.mask_map = a.mask_map;
  dopt.mask_suffix = a.mask_suffix;
  dopt.laf_root = a.laf_root;
  PIXOOD_CHECK(a.mask_suffix.empty() || kind == DatasetKind::Folder, "--mask-suffix applies to folder only");
  PIXOOD_CHECK(a.laf_root.empty() || kind == DatasetKind::FsLaf, "--laf-root applies to fs_laf only");
  Session s{a, EvalDataset::open(kind, a.root, dopt), {}, {}, false, {}, 1, a.max_frames, {}};
  s.protocols = a.protocol.empty() ? std::vector<std::string>{s.dataset.protocols()[0]}
                                   : split_list(a.protocol, "--protocol");
  for (const std::string& p : s.protocols) s.dataset.check_protocol(p);
  for (const std::string& c : split_list(a.compat, "--compat")) {
    const std::optional<Compat> v = compat_from_name(c);
    PIXOOD_CHECK(v.has_value(), "--compat: '{}' is not exact, smiyc or ood_metrics", c);
    s.compat.push_back(*v);
  }
  s.smiyc_bins = a.segments || std::find(s.compat.begin(), s.compat.end(), Compat::Smiyc) != s.compat.end();
  const bool obstacle_default = kind == DatasetKind::Laf || kind == DatasetKind::Ro21 || kind == DatasetKind::OsdarAr;
  s.track = a.track.empty() ? (obstacle_default ? "obstacle" : "anomaly") : a.track;
  PIXOOD_CHECK(s.track == "anomaly" || s.track == "obstacle", "--track: '{}' is not anomaly or obstacle", s.track);
  PIXOOD_CHECK(a.track.empty() || a.segments, "--track needs --segments");
  PIXOOD_CHECK(a.worst >= 0, "--worst: {} is negative", a.worst);
  s.workers = a.threads > 0 ? a.threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  for (const EvalFrame& f : s.dataset.frames()) s.frame_ids.push_back(f.id);

  const fs::path out(a.out);
  fs::create_directories(out / "state");
  std::vector<Run> runs = make_runs(a, out);
  for (Run& r : runs)
    if (r.model.empty()) r.maps.emplace(r.info.path, s.dataset.frames());
  SignalGuard guard;
  prepare_roi(s, out);

  Report report;
  report.compat = s.compat;
  report.settings = settings_json(a, s);
  report.dataset = s.dataset.describe();
  try {
    for (Run& r : runs) report.runs.push_back(execute_run(s, r, out));
  } catch (const StopRequested& stop) {
    fmt::print("stopped after {} frame(s) (--max-frames); state saved under {}, rerun to continue\n", stop.frames,
               (out / "state").string());
    return;
  }
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  write_report(out.string(), report);

  fmt::print("{} frame(s) of {} ({}), {} run(s) -> {}\n", s.frame_ids.size(), a.dataset, s.dataset.subset(),
             runs.size(), (out / "report.md").string());
  for (const RunResult& r : report.runs)
    for (const ProtocolResult& p : r.protocols) {
      const PixelMetrics& m = p.metrics.at(0);
      fmt::print("  {:<28} {:<7} AP {:6.2f}  FPR95 {:6.2f}  AUROC {:6.2f}  ({})\n", r.run.id, p.protocol, 100 * m.ap,
                 100 * m.fpr95, 100 * m.auroc, compat_name(m.compat));
    }
}

}  // namespace pixood::cli
