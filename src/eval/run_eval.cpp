// `pixood eval`: settings, runs and their resume state, the derived ROI, the report.
#include "eval/run_eval.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <thread>

#include "core/check.h"
#include "core/limits.h"
#include "pixood/numbers.h"
#include "eval/eval_run.h"
#include "io/atomic_file.h"
#include "io/json_file.h"
#include "pixood/version.h"

namespace pixood::eval {

namespace {

namespace fs = std::filesystem;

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

void log(const EvalRun& s, const std::string& message) {
  if (s.args.log) s.args.log(message);
}

// "a,b" → {1, 2}; errors name the option.
std::vector<int> parse_ints(const std::string& text, const std::string& option) {
  std::vector<int> out;
  for (const std::string& item : split_list(text, option)) {
    try {
      out.push_back(parse_number<int>(item, option));
    } catch (const Error& e) {
      fail("{} (in the comma-separated list '{}')", e.what(), text);
    }
  }
  return out;
}

std::string folder_name(const std::string& path) {
  fs::path p = fs::path(path).lexically_normal();
  if (p.filename().empty()) p = p.parent_path();
  const std::string name = fs::absolute(p).filename().string();
  return name.empty() ? std::string("scores") : name;
}

void write_json_file(const fs::path& path, const nlohmann::json& j) {
  fs::create_directories(path.parent_path());
  write_file_atomic(path.string(), j.dump(2) + "\n");
}

SegmentConfig segment_config(const std::string& track, double threshold) {
  return track == "anomaly" ? SegmentConfig::anomaly_track(threshold) : SegmentConfig::obstacle_track(threshold);
}

// Count, total size and newest modification time of the maps below a score folder: rewritten maps start over.
nlohmann::json scores_digest(const std::string& dir) {
  uint64_t count = 0, bytes = 0;
  int64_t newest = std::numeric_limits<int64_t>::min();  // file_clock counts can be negative
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (!e.is_regular_file() || name.size() < 12 || name.substr(name.size() - 12) != ".anomaly.npy") continue;
    ++count;
    bytes += e.file_size();
    newest = std::max<int64_t>(newest, e.last_write_time().time_since_epoch().count());
  }
  return {{"maps", count}, {"bytes", bytes}, {"newest", newest}};
}

// The run's identity for resuming: what its numbers depend on.
nlohmann::json run_fingerprint(const EvalRun& s, const Run& run) {
  nlohmann::json j;
  j["version"] = 1;
  j["dataset"] = dataset_kind_name(s.dataset.kind());
  j["root"] = fs::absolute(s.dataset.root()).lexically_normal().string();
  j["subset"] = s.dataset.subset();
  j["frames"] = s.dataset.frames().size();
  j["protocols"] = s.protocols;
  j["roi"] = s.dataset.roi() ? s.dataset.roi()->source : "";
  j["roi_inside"] = s.dataset.roi() ? count_pixels(s.dataset.roi()->inside).positives : 0;  // the 1s
  j["mask_map"] = s.dataset.mask_map() ? s.dataset.mask_map()->text() : "";
  j["smiyc_bins"] = s.smiyc_bins;
  j["source"] = run.info.source;
  j["path"] = fs::absolute(run.info.path).lexically_normal().string();
  if (run.info.source == "model") {
    j["size"] = run.info.size;
    j["scoring"] = run.info.scoring;
    j["classes"] = s.args.classes.text();
    j["backend"] = name(s.args.backend);
    j["precision"] = name(s.args.precision);
    j["model_bytes"] = fs::file_size(run.model);
    j["model_mtime"] = fs::last_write_time(run.model).time_since_epoch().count();
  } else {
    j["scores"] = scores_digest(run.info.path);
  }
  return j;
}

RunResult execute_run(EvalRun& s, Run& run, const fs::path& out) {
  fs::create_directories(run.state_dir);
  const nlohmann::json fp = run_fingerprint(s, run);
  const fs::path fp_file = run.state_dir / "settings.json";
  RunState state(s.protocols, s.smiyc_bins);
  if (read_json_or_null(fp_file) == fp) {
    std::string why;
    if (!state.restore(run.state_dir.string(), s.frame_ids, &why)) {
      log(s, fmt::format("{}: saved state unusable ({}); starting over", run.info.id, why));
      fs::remove_all(run.state_dir);
    } else if (state.frames_done() > 0) {
      log(s, fmt::format("{}: resuming after {} of {} frames", run.info.id, state.frames_done(), s.frame_ids.size()));
    }
  } else if (fs::exists(fp_file)) {
    log(s, fmt::format("{}: saved state has other settings; starting over", run.info.id));
    fs::remove_all(run.state_dir);
  }
  fs::create_directories(run.state_dir);
  write_json_file(fp_file, fp);

  std::optional<Detector> det;
  if (!run.model.empty()) {
    det.emplace(open_detector(s, run));
    const ModelInfo& mi = det->info();
    if (run.info.size == 0) run.info.size = det->session().label();
    std::vector<std::string> class_names;
    for (int c : det->classes()) class_names.push_back(mi.classes.at(static_cast<size_t>(c)));
    run.info.details = {{"label", det->session().label()},
                        {"classes", class_names},
                        {"backbone", mi.backbone.arch},
                        {"backend", name(s.args.backend)},
                        {"precision", name(s.args.precision)}};
  }
  const bool cache_maps = s.args.segments && det.has_value();
  pixel_pass(s, run, state, det ? &*det : nullptr, cache_maps);
  if (s.shard) return {};  // the rest needs every frame: it runs after merge_shards()

  if (s.args.segments) {
    std::vector<SegmentConfig> configs;
    for (size_t k = 0; k < s.protocols.size(); ++k)
      configs.push_back(segment_config(s.track, state.pixels(k).metrics(Compat::Smiyc).best_f1_threshold));
    state.start_segments(configs);
    std::string why;
    if (!state.restore_segments(run.state_dir.string(), s.frame_ids, &why)) {
      log(s, fmt::format("{}: saved segment state unusable ({}); redoing the segment pass", run.info.id, why));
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
  remove_stale_overlays(out.string(), result);
  if (det && run.maps && !s.args.keep_maps) {
    run.maps.reset();
    fs::remove_all(run.state_dir / "maps");
  }
  return result;
}

// The ROI of LaF "full" when no --roi is given: derived once, cached as roi_derived.png in the report folder.
void prepare_roi(EvalRun& s, const fs::path& out) {
  if (!s.dataset.needs_derived_roi(s.protocols)) return;
  const fs::path png = out / "roi_derived.png", meta = out / "state" / "roi_derived.json";
  nlohmann::json key = {{"root", fs::absolute(s.dataset.root()).lexically_normal().string()},
                        {"split", s.dataset.subset().rfind("test", 0) == 0 ? "test" : "train"},
                        {"band_divisor", kRoiBandDivisor}};
  if (fs::exists(png) && read_json_or_null(meta) == key) {
    RoiMask roi = read_roi(png.string());
    roi.source = "derived";
    s.dataset.set_roi(std::move(roi));
    return;
  }
  RoiMask roi = s.dataset.derive_roi([&](int64_t done, int64_t total) {
    if (s.args.progress) s.args.progress("deriving the full-frame ROI", done, total, "");
  });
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

std::vector<Run> make_runs(const EvalOptions& a, const fs::path& out) {
  std::vector<std::string> sources = a.models.empty() ? a.scores : a.models;
  PIXOOD_CHECK(a.names.empty() || a.names.size() == sources.size(), "--name: {} name(s) for {} source(s)",
               a.names.size(), sources.size());
  std::vector<int> sizes = {0};
  if (!a.sizes.empty()) {
    sizes = parse_ints(a.sizes, "--sizes");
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

nlohmann::json settings_json(const EvalOptions& a, const EvalRun& s) {
  nlohmann::json compat = nlohmann::json::array();
  for (Compat c : s.compat) compat.push_back(compat_name(c));
  return {{"pixood_version", version()},
          {"dataset", a.dataset},
          {"root", fs::path(a.root).lexically_normal().string()},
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
          {"classes", a.classes.text()},
          {"backend", name(a.backend)},
          {"precision", name(a.precision)},
          {"compat", compat},
          {"segments", a.segments},
          {"track", a.segments ? s.track : ""},
          {"worst", a.worst},
          {"threads", a.threads},
          {"score_quantisation", "float16 histograms (exact for float16 scores)"}};
}

}  // namespace

EvalSummary run_eval(const EvalOptions& a) {
  const auto t0 = std::chrono::steady_clock::now();
  PIXOOD_CHECK(!(a.models.empty() && a.scores.empty()), "eval: no models and no score folders to evaluate");
  PIXOOD_CHECK(a.models.empty() || a.scores.empty(), "eval: give models or score folders, not both");
  const DatasetKind kind = parse_dataset_kind(a.dataset);
  EvalDatasetOptions dopt;
  dopt.subset = a.subset;
  dopt.roi_path = a.roi;
  dopt.mask_map = a.mask_map;
  dopt.mask_suffix = a.mask_suffix;
  dopt.laf_root = a.laf_root;
  PIXOOD_CHECK(a.mask_suffix.empty() || kind == DatasetKind::Folder, "--mask-suffix applies to folder only");
  PIXOOD_CHECK(a.laf_root.empty() || kind == DatasetKind::FsLaf, "--laf-root applies to fs_laf only");
  EvalRun s{a, EvalDataset::open(kind, a.root, dopt), {}, {}, false, {}, 1, a.max_frames, {}};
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
  check_thread_count(a.threads, "--threads");
  s.workers = a.threads > 0 ? a.threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  for (const EvalFrame& f : s.dataset.frames()) s.frame_ids.push_back(f.id);
  if (a.shard_begin != -1 || a.shard_end != -1) {
    const auto n = static_cast<int64_t>(s.frame_ids.size());
    PIXOOD_CHECK(0 <= a.shard_begin && a.shard_begin < a.shard_end && a.shard_end <= n,
                 "eval: shard [{}, {}) is not a range of frames of the {} in the dataset", a.shard_begin, a.shard_end, n);
    PIXOOD_CHECK(a.max_frames == -1, "eval: a shard takes no max_frames");
    s.shard = true;
    s.first = static_cast<size_t>(a.shard_begin);
    s.frame_ids = std::vector<std::string>(s.frame_ids.begin() + a.shard_begin, s.frame_ids.begin() + a.shard_end);
  }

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
  EvalSummary sum;
  sum.frames = s.frame_ids.size();
  sum.runs = runs.size();
  sum.subset = s.dataset.subset();
  sum.state = (out / "state").string();
  try {
    for (Run& r : runs) report.runs.push_back(execute_run(s, r, out));
    if (s.shard) {
      sum.shard = true;
      sum.frames = s.frame_ids.size();
      return sum;
    }
  } catch (const StopRequested& stop) {
    sum.stopped = true;
    sum.stopped_after = stop.frames;
    return sum;
  }
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  write_report(out.string(), report);
  sum.report = (out / "report.md").string();
  for (const RunResult& r : report.runs)
    for (const ProtocolResult& p : r.protocols) {
      const PixelMetrics& m = p.metrics.at(0);
      // A constant score ties every pixel: its AP is the positive rate, the floor a useful method must clear.
      const double chance = m.positives + m.negatives ? static_cast<double>(m.positives) /
                                                            static_cast<double>(m.positives + m.negatives)
                                                      : 0.0;
      sum.rows.push_back({r.run.id, p.protocol, std::string(compat_name(m.compat)), m.ap, m.fpr95, m.auroc, chance});
    }
  return sum;
}

}  // namespace pixood::eval
