// The fit pipeline: options checked, features cached, decoder, prototypes, N–P model, evaluation, model + report.
#include "fit/fit_model.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <chrono>
#include <filesystem>
#include <numeric>
#include <set>
#include <system_error>

#include "core/check.h"
#include "core/limits.h"
#include "core/threads.h"
#include "data/patch_labels.h"
#include "fit/feature_cache.h"
#include "fit/fit_eval.h"
#include "io/atomic_file.h"
#include "io/file_format.h"
#include "io/pth.h"
#include "io/safetensors.h"
#include "model/arch.h"
#include "model/backbone_loader.h"
#include "model/pixood_file.h"
#include "pixood/detector.h"
#include "pixood/numbers.h"
#include "pixood/version.h"

namespace pixood {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// The output's folder exists (created if needed) and takes a file: fails early instead of after hours of training.
void check_writable(const std::string& file, const char* what) {
  const fs::path p(file);
  const fs::path dir = p.parent_path().empty() ? fs::path(".") : p.parent_path();
  std::error_code ec;
  fs::create_directories(dir, ec);
  PIXOOD_CHECK(!ec && fs::is_directory(dir), "cannot write the {} '{}': its folder '{}' cannot be created{}", what,
               file, dir.string(), ec ? ": " + ec.message() : "");
  try {
    AtomicFile probe(file + ".probe");
  } catch (const Error& e) {
    fail("cannot write the {} '{}': {}", what, file, e.what());
  }
}

}  // namespace

std::vector<int> default_eval_classes(const std::vector<std::string>& names, std::string* warning) {
  // A railway set (RailSem19 names): the track the train drives on. A city set: road + sidewalk, the original's.
  std::vector<int> track;
  for (int c = 0; c < static_cast<int>(names.size()); ++c)
    for (const char* t : kTrackClassNames)
      if (names[static_cast<size_t>(c)] == t) track.push_back(c);
  if (!track.empty()) return track;
  if (names.size() >= 2 && names[0] == "road" && names[1] == "sidewalk") return {0, 1};
  std::vector<int> first = names.size() >= 2 ? std::vector<int>{0, 1} : std::vector<int>{0};
  if (warning) {
    std::string which;
    for (int c : first) which += fmt::format("{}{} '{}'", which.empty() ? "" : ", ", c, names[static_cast<size_t>(c)]);
    *warning = fmt::format("no default evaluation classes for these class names: the model's anomaly score will be "
                           "1 - max over train ids {}, which is only right if those are the surfaces obstacles stand "
                           "on; pass --eval-classes (names or ids) to say which classes are normal",
                           which);
  }
  return first;
}

