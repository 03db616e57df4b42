// The Detector chains the stages: preprocess → backbone → decoder → prototypes → scoring → upsample.
#include "pixood/detector.h"

#include <fmt/ranges.h>

#include <map>
#include <mutex>

#include "backend/backend.h"
#include "core/check.h"
#include "core/stopwatch.h"
#include "core/threads.h"
#include "model/backbone_loader.h"
#include "model/pixood_model.h"
#include "stages/backbone.h"
#include "stages/decoder.h"
#include "stages/preprocess.h"
#include "stages/prototypes.h"
#include "stages/resample.h"
#include "stages/scoring.h"
#include "stages/upsample.h"

namespace pixood {

std::vector<int> parse_class_selection(const std::string& text, const std::vector<std::string>& names,
                                       const std::vector<int>& defaults) {
  const int C = static_cast<int>(names.size());
  std::vector<int> all(static_cast<size_t>(C));
  for (int c = 0; c < C; ++c) all[static_cast<size_t>(c)] = c;
  if (text.empty()) return defaults.empty() ? all : defaults;
  if (text == "all") return all;
  if (text == "road") {
    PIXOOD_CHECK(C >= 2, "--classes road needs train ids 0 and 1, but the model has {} class(es)", C);
    return {0, 1};
  }
  std::vector<int> out;
  size_t pos = 0;
  while (pos <= text.size()) {
    const size_t comma = text.find(',', pos);
    const std::string item = text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    int id = -1;
    for (int c = 0; c < C; ++c)
      if (names[static_cast<size_t>(c)] == item) id = c;
    if (id < 0) {
      size_t used = 0;
      try {
        id = std::stoi(item, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      // Names the item, the model's classes, and that the "road" / "all" aliases only work alone.
      PIXOOD_CHECK(!item.empty() && used == item.size(),
                   "--classes '{}': '{}' is neither a class name of this model nor an index (classes: {}; 'road' and "
                   "'all' are aliases only on their own)",
                   text, item, fmt::join(names, ", "));
      PIXOOD_CHECK(id >= 0 && id < C, "--classes '{}': class {} is out of range 0..{}", text, id, C - 1);
    }
    out.push_back(id);
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return out;
}

struct Detector::Impl {
  std::mutex mutex;
  PixoodModel model;
  ModelInfo info;
  std::vector<int> classes;
  ScoringVariant variant = ScoringVariant::Lut;
  bool want_scores = false, want_map = false;
  int label = 0;
  std::unique_ptr<Backend> backend;
  std::unique_ptr<BackboneStage> backbone;
  std::unique_ptr<DecoderStage> decoder;
  std::unique_ptr<PrototypeStage> prototypes;
  std::unique_ptr<NpScorer> scorer;

  // Everything sized by the input image: built on its first frame, reused after.
  struct SizeCache {
    std::unique_ptr<Preprocessor> preprocess;
    PatchGrid grid;
    std::vector<float> input, features, logits, scores;
    std::unique_ptr<UpsampleStage> upsample;  // from the head's grid to the image
  };
  std::map<std::pair<int, int>, std::unique_ptr<SizeCache>> caches;

  SizeCache& cache_for(const Image& img);
  void run(const Image& img, Detection& out);
};

Detector::Impl::SizeCache& Detector::Impl::cache_for(const Image& img) {
  const auto key = std::make_pair(img.height, img.width);
  auto it = caches.find(key);
  if (it != caches.end()) return *it->second;
  auto c = std::make_unique<SizeCache>();
  const ArchConfig& a = backbone->arch();
  const InputSize size = target_size(img.height, img.width, label, a.patch, model.rounding);
  c->preprocess = std::make_unique<Preprocessor>(img.height, img.width, size, model.mean, model.std);
  c->grid = backbone->grid_for(size.height, size.width);
  const int64_t P = c->grid.patches(), L = static_cast<int64_t>(model.backbone.taps.size());
  const int64_t C = static_cast<int64_t>(model.classes.size());
  c->input.resize(static_cast<size_t>(3) * size.height * size.width);
  c->features.resize(static_cast<size_t>(P * L * a.embed_dim));
  c->logits.resize(static_cast<size_t>(P * C));
  const int f = model.eval_scale_factor;
  const int head_h = f > 1 ? scaled_size(c->grid.height, f) : c->grid.height;
  const int head_w = f > 1 ? scaled_size(c->grid.width, f) : c->grid.width;
  c->scores.resize(static_cast<size_t>(head_h) * head_w * C);
  c->upsample = std::make_unique<UpsampleStage>(head_h, head_w, img.height, img.width);
  return *caches.emplace(key, std::move(c)).first->second;
}

void Detector::Impl::run(const Image& img, Detection& out) {
  PIXOOD_CHECK(img.width > 0 && img.height > 0 &&
                   img.planes.size() == 3 * static_cast<size_t>(img.width) * static_cast<size_t>(img.height),
               "detector: image {}x{} holds {} values, expected 3 planes", img.width, img.height, img.planes.size());
  std::lock_guard<std::mutex> lock(mutex);
  auto t = Clock::now();
  const auto t_start = t;
  SizeCache& c = cache_for(img);
  const int64_t D = backbone->arch().embed_dim, L = static_cast<int64_t>(model.backbone.taps.size());
  const int C = static_cast<int>(model.classes.size());
  const int64_t P = c.grid.patches();
  StageTimes& times = out.times;

  c.preprocess->run(img, c.input);  // [3, H, W] resized and normalised
  times.preprocess_ms = ms_since(t);
  backbone->forward(c.input.data(), c.preprocess->size().height, c.preprocess->size().width, model.backbone.taps,
                    c.features.data(), TapLayout::Interleaved);  // [P, L·D]
  times.backbone_ms = ms_since(t);
  decoder->forward(c.features.data(), P, c.logits.data());  // [P, C]
  times.decoder_ms = ms_since(t);
  const PrototypeStage::Output head =
      prototypes->forward(c.features.data() + (L - 1) * D, L * D, c.logits.data(), c.grid.height, c.grid.width);
  times.prototypes_ms = ms_since(t);
  scorer->score(variant, head.logits, head.sims, static_cast<int64_t>(head.grid_h) * head.grid_w, c.scores.data());
  times.scoring_ms = ms_since(t);

  out.width = img.width;
  out.height = img.height;
  out.grid_h = head.grid_h;
  out.grid_w = head.grid_w;
  out.classes = classes;
  const size_t pixels = static_cast<size_t>(img.width) * static_cast<size_t>(img.height);
  out.anomaly.resize(pixels);
  out.class_scores.resize(want_scores ? pixels * classes.size() : 0);
  c.upsample->anomaly(c.scores.data(), C, classes, out.anomaly.data(), out.class_scores);
  out.class_map.resize(want_map ? pixels : 0);
  if (want_map) c.upsample->class_map(head.logits, C, out.class_map.data());
  times.upsample_ms = ms_since(t);
  times.total_ms = ms_between(t_start, Clock::now());
}

Detector::Detector(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Detector::Detector(Detector&&) noexcept = default;
Detector& Detector::operator=(Detector&&) noexcept = default;
Detector::~Detector() = default;

Detector Detector::open(const std::string& model_path, const DetectorOptions& opt) {
  PIXOOD_CHECK(opt.threads >= 0, "threads must be >= 0, got {}", opt.threads);
  PIXOOD_CHECK(opt.label >= 0, "--size must be positive, got {}", opt.label);
  set_thread_count(opt.threads);
  auto impl = std::make_unique<Impl>();
  Impl& d = *impl;
  d.model = read_model(model_path);
  const PixoodModel& m = d.model;
  d.variant = parse_scoring_variant(opt.scoring);
  const Precision precision = precision_from_name(opt.precision);
  d.classes = parse_class_selection(opt.classes, m.classes, m.eval_classes);
  d.want_scores = opt.class_scores;
  d.want_map = opt.class_map;
  d.label = opt.label > 0 ? opt.label : m.label;
  d.backend = create_backend(opt.backend);

  BackboneLoadOptions bo;
  bo.heads = m.backbone.heads;
  bo.pos_interp = m.backbone.pos_interp;
  LoadedBackbone loaded;
  if (m.backbone.path.empty()) {
    bo.sibling_config = false;
    loaded = load_backbone_tensors(m.backbone.embedded, model_path + " (embedded backbone)", "embedded", bo);
  } else {
    loaded = load_backbone(resolve_backbone_path(model_path, m), bo);
  }
  const ArchConfig& a = loaded.weights.arch;
  for (int tap : m.backbone.taps) {
    PIXOOD_CHECK(tap >= 0 && tap < a.depth, "{}: backbone tap {} is out of range for a {}-block backbone", model_path,
                 tap, a.depth);
  }
  const int64_t L = static_cast<int64_t>(m.backbone.taps.size());
  PIXOOD_CHECK(m.decoder.front().weight.dim(1) == L * a.embed_dim,
               "{}: the decoder expects {} input channels but {} taps of a width-{} backbone give {}", model_path,
               m.decoder.front().weight.dim(1), L, a.embed_dim, L * a.embed_dim);
  for (size_t c = 0; c < m.prototypes.size(); ++c) {
    PIXOOD_CHECK(m.prototypes[c].dim(1) == a.embed_dim, "{}: prototypes.{} have width {}, the backbone {}", model_path,
                 c, m.prototypes[c].dim(1), a.embed_dim);
  }
  d.backbone = std::make_unique<BackboneStage>(loaded.weights, *d.backend, precision);
  d.decoder = std::make_unique<DecoderStage>(m.decoder, L * a.embed_dim, *d.backend, precision);
  d.prototypes = std::make_unique<PrototypeStage>(m.prototypes, m.sim_slope, m.eval_scale_factor, *d.backend, precision);
  d.scorer = std::make_unique<NpScorer>(m.np);

  ModelInfo& i = d.info;
  i.classes = m.classes;
  i.eval_classes = m.eval_classes;
  i.taps = m.backbone.taps;
  i.label = d.label;
  i.rounding = m.rounding == Rounding::Paper ? "paper" : "original";
  i.threshold = m.threshold;
  i.eval_scale_factor = m.eval_scale_factor;
  i.backbone = backbone_info(loaded);
  return Detector(std::move(impl));
}

const ModelInfo& Detector::info() const { return impl_->info; }
const std::vector<int>& Detector::classes() const { return impl_->classes; }
void Detector::run(const Image& image, Detection& out) { impl_->run(image, out); }
Detection Detector::run(const Image& image) {
  Detection d;
  impl_->run(image, d);
  return d;
}

}  // namespace pixood
