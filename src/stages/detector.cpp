// The Detector chains the stages: preprocess → backbone → decoder → prototypes → scoring → upsample.
#include "pixood/detector.h"

#include <omp.h>

#include <chrono>
#include <cmath>
#include <map>
#include <mutex>

#include "backend/backend.h"
#include "core/check.h"
#include "model/backbone_loader.h"
#include "model/pixood_model.h"
#include "stages/backbone.h"
#include "stages/decoder.h"
#include "stages/preprocess.h"
#include "stages/resample.h"
#include "stages/scoring.h"
#include "stages/upsample.h"

namespace pixood {

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point& t) {
  const auto now = Clock::now();
  const double ms = std::chrono::duration<double, std::milli>(now - t).count();
  t = now;
  return ms;
}

// [P, C] (patch-major) ↔ [C, h, w] planes, for the planar resampler.
void to_planes(const float* x, int64_t P, int64_t C, int64_t stride, float* planes) {
  for (int64_t p = 0; p < P; ++p)
    for (int64_t c = 0; c < C; ++c) planes[c * P + p] = x[p * stride + c];
}
void from_planes(const float* planes, int64_t P, int64_t C, float* x) {
  for (int64_t p = 0; p < P; ++p)
    for (int64_t c = 0; c < C; ++c) x[p * C + c] = planes[c * P + p];
}

}  // namespace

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
      PIXOOD_CHECK(!item.empty() && used == item.size(), "--classes: '{}' is neither a class name nor an index", item);
      PIXOOD_CHECK(id >= 0 && id < C, "--classes: class {} is out of range 0..{}", id, C - 1);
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
  std::unique_ptr<PreparedPrototypes> prototypes;
  std::unique_ptr<NpScorer> scorer;

  // Everything sized by the input image: built on its first frame, reused after.
  struct SizeCache {
    InputSize size;
    std::unique_ptr<Resampler> resize;  // null when the image already has the network size
    PatchGrid grid;
    int head_h = 0, head_w = 0;         // grid the head runs on (× eval_scale_factor)
    std::vector<float> input, features, logits, head_logits, last_tap, d2, sims, scores, planes_in, planes_out;
    std::unique_ptr<Resampler> feature_up, logit_up;
    std::unique_ptr<UpsampleStage> upsample;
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
  c->size = target_size(img.height, img.width, label, a.patch, model.rounding);
  if (c->size.height != img.height || c->size.width != img.width) {
    c->resize = std::make_unique<Resampler>(ResampleMode::BilinearAA, PlanarDims{3, img.height, img.width},
                                            c->size.height, c->size.width);
  }
  c->grid = backbone->grid_for(c->size.height, c->size.width);
  const int64_t P = c->grid.patches(), D = a.embed_dim, L = static_cast<int64_t>(model.backbone.taps.size());
  const int64_t C = static_cast<int64_t>(model.classes.size());
  const int f = model.eval_scale_factor;
  c->input.resize(static_cast<size_t>(3) * c->size.height * c->size.width);
  c->features.resize(static_cast<size_t>(P * L * D));
  c->logits.resize(static_cast<size_t>(P * C));
  if (f > 1) {
    const ResampleScales s{static_cast<double>(f), static_cast<double>(f)};
    c->feature_up = std::make_unique<Resampler>(ResampleMode::Bilinear, PlanarDims{static_cast<int>(D), c->grid.height, c->grid.width},
                                                scaled_size(c->grid.height, f), scaled_size(c->grid.width, f), s);
    c->logit_up = std::make_unique<Resampler>(ResampleMode::Bilinear, PlanarDims{static_cast<int>(C), c->grid.height, c->grid.width},
                                              scaled_size(c->grid.height, f), scaled_size(c->grid.width, f), s);
    c->head_h = c->feature_up->output().height;
    c->head_w = c->feature_up->output().width;
  } else {
    c->head_h = c->grid.height;
    c->head_w = c->grid.width;
  }
  const int64_t Ph = static_cast<int64_t>(c->head_h) * c->head_w;
  if (f > 1) {
    c->head_logits.resize(static_cast<size_t>(Ph * C));
    c->last_tap.resize(static_cast<size_t>(Ph * D));
    c->planes_in.resize(static_cast<size_t>(P * std::max(D, C)));
    c->planes_out.resize(static_cast<size_t>(Ph * std::max(D, C)));
  }
  c->d2.resize(static_cast<size_t>(Ph * C));
  c->sims.resize(static_cast<size_t>(Ph * C));
  c->scores.resize(static_cast<size_t>(Ph * C));
  c->upsample = std::make_unique<UpsampleStage>(c->head_h, c->head_w, img.height, img.width);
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
  const ArchConfig& a = backbone->arch();
  const int64_t D = a.embed_dim, L = static_cast<int64_t>(model.backbone.taps.size());
  const int64_t C = static_cast<int64_t>(model.classes.size()), P = c.grid.patches();
  StageTimes& times = out.times;

  // preprocess: [3, H, W] resized (antialiased bilinear) and normalised
  if (c.resize) {
    c.resize->run(img.planes, c.input);
  } else {
    std::copy(img.planes.begin(), img.planes.end(), c.input.begin());
  }
  const size_t plane = c.input.size() / 3;
  for (size_t ch = 0; ch < 3; ++ch) {
    float* p = c.input.data() + ch * plane;
    const float m = model.mean[ch], s = model.std[ch];
    for (size_t i = 0; i < plane; ++i) p[i] = (p[i] - m) / s;
  }
  times.preprocess_ms = ms_since(t);

  backbone->forward(c.input.data(), c.size.height, c.size.width, model.backbone.taps, c.features.data(),
                    TapLayout::Interleaved);  // [P, L·D]
  times.backbone_ms = ms_since(t);

  decoder->forward(c.features.data(), P, c.logits.data());  // [P, C]
  times.decoder_ms = ms_since(t);

  // prototypes: the last tap's features, optionally upsampled by eval_scale_factor with the logits
  const float* e = c.features.data() + (L - 1) * D;
  int64_t e_stride = L * D;
  const float* head_logits = c.logits.data();
  const int64_t Ph = static_cast<int64_t>(c.head_h) * c.head_w;
  if (model.eval_scale_factor > 1) {
    to_planes(e, P, D, e_stride, c.planes_in.data());
    c.feature_up->run({c.planes_in.data(), static_cast<size_t>(P * D)}, {c.planes_out.data(), static_cast<size_t>(Ph * D)});
    from_planes(c.planes_out.data(), Ph, D, c.last_tap.data());
    to_planes(c.logits.data(), P, C, C, c.planes_in.data());
    c.logit_up->run({c.planes_in.data(), static_cast<size_t>(P * C)}, {c.planes_out.data(), static_cast<size_t>(Ph * C)});
    from_planes(c.planes_out.data(), Ph, C, c.head_logits.data());
    e = c.last_tap.data();
    e_stride = D;
    head_logits = c.head_logits.data();
  }
  backend->min_sq_distance(*prototypes, e, Ph, e_stride, c.d2.data());
  const float slope = static_cast<float>(model.sim_slope);
  for (size_t i = 0; i < c.d2.size(); ++i) c.sims[i] = 1.0f / (1.0f + slope * std::sqrt(c.d2[i]));
  times.prototypes_ms = ms_since(t);

  scorer->score(variant, head_logits, c.sims.data(), Ph, c.scores.data());
  times.scoring_ms = ms_since(t);

  out.width = img.width;
  out.height = img.height;
  out.grid_h = c.head_h;
  out.grid_w = c.head_w;
  out.classes = classes;
  const size_t pixels = static_cast<size_t>(img.width) * static_cast<size_t>(img.height);
  out.anomaly.resize(pixels);
  out.class_scores.resize(want_scores ? pixels * classes.size() : 0);
  c.upsample->anomaly(c.scores.data(), static_cast<int>(C), classes, out.anomaly.data(), out.class_scores);
  out.class_map.resize(want_map ? pixels : 0);
  if (want_map) c.upsample->class_map(head_logits, static_cast<int>(C), out.class_map.data());
  times.upsample_ms = ms_since(t);
  times.total_ms = std::chrono::duration<double, std::milli>(Clock::now() - t_start).count();
}

Detector::Detector(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Detector::Detector(Detector&&) noexcept = default;
Detector& Detector::operator=(Detector&&) noexcept = default;
Detector::~Detector() = default;

Detector Detector::open(const std::string& model_path, const DetectorOptions& opt) {
  PIXOOD_CHECK(opt.threads >= 0, "threads must be >= 0, got {}", opt.threads);
  PIXOOD_CHECK(opt.label >= 0, "--size must be positive, got {}", opt.label);
  if (opt.threads > 0) omp_set_num_threads(opt.threads);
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
  d.prototypes = d.backend->prepare_prototypes(m.prototypes, precision);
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