namespace {

std::vector<int> eval_class_list(const std::string& text, const std::vector<std::string>& names,
                                 std::string* warning) {
  if (text.empty()) return default_eval_classes(names, warning);
  try {
    return ClassSelection::parse(text).resolve(names, {});
  } catch (const Error& e) {
    fail("option eval_classes: {}", e.what());
  }
}

std::string backbone_reference(const std::string& backbone, const std::string& out) {
  std::error_code ec;
  const fs::path b = fs::weakly_canonical(fs::absolute(backbone), ec);
  const fs::path dir = fs::weakly_canonical(fs::absolute(out).parent_path(), ec);
  const fs::path rel = b.lexically_relative(dir);
  return rel.empty() ? b.string() : rel.string();
}

TensorMap checkpoint_tensors(const std::string& path) {
  const FileFormat f = detect_file_format(path);
  if (f == FileFormat::Safetensors) return read_safetensors(path).tensors;
  if (f == FileFormat::PyTorchZip || f == FileFormat::PyTorchLegacy) return read_pth(path);
  fail("{}: not a backbone checkpoint (expected a PyTorch .pth zip or a safetensors file)", path);
}

// Patch labels of every cached frame; labels other than a class or 255 are refused naming the frame.
std::vector<std::vector<uint8_t>> patch_labels_of(const TrainingDataset& ds, const FeatureCache& cache, int patch,
                                                  int classes) {
  std::vector<std::vector<uint8_t>> out;
  for (size_t i = 0; i < ds.size(); ++i) {
    const TrainFrame t = load_cached(ds, cache, i);
    const auto* l = t.labels.data_as<uint8_t>();
    for (int64_t k = 0; k < t.labels.numel(); ++k)
      PIXOOD_CHECK(l[k] < classes || l[k] == kIgnoreLabel, "frame '{}': label {} is neither a class (0..{}) nor 255",
                   ds.frame(i).name, l[k], classes - 1);
    out.push_back(patch_labels({l, static_cast<size_t>(t.labels.numel())}, static_cast<int>(t.labels.dim(0)),
                               static_cast<int>(t.labels.dim(1)), patch));
  }
  return out;
}

std::vector<int64_t> class_counts(const std::vector<std::vector<uint8_t>>& labels, int classes) {
  std::vector<int64_t> n(static_cast<size_t>(classes), 0);
  for (const auto& f : labels)
    for (uint8_t l : f)
      if (l != kIgnoreLabel) ++n[l];
  return n;
}

// Train-id relabelling when classes are dropped: lut[old id] = new id, 255 for dropped ones and for 255.
struct ClassMap {
  std::vector<uint8_t> lut;
  bool identity = true;
};

void remap(std::vector<std::vector<uint8_t>>& labels, const ClassMap& map) {
  if (map.identity) return;
  for (auto& f : labels)
    for (uint8_t& l : f) l = map.lut[l];
}

// The cached frame with its pixel labels relabelled (a copy) when classes were dropped.
TrainFrame remapped(TrainFrame t, const ClassMap& map) {
  if (map.identity) return t;
  Tensor labels = Tensor::zeros(DType::U8, t.labels.shape());
  const auto* src = t.labels.data_as<uint8_t>();
  auto* dst = labels.mutable_data_as<uint8_t>();
  for (int64_t i = 0; i < labels.numel(); ++i) dst[i] = map.lut[src[i]];
  t.labels = std::move(labels);
  return t;
}

nlohmann::json numbers(const std::vector<double>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (double x : v) a.push_back(std::isfinite(x) ? nlohmann::json(x) : nlohmann::json());
  return a;
}

void write_text(const std::string& path, const std::string& text) {
  AtomicFile f(path);
  f.write(text.data(), text.size());
  f.commit();
}

}  // namespace

