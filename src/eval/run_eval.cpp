// `pixood eval`: settings, runs and their resume state, the derived ROI, the report.
#include "eval/run_eval.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <set>
#include <thread>

#include "core/check.h"
#include "core/limits.h"
#include "pixood/numbers.h"
#include "eval/dataset_protocol.h"
#include "eval/eval_run.h"
#include "io/atomic_file.h"
#include "io/json_file.h"
#include "io/regular_file.h"
#include "pixood/version.h"

namespace pixood::eval {

namespace {

namespace fs = std::filesystem;

// The items in their first order, duplicates dropped: "--sizes 640,640" is one run.
template <class T>
std::vector<T> unique_in_order(const std::vector<T>& items) {
  std::vector<T> out;
  for (const T& v : items)
    if (std::find(out.begin(), out.end(), v) == out.end()) out.push_back(v);
  return out;
}

template <class T, class Name>
std::string joined(const std::vector<T>& items, Name name) {
  std::string s;
  for (const T& v : items) s += (s.empty() ? "" : ",") + std::string(name(v));
  return s;
}

void log(const EvalRun& s, const std::string& message) {
  if (s.args.log) s.args.log(message);
}

// The absolute, normal form of a folder path: "maps/" and "maps" are one folder.
std::string normal_dir(const std::string& path) {
  fs::path p = fs::absolute(path).lexically_normal();
  if (p.filename().empty() && p.has_parent_path()) p = p.parent_path();
  return p.string();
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

// The run's identity for resuming: what its numbers depend on.
nlohmann::json run_fingerprint(const EvalRun& s, const Run& run) {
  nlohmann::json j;
  j["version"] = 2;  // 2: frames carry the stamps of their files (RunState), maps may be rescaled
  j["dataset"] = s.dataset.name();
  j["root"] = normal_dir(s.dataset.root());
  j["subset"] = s.dataset.subset();
  j["frames"] = s.dataset.frames().size();
  j["protocols"] = s.protocols;
  j["roi"] = s.dataset.roi() ? s.dataset.roi()->source : "";
  j["roi_inside"] = s.dataset.roi() ? count_pixels(s.dataset.roi()->inside).positives : 0;  // the 1s
  j["mask_map"] = s.dataset.mask_map() ? s.dataset.mask_map()->text() : "";
  j["smiyc_bins"] = s.smiyc_bins;
  j["source"] = run.info.source;
  j["path"] = normal_dir(run.info.path);
  if (run.info.source == "model") {
    j["size"] = run.info.size;
    j["scoring"] = run.info.scoring;
    j["classes"] = s.args.classes.text();
    j["backend"] = name(s.args.backend);
    j["precision"] = name(s.args.precision);
    const std::optional<FileStamp> m = file_stamp(run.model);
    PIXOOD_CHECK(m.has_value(), "model '{}' is not a regular file", run.model);
    j["model_bytes"] = m->bytes;
    j["model_mtime_ns"] = m->mtime_ns;  // since 1970; each frame's own files are in its stamp
  }
  return j;
}

// What each frame's numbers come from: its labels, its image (model runs) or its map (score runs).
std::vector<std::string> frame_stamps(const EvalRun& s, const Run& run) {
  std::vector<std::string> out;
  for (size_t i = 0; i < s.frame_ids.size(); ++i) {
    const EvalFrame& f = s.dataset.frames()[s.first + i];
    std::string map;
    if (run.model.empty()) {
      try {
        map = run.maps->locate(f);
      } catch (const Error&) {
        map = (fs::path(run.info.path) / (f.id + ".anomaly.npy")).string();  // missing: the pass says so
      }
    }
    out.push_back(frame_stamp({f.label_path, run.model.empty() ? std::string() : f.image_path, map}));
  }
  return out;
}

// The float16 histograms keep the order of scores when the scores use the float16 grid: they lie within its
// range (|v| <= 65504) and span at least kMinLevels of its steps (maps in [0, 1] span 1024 to 2048 and more). A
// range off the grid (logits + 1000, maps x 1e-9 or x 1e5) would merge scores that differ: such score maps are
// rescaled to [0, 1] (order-preserving) and evaluated again, saved maps and a model's maps alike, so that a model
// run and an evaluation of the same model's saved maps agree.
constexpr double kMinLevels = 256;

std::optional<std::pair<double, double>> needs_rescale(const RunState& state) {
  double lo = INFINITY, hi = -INFINITY;
  for (size_t k = 0; k < state.protocols().size(); ++k)
    for (const FrameRow& r : state.rows(k))
      if (!std::isnan(r.lo)) lo = std::min(lo, r.lo), hi = std::max(hi, r.hi);
  if (!(lo < hi) || !std::isfinite(lo) || !std::isfinite(hi)) return std::nullopt;  // constant, or no pixels
  constexpr double kHalfMax = 65504;
  const double top = std::max(std::abs(lo), std::abs(hi));
  const double step = top < 0x1p-14 ? 0x1p-24 : std::exp2(std::floor(std::log2(top)) - 10);  // float16 spacing
  if (top <= kHalfMax && (hi - lo) / step >= kMinLevels) return std::nullopt;
  return std::make_pair(lo, hi);
}

// A protocol without positive (or negative) pixels has no AP / FPR95: an error that says why, with the mask map
// that 0 / 255 masks need.
void check_classes_present(const EvalRun& s, const Run& run, const RunState& state) {
  for (size_t k = 0; k < state.protocols().size(); ++k) {
    const uint64_t pos = state.pixels(k).positives(), neg = state.pixels(k).negatives();
    if (pos > 0 && neg > 0) continue;
    std::string hint;
    const std::set<uint32_t> seen = s.dataset.raw_label_values(0, 8);
    if (s.dataset.mask_map() && seen == std::set<uint32_t>{0, 255})
      hint = fmt::format("; the masks hold the values 0 and 255 only, which the mask map {} makes {}: if 255 marks "
                         "the anomaly, pass option mask_map 0:0,255:1",
                         s.dataset.mask_map()->text(), pos == 0 ? "void (not counted)" : "positives");
    else if (!seen.empty()) {
      std::string values;
      for (uint32_t v : seen) values += (values.empty() ? "" : ", ") + std::to_string(v);
      hint = fmt::format("; the first label files hold the values {{{}}}{}", values,
                         s.dataset.mask_map() ? " (map them with option mask_map)" : "");
    }
    fail("{}, protocol {}: no {} pixel in {} frame(s) ({} positive, {} negative, after the dataset's label "
         "conversion), so AP, FPR95 and AUROC are undefined{}",
         run.info.id, state.protocols()[k], pos == 0 ? "positive (anomaly)" : "negative (in-distribution)",
         state.frames_done(), pos, neg, hint);
  }
}

RunResult execute_run(EvalRun& s, Run& run, const fs::path& out) {
  fs::create_directories(run.state_dir);
  nlohmann::json fp = run_fingerprint(s, run);
  const fs::path fp_file = run.state_dir / "settings.json";
  run.stamps = frame_stamps(s, run);
  RunState state(s.protocols, s.smiyc_bins);
  nlohmann::json old = read_json_or_null(fp_file);
  if (old.is_object() && old.contains("rescale") && old["rescale"].is_array() && old["rescale"].size() == 2) {
    run.rescale = std::make_pair(old["rescale"][0].get<double>(), old["rescale"][1].get<double>());
    old.erase("rescale");
  }
  if (old == fp) {
    std::string why;
    if (!state.restore(run.state_dir.string(), s.frame_ids, run.stamps, &why)) {
      log(s, fmt::format("{}: saved state unusable ({}); starting over", run.info.id, why));
      fs::remove_all(run.state_dir);
      run.rescale.reset();
    } else {
      if (!why.empty()) log(s, fmt::format("{}: {}", run.info.id, why));
      if (state.frames_done() > 0)
        log(s, fmt::format("{}: resuming after {} of {} frames", run.info.id, state.frames_done(),
                           s.frame_ids.size()));
    }
  } else {
    if (fs::exists(fp_file)) log(s, fmt::format("{}: saved state has other settings; starting over", run.info.id));
    fs::remove_all(run.state_dir);
    run.rescale.reset();
  }
  fs::create_directories(run.state_dir);
  if (run.rescale) fp["rescale"] = {run.rescale->first, run.rescale->second};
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
  if (const auto range = needs_rescale(state)) {
    const std::string what = fmt::format("{}: its scores span [{:g}, {:g}], which the float16 histograms cannot tell "
                                         "apart (off the float16 range or too few of its steps)",
                                         run.info.id, range->first, range->second);
    PIXOOD_CHECK(!run.rescale, "{} even after rescaling", what);
    log(s, fmt::format("warning: {}; evaluating {} again rescaled to [0, 1] (order-preserving)", what,
                       run.model.empty() ? "the maps" : "every frame"));
    run.rescale = range;
    fs::remove_all(run.state_dir);
    fs::create_directories(run.state_dir);
    fp["rescale"] = {range->first, range->second};
    write_json_file(fp_file, fp);
    state = RunState(s.protocols, s.smiyc_bins);
    pixel_pass(s, run, state, det ? &*det : nullptr, cache_maps);
  }
  check_classes_present(s, run, state);
  run.info.details["rescaled_from"] =
      run.rescale ? nlohmann::json::array({run.rescale->first, run.rescale->second}) : nlohmann::json(nullptr);

  if (s.args.segments) {
    std::vector<SegmentConfig> configs;
    for (size_t k = 0; k < s.protocols.size(); ++k)
      configs.push_back(SegmentConfig::of_track(s.track, state.pixels(k).metrics(Compat::Smiyc).best_f1_threshold));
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
    if (state.segment_frames_done() < s.frame_ids.size()) segment_pass(s, run, state);
  }
  RunResult result;
  result.run = run.info;
  for (size_t k = 0; k < s.protocols.size(); ++k)
    result.protocols.push_back(
        protocol_result(state, k, s.compat, s.args.segments ? std::string(track_name(s.track)) : std::string()));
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
  nlohmann::json key = {{"root", normal_dir(s.dataset.root())},
                        {"dataset", s.dataset.name()},
                        {"derivation", s.dataset.definition().roi_derivation()},
                        {"labels", s.dataset.roi_labels_stamp()}};  // replaced labels derive it again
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
  PIXOOD_CHECK(a.names.empty() || a.names.size() == sources.size(), "names: {} name(s) for {} source(s)",
               a.names.size(), sources.size());
  std::vector<int> sizes = {0};
  if (!a.sizes.empty()) {
    sizes = unique_in_order(a.sizes);
    for (int v : sizes) PIXOOD_CHECK(v > 0, "sizes: {} is not a positive resolution label", v);
  }
  PIXOOD_CHECK(!a.scorings.empty() || a.models.empty(), "scorings: no scoring variant to run the models with");
  const std::vector<Scoring> scorings = unique_in_order(a.scorings);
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
    PIXOOD_CHECK(fs::is_regular_file(src), "model '{}' does not exist", src);
    for (int size : sizes)
      for (const Scoring variant : scorings) {
        const std::string scoring(pixood::name(variant));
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
          {"dataset", s.dataset.name()},
          {"root", fs::path(a.root).lexically_normal().string()},
          {"subset", s.dataset.subset()},
          {"protocols", s.protocols},
          {"roi", a.roi},
          {"mask_map", a.mask_map ? a.mask_map->text() : ""},
          {"mask_suffix", a.mask_suffix},
          {"laf_root", a.laf_root},
          {"models", a.models},
          {"scores", a.scores},
          {"names", a.names},
          {"sizes", joined(a.sizes, [](int v) { return std::to_string(v); })},
          {"scoring", a.models.empty() ? "" : joined(a.scorings, [](Scoring v) { return name(v); })},
          {"classes", a.classes.text()},
          {"backend", name(a.backend)},
          {"precision", name(a.precision)},
          {"compat", compat},
          {"segments", a.segments},
          {"track", a.segments ? track_name(s.track) : ""},
          {"worst", a.worst},
          {"threads", a.threads},
          {"score_quantisation", "float16 histograms (exact for float16 scores; score maps off the float16 grid are "
                                 "rescaled to [0, 1] first: runs[].details.rescaled_from)"}};
}

}  // namespace

EvalSummary run_eval(const EvalOptions& a) {
  const auto t0 = std::chrono::steady_clock::now();
  PIXOOD_CHECK(!(a.models.empty() && a.scores.empty()), "eval: no models and no score folders to evaluate");
  PIXOOD_CHECK(a.models.empty() || a.scores.empty(), "eval: give models or score folders, not both");
  EvalDatasetOptions dopt;
  dopt.subset = a.subset;
  dopt.roi_path = a.roi;
  dopt.mask_map = a.mask_map;
  dopt.mask_suffix = a.mask_suffix;
  dopt.laf_root = a.laf_root;
  EvalRun s{a, EvalDataset::open(a.dataset, a.root, dopt), {}, {}, false, {}, 1, a.max_frames, {}};
  s.protocols = a.protocols.empty() ? std::vector<std::string>{s.dataset.protocols()[0]} : unique_in_order(a.protocols);
  check_protocols(s.dataset.definition(), s.protocols);
  PIXOOD_CHECK(!a.compat.empty(), "compat: no metric computation asked for");
  s.compat = unique_in_order(a.compat);
  s.smiyc_bins = a.segments || std::find(s.compat.begin(), s.compat.end(), Compat::Smiyc) != s.compat.end();
  s.track = a.track.value_or(s.dataset.definition().default_track());
  PIXOOD_CHECK(!a.track || a.segments, "track needs segments");
  PIXOOD_CHECK(a.worst >= 0, "worst: {} is negative", a.worst);
  check_thread_count(a.threads, "threads");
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