void check_fit_options(const FitOptions& o) {
  check_thread_count(o.threads, "FitOptions::threads");
  check_in_range(o.label, "fit: option label", 1, kMaxModelLabel);
  check_in_range(o.np_grid, "fit: option np_grid", 2, 4000);
  check_in_range(o.decoder.epochs, "fit: option epochs", 0, kMaxFitEpochs);
  check_in_range(o.decoder.batch, "fit: option batch", 1, kMaxFitBatch);
  check_in_range(o.decoder.lr, "fit: option lr", 1e-12, 1e3);
  check_in_range(o.decoder.weight_decay, "fit: option weight_decay", 0, 1e3);
  check_in_range(o.prototypes.prototypes, "fit: option prototypes", 1, 1000);
  check_in_range(o.prototypes.epochs, "fit: option knn_epochs", 0, kMaxFitEpochs);
  check_in_range(o.prototypes.lr, "fit: option knn_lr", 1e-12, 1e3);
  check_in_range(o.min_class_patches, "fit: option min_class_patches", 3, 1'000'000'000);
  check_in_range(o.table_max_error, "fit: table_max_error", 0, 1);
  PIXOOD_CHECK(o.taps.size() <= static_cast<size_t>(kMaxDepth), "fit: option taps: {} taps (at most {})", o.taps.size(),
               kMaxDepth);
  for (int t : o.taps) check_in_range(t, "fit: option taps", 0, kMaxDepth - 1);
}

FitSummary fit_model(const TrainingDataset& train, const TrainingDataset* val, const FitOptions& o) {
  const auto t_start = Clock::now();
  nlohmann::json timings = nlohmann::json::object();
  const auto log = [&](const std::string& m) {
    if (o.log) o.log(m);
  };
  const auto stage = [&](const std::string& name) -> FitProgress {
    if (!o.progress) return {};
    return [&o, name](int64_t d, int64_t t, const std::string& n) { o.progress(name, d, t, n); };
  };
  PIXOOD_CHECK(!o.out.empty(), "fit: no output model path (option out)");
  check_fit_options(o);
  PIXOOD_CHECK(o.threshold_quantile >= 0 && o.threshold_quantile <= 1, "threshold quantile {} outside [0, 1]",
               o.threshold_quantile);
  const ThreadScope threads(o.threads);
  PIXOOD_CHECK(train.size() > 0, "the training dataset is empty (no frames)");
  const std::vector<std::string> all_names = train.class_names();
  int C = static_cast<int>(all_names.size());
  PIXOOD_CHECK(C >= 1 && C <= 254, "the training dataset has {} classes (need 1..254)", C);
  if (val) {
    PIXOOD_CHECK(val->size() > 0, "the validation dataset is empty (no frames)");
    PIXOOD_CHECK(val->class_names() == all_names,
                 "the validation dataset's classes differ from the training dataset's");
  }
  std::vector<std::string> warnings;
  const auto warn = [&](const std::string& m) {
    warnings.push_back(m);
    log("warning: " + m);
  };
  if (val) {
    // Validation frames that are also training frames would give training-set metrics and threshold.
    std::set<std::string> trained;
    for (size_t i = 0; i < train.size(); ++i)
      if (!train.frame(i).image_path.empty())
        trained.insert(fs::absolute(train.frame(i).image_path).lexically_normal().string());
    size_t shared = 0;
    std::string example;
    for (size_t i = 0; i < val->size(); ++i) {
      const std::string& p = val->frame(i).image_path;
      if (!p.empty() && trained.count(fs::absolute(p).lexically_normal().string())) {
        if (shared++ == 0) example = p;
      }
    }
    PIXOOD_CHECK(shared == 0,
                 "the validation split shares {} of its {} frame(s) with the training split (e.g. '{}'): its metrics "
                 "and the threshold would come from training frames. Give validation frames the fit does not train "
                 "on (a separate split, or option split_file and option val_split_file naming disjoint frames), or no "
                 "validation split",
                 shared, val->size(), example);
  }
  std::string default_warning;
  std::vector<int> eval_classes = eval_class_list(o.eval_classes, all_names, &default_warning);
  if (!default_warning.empty()) warn(default_warning);
  check_writable(o.out, "model");
  const std::string stem = (fs::path(o.out).parent_path() / fs::path(o.out).stem()).string();
  FitSummary summary{o.out, stem + ".report.json", stem + ".report.md", {}};
  check_writable(summary.report_json, "report");

  // Backbone and feature cache.
  auto t = Clock::now();
  const LoadedBackbone loaded = load_backbone(o.backbone);
  const ArchConfig& arch = loaded.weights.arch;
  const std::vector<int> taps = taps_or_default(o.taps, arch.depth);
  PIXOOD_CHECK(!taps.empty(), "option taps: no blocks given");
  for (int tap : taps)
    PIXOOD_CHECK(tap >= 0 && tap < arch.depth, "option taps: block {} is out of range for the {}-block backbone {}", tap,
                 arch.depth, o.backbone);
  const int64_t L = static_cast<int64_t>(taps.size()), D = arch.embed_dim;
  std::shared_ptr<Backend> backend = get_backend(o.backend);
  BackboneStage backbone(loaded.weights, backend, Precision::FP32);
  FeatureSpec spec;
  spec.backbone_fingerprint = file_fingerprint(o.backbone);
  spec.taps = taps;
  spec.label = o.label;
  spec.rounding = o.rounding;
  spec.backend = std::string(name(o.backend));
  const std::string cache_root = o.cache_dir.empty() ? o.out + ".cache" : o.cache_dir;
  const FeatureCache train_cache(cache_root, spec, "train");
  std::optional<FeatureCache> val_cache;
  if (val) val_cache.emplace(cache_root, spec, "val");
  timings["load_backbone"] = seconds_since(t);

  t = Clock::now();
  const ExtractionStats train_x = extract_features(train, train_cache, backbone, spec, stage("features train"));
  log(fmt::format("features: {} frame(s) extracted, {} reused from {}", train_x.computed, train_x.reused,
                  train_cache.folder()));
  ExtractionStats val_x;
  if (val) {
    val_x = extract_features(*val, *val_cache, backbone, spec, stage("features val"));
    log(fmt::format("features (val): {} frame(s) extracted, {} reused", val_x.computed, val_x.reused));
  }
  timings["features"] = seconds_since(t);
  std::vector<std::vector<uint8_t>> train_labels = patch_labels_of(train, train_cache, arch.patch, C);
  const std::vector<int64_t> all_counts = class_counts(train_labels, C);

  // Every class needs patches (prototypes) and at least two (its N–P covariance): an error naming the class, as
  // the original fails, or with drop_empty_classes the class leaves the model and its pixels are ignored.
  ClassMap cmap;
  cmap.lut.assign(256, kIgnoreLabel);
  std::vector<std::string> names, dropped;
  PIXOOD_CHECK(o.min_class_patches >= 3, "option min_class_patches {}: at least 3 (a 2-D covariance of fewer points is "
               "singular)", o.min_class_patches);
  const int64_t need = o.min_class_patches;
  for (int c = 0; c < C; ++c) {
    const auto k = static_cast<size_t>(c);
    if (all_counts[k] >= need) {
      cmap.lut[k] = static_cast<uint8_t>(names.size());
      names.push_back(all_names[k]);
      continue;
    }
    PIXOOD_CHECK(o.drop_empty_classes || all_counts[k] > 0,
                 "class {} '{}' has no training patches: no {}x{} patch of the {} training frame(s) has >= 90% of its "
                 "pixels labelled {} (option drop_empty_classes leaves such classes out of the model)",
                 c, all_names[k], arch.patch, arch.patch, train.size(), c);
    PIXOOD_CHECK(o.drop_empty_classes,
                 "class {} '{}' has only {} training patch(es); each class needs at least {} (option min_class_patches), "
                 "because its N-P model is a 2-D Gaussian whose covariance is singular with fewer "
                 "(option drop_empty_classes leaves such classes out of the model)",
                 c, all_names[k], all_counts[k], need);
    dropped.push_back(all_names[k]);
    cmap.identity = false;
  }
  PIXOOD_CHECK(!names.empty(), "no class has {} or more training patches", need);
  if (!cmap.identity) {
    log(fmt::format("dropped {} class(es) without training patches (fewer than {}): {}", dropped.size(), need,
                    fmt::join(dropped, ", ")));
    remap(train_labels, cmap);
    std::vector<int> kept;
    for (int e : eval_classes)
      if (cmap.lut[static_cast<size_t>(e)] != kIgnoreLabel) kept.push_back(cmap.lut[static_cast<size_t>(e)]);
    PIXOOD_CHECK(!kept.empty(), "option eval_classes: every eval class was dropped (no training patches)");
    eval_classes = kept;
    C = static_cast<int>(names.size());
  }
  const std::vector<int64_t> train_counts = class_counts(train_labels, C);
  const TrainFrameSource train_source = [&](size_t i) { return remapped(load_cached(train, train_cache, i), cmap); };

  // Decoder.
  t = Clock::now();
  DecoderTrainOptions dopt = o.decoder;
  dopt.seed = o.seed;
  const DecoderFitResult dec = train_decoder(train.size(), train_source, L * D, C, dopt, stage("decoder"));
  timings["decoder"] = seconds_since(t);

  // Prototypes on the last tap, batches of frames fixed once (as the original caches its loader's batches).
  t = Clock::now();
  std::vector<size_t> frame_order(train.size());
  std::iota(frame_order.begin(), frame_order.end(), size_t{0});
  Rng batch_rng(o.seed ^ 0xba7c4e5ULL);
  seeded_shuffle(frame_order, batch_rng);
  const auto B = static_cast<size_t>(o.decoder.batch);
  const size_t knn_batches = (train.size() + B - 1) / B;
  const PatchBatchSource patches = [&](size_t b, PatchBatch& pb) {
    pb.x.clear();
    pb.labels.clear();
    for (size_t k = b * B; k < std::min(train.size(), (b + 1) * B); ++k) {
      const size_t f = frame_order[k];
      const TrainFrame tf = load_cached(train, train_cache, f);
      const float* feat = tf.features.data_as<float>();
      const std::vector<uint8_t>& pl = train_labels[f];
      for (size_t p = 0; p < pl.size(); ++p) {
        if (pl[p] == kIgnoreLabel) continue;
        const float* e = feat + static_cast<int64_t>(p) * L * D + (L - 1) * D;
        pb.x.insert(pb.x.end(), e, e + D);
        pb.labels.push_back(pl[p]);
      }
    }
  };
  PrototypeFitOptions popt = o.prototypes;
  popt.seed = o.seed;
  const PrototypeFit protos = fit_prototypes(knn_batches, patches, C, D, names, popt, stage("prototypes"));
  for (const std::string& f : protos.fallbacks)
    log(fmt::format("prototypes: class '{}' had no valid centre; kept its most used one", f));
  timings["prototypes"] = seconds_since(t);

  // Neyman–Pearson model on the training patches' (logit_c, sim_c).
  t = Clock::now();
  FittedHead head(dec.layers, protos.prototypes, L, D, 0.5, backend);
  std::vector<float> all_logits, all_sims, logits, sims;
  std::vector<uint8_t> all_labels;
  for (size_t f = 0; f < train.size(); ++f) {
    const TrainFrame tf = train_source(f);
    const int64_t P = tf.features.dim(0) * tf.features.dim(1);
    head.run(tf.features.data_as<float>(), P, logits, sims);
    all_logits.insert(all_logits.end(), logits.begin(), logits.end());
    all_sims.insert(all_sims.end(), sims.begin(), sims.end());
    all_labels.insert(all_labels.end(), train_labels[f].begin(), train_labels[f].end());
    if (o.progress) o.progress("neyman-pearson", static_cast<int64_t>(f + 1), static_cast<int64_t>(train.size()), "");
  }
  NpParams np = fit_np_model(all_logits.data(), all_sims.data(), all_labels.data(),
                            static_cast<int64_t>(all_labels.size()), C, o.seed, o.np_grid, std::nullopt,
                            o.table_max_error);
  all_logits = {};
  all_sims = {};
  const NpScorer scorer(np);
  timings["neyman_pearson"] = seconds_since(t);

  // Evaluation (validation split, else the training split) and the overlay threshold.
  t = Clock::now();
  const TrainingDataset& eval_ds = val ? *val : train;
  const FeatureCache& eval_cache = val ? *val_cache : train_cache;
  std::vector<std::vector<uint8_t>> eval_labels = train_labels;
  if (val) {
    eval_labels = patch_labels_of(*val, *val_cache, arch.patch, static_cast<int>(all_names.size()));
    remap(eval_labels, cmap);
  }
  const TrainFrameSource eval_source = [&](size_t i) {
    return remapped(load_cached(eval_ds, eval_cache, i), cmap);
  };
  const FitEvaluation ev =
      evaluate_fit(eval_ds.size(), eval_source, eval_labels, head, scorer, eval_classes, stage("evaluation"));
  double threshold = 0.5;
  std::string threshold_source = "default 0.5 (no validation split)";
  if (val && ev.anomaly.count() > 0) {
    threshold = ev.anomaly.quantile(o.threshold_quantile);
    threshold_source = fmt::format("q{:g} of the anomaly score over {} validation pixels of the eval classes",
                                   o.threshold_quantile * 100, ev.anomaly.count());
  } else if (val) {
    threshold_source = "default 0.5 (no validation pixel of an eval class)";
  }
  std::string eval_names;
  for (int c : eval_classes) eval_names += (eval_names.empty() ? "" : ", ") + names[static_cast<size_t>(c)];
  if (val && ev.anomaly.count() == 0)
    warn(fmt::format("no validation pixel is labelled with an eval class ({}): the threshold is a default 0.5; "
                     "check --eval-classes",
                     eval_names));
  if (val && ev.anomaly.count() > 0 && ev.pixels > 0 &&
      static_cast<double>(ev.anomaly.count()) < 0.01 * static_cast<double>(ev.pixels))
    warn(fmt::format("the eval classes ({}) cover only {} of the {} validation pixels ({:.2f} %): is the anomaly "
                     "score over the right classes (--eval-classes)?",
                     eval_names, ev.anomaly.count(), ev.pixels,
                     100.0 * static_cast<double>(ev.anomaly.count()) / static_cast<double>(ev.pixels)));
  if (val && ev.anomaly.count() > 0 && threshold >= 0.999)
    warn(fmt::format("threshold {:.4f}: the anomaly score is near 1 even on the validation pixels of the eval "
                     "classes ({}), so overlays will flag almost nothing; the model does not recognise those classes "
                     "(too little training, or the wrong --eval-classes)",
                     threshold, eval_names));
  timings["evaluation"] = seconds_since(t);

  // The model.
  t = Clock::now();
  PixoodFile m;
  m.backbone.arch = arch.name;
  m.backbone.heads = arch.heads;
  m.backbone.taps = taps;
  if (o.embed_backbone) {
    m.backbone.embedded = checkpoint_tensors(o.backbone);
  } else {
    m.backbone.path = backbone_reference(o.backbone, o.out);
  }
  m.label = o.label;
  m.rounding = o.rounding;
  m.classes = names;
  m.eval_classes = eval_classes;
  m.decoder = dec.layers;
  m.prototypes = protos.prototypes;
  m.sim_slope = 0.5;
  m.table_max_error = o.table_max_error;
  m.np = std::move(np);
  m.threshold = static_cast<float>(threshold);
  const nlohmann::json settings = {
      {"label", o.label},
      {"rounding", std::string(name(o.rounding))},
      {"taps", taps},
      {"epochs", o.decoder.epochs},
      {"batch", o.decoder.batch},
      {"lr", o.decoder.lr},
      {"weight_decay", o.decoder.weight_decay},
      {"knn_type", std::string(knn_type_name(o.prototypes.type))},
      {"prototypes", o.prototypes.prototypes},
      {"knn_epochs", o.prototypes.epochs},
      {"knn_lr", o.prototypes.lr},
      {"init_tau", o.prototypes.init_tau},
      {"reset_thr", o.prototypes.reset_thr},
      {"np_grid", o.np_grid},
      {"drop_empty_classes", o.drop_empty_classes},
      {"table_max_error", o.table_max_error},
      {"seed", o.seed},
      {"threads", max_thread_count()},
      {"backend", name(o.backend)}};
  m.provenance = {{"created_by", "pixood fit"},
                  {"pixood_version", version()},
                  {"dataset", o.dataset},
                  {"train_frames", train.size()},
                  {"val_frames", val ? val->size() : 0},
                  {"backbone_fingerprint", fmt::format("{:016x}", spec.backbone_fingerprint)},
                  {"settings", settings}};
  write_model(o.out, m);
  timings["write"] = seconds_since(t);
  timings["total"] = seconds_since(t_start);

  // The report.
  const std::vector<int64_t> eval_counts = class_counts(eval_labels, C);
  nlohmann::json classes = nlohmann::json::array();
  for (int c = 0; c < C; ++c) {
    const auto k = static_cast<size_t>(c);
    classes.push_back({{"id", c},
                       {"name", names[k]},
                       {"train_patches", train_counts[k]},
                       {"eval_patches", eval_counts[k]},
                       {"init_patches", protos.init_patches[k]},
                       {"valid_prototypes_after_training", protos.valid_after_training[k]},
                       {"valid_prototypes", protos.valid[k]},
                       {"iou", std::isfinite(ev.iou[k]) ? nlohmann::json(ev.iou[k]) : nlohmann::json()},
                       {"np_accuracy",
                        std::isfinite(ev.np_accuracy[k]) ? nlohmann::json(ev.np_accuracy[k]) : nlohmann::json()}});
  }
  const auto finite = [](double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(); };
  nlohmann::json& r = summary.report;
  r = {{"model", o.out},
       {"pixood_version", version()},
       {"backbone", {{"path", o.backbone}, {"arch", arch.name}, {"embed_dim", D}, {"depth", arch.depth},
                     {"patch", arch.patch}, {"embedded", o.embed_backbone}}},
       {"dataset", o.dataset},
       {"settings", settings},
       {"frames", {{"train", train.size()}, {"val", val ? val->size() : 0}}},
       {"evaluation_split", val ? "val" : "train"},
       {"classes", classes},
       {"eval_classes", eval_classes},
       {"eval_class_names", [&] {
          std::vector<std::string> v;
          for (int c : eval_classes) v.push_back(names[static_cast<size_t>(c)]);
          return v;
        }()},
       {"dropped_classes", dropped},
       {"decoder", {{"epoch_loss", numbers(dec.epoch_loss)}, {"steps", dec.steps}, {"miou", finite(ev.miou)},
                    {"pixels", ev.pixels},
                    {"miou_definition", "pixel level at the network input size: IoU_c = TP/(TP+FP+FN) of the "
                                        "arg-max of the bilinearly upsampled logits against the nearest-resized "
                                        "labels (255 ignored), mean over classes labelled or predicted"}}},
       {"prototypes", {{"type", std::string(knn_type_name(o.prototypes.type))}, {"epoch_loss", numbers(protos.epoch_loss)},
                       {"batches", knn_batches}, {"resets", protos.resets}, {"fallbacks", protos.fallbacks}}},
       {"neyman_pearson",
        {{"mean_accuracy", finite(ev.np_mean_accuracy)},
         {"accuracy_definition", "for the patches whose majority label (>= 90% of the patch) is c, the fraction "
                                 "whose arg-max over c' of F_c'(r_c'(logit_c', sim_c')) (baseline scoring) is c; "
                                 "the mean is over the classes with patches"},
         {"training_patches", all_labels.size()},
         {"ood_cov", {{m.np.ood.cov[0][0], m.np.ood.cov[0][1]}, {m.np.ood.cov[1][0], m.np.ood.cov[1][1]}}},
         {"table_points", [&] {
            nlohmann::json a = nlohmann::json::array();
            for (const CalibrationTable& tb : m.np.tables) a.push_back(tb.x.size());
            return a;
          }()}}},
       {"threshold", {{"value", threshold}, {"source", threshold_source}}},
       {"warnings", warnings},
       {"cache", {{"folder", fs::path(train_cache.folder()).parent_path().string()},
                  {"train", {{"reused", train_x.reused}, {"computed", train_x.computed}}},
                  {"val", {{"reused", val_x.reused}, {"computed", val_x.computed}}}}},
       {"timings_s", timings}};
  write_text(summary.report_json, r.dump(2) + "\n");
  write_text(summary.report_md, report_markdown(r));
  return summary;
}

}  // namespace pixood
