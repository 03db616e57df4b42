// The original pipeline's structure (serial float64 scoring, single-threaded upsample) for speed-up figures.
#include "bench/baseline.h"

#include <algorithm>
#include <cmath>

#include "backend/backend.h"
#include "backend/resample.h"
#include "backend/scoring.h"
#include "backend/upsample_tables.h"
#include "core/check.h"
#include "core/stopwatch.h"
#include "core/threads.h"
#include "model/pixood_file.h"
#include "stages/backbone.h"
#include "stages/decoder.h"
#include "stages/preprocess.h"

namespace pixood::bench {

namespace {

// [P, C] rows (row stride `stride`) → [C, P] planes and back, for the planar resampler.
std::vector<float> to_planes(const float* x, int64_t P, int64_t C, int64_t stride) {
  std::vector<float> planes(static_cast<size_t>(P * C));
  for (int64_t p = 0; p < P; ++p)
    for (int64_t c = 0; c < C; ++c) planes[static_cast<size_t>(c * P + p)] = x[p * stride + c];
  return planes;
}
std::vector<float> from_planes(const std::vector<float>& planes, int64_t P, int64_t C) {
  std::vector<float> x(static_cast<size_t>(P * C));
  for (int64_t p = 0; p < P; ++p)
    for (int64_t c = 0; c < C; ++c) x[static_cast<size_t>(p * C + c)] = planes[static_cast<size_t>(c * P + p)];
  return x;
}

}  // namespace

struct BaselinePipeline::Impl {
  PixoodFile model;
  std::vector<int> classes;
  int label = 0, threads = 0;
  std::shared_ptr<Backend> backend;
  std::unique_ptr<ExecContext> ctx;
  std::unique_ptr<BackboneStage> backbone;
  PreparedDecoder decoder;
  std::map<int64_t, DecoderPlan> decoder_plans;  // per patch count
  std::unique_ptr<PreparedPrototypes> prototypes;
};

BaselinePipeline::BaselinePipeline(const std::string& model_path, const DetectorOptions& opt)
    : impl_(std::make_unique<Impl>()) {
  Impl& d = *impl_;
  d.threads = opt.threads;
  d.model = read_model(model_path);
  d.classes = opt.classes.resolve(d.model.classes, d.model.eval_classes);
  d.label = opt.label > 0 ? opt.label : d.model.label;
  d.backend = get_backend(opt.backend);
  PIXOOD_CHECK(d.backend->host_memory(), "the baseline pipeline runs on a host backend (ref or cpu), not {}",
               d.backend->name());
  d.ctx = d.backend->create_context();
  const LoadedBackbone loaded = load_model_backbone(model_path, d.model);
  const int64_t L = static_cast<int64_t>(d.model.backbone.taps.size());
  d.backbone = std::make_unique<BackboneStage>(loaded.weights, d.backend, opt.precision);
  d.decoder = prepare_decoder(*d.backend, d.model.decoder, L * loaded.weights.arch.embed_dim, opt.precision);
  d.prototypes = d.backend->prepare_prototypes(d.model.prototypes, opt.precision);  // as the Detector
}

BaselinePipeline::~BaselinePipeline() = default;

const std::vector<int>& BaselinePipeline::classes() const { return impl_->classes; }

void BaselinePipeline::run(const Image& img, StageOutputs& out) {
  StageTimes times;
  run_impl(img, out.anomaly, times, &out);
}

void BaselinePipeline::run(const Image& img, std::vector<float>& anomaly, StageTimes& times) {
  run_impl(img, anomaly, times, nullptr);
}

void BaselinePipeline::run_impl(const Image& img, std::vector<float>& anomaly, StageTimes& times, StageOutputs* keep) {
  Impl& d = *impl_;
  const ThreadScope threads(d.threads);
  const PixoodFile& m = d.model;
  const ArchConfig& a = d.backbone->arch();
  auto t = Clock::now();
  const auto t0 = t;
  const InputSize size = target_size(img.height, img.width, d.label, a.patch, m.rounding);
  const Tensor x = preprocess(img, size, m.mean, m.std);  // [3, H, W] f32
  times.preprocess_ms = ms_since(t);

  const PatchGrid grid = d.backbone->grid_for(size.height, size.width);
  const int64_t P = grid.patches(), D = a.embed_dim, L = static_cast<int64_t>(m.backbone.taps.size());
  const int64_t C = static_cast<int64_t>(m.classes.size());
  std::vector<float> features(static_cast<size_t>(P * L * D));  // [P, L·D]
  d.backbone->forward(x.data_as<float>(), size.height, size.width, m.backbone.taps, features.data(),
                      TapLayout::Interleaved);
  times.backbone_ms = ms_since(t);

  std::vector<float> logits(static_cast<size_t>(P * C));  // [P, C]
  auto plan = d.decoder_plans.find(P);
  if (plan == d.decoder_plans.end()) plan = d.decoder_plans.emplace(P, plan_decoder(*d.backend, d.decoder, P)).first;
  decoder_forward(*d.backend, *d.ctx, d.decoder, plan->second, features.data(), logits.data());
  times.decoder_ms = ms_since(t);

  int head_h = grid.height, head_w = grid.width;
  std::vector<float> e;  // [Ph, D] the last tap
  if (m.eval_scale_factor > 1) {
    const int f = m.eval_scale_factor;
    const ResampleScales s{static_cast<double>(f), static_cast<double>(f)};
    head_h = scaled_size(grid.height, f);
    head_w = scaled_size(grid.width, f);
    const int64_t Ph = static_cast<int64_t>(head_h) * head_w;
    e = from_planes(resize_bilinear(to_planes(features.data() + (L - 1) * D, P, D, L * D),
                                    {static_cast<int>(D), grid.height, grid.width}, head_h, head_w, s), Ph, D);
    logits = from_planes(resize_bilinear(to_planes(logits.data(), P, C, C), {static_cast<int>(C), grid.height, grid.width},
                                         head_h, head_w, s), Ph, C);
  } else {
    e.resize(static_cast<size_t>(P * D));
    for (int64_t p = 0; p < P; ++p)
      std::copy_n(features.data() + p * L * D + (L - 1) * D, D, e.data() + p * D);
  }
  const int64_t Ph = static_cast<int64_t>(head_h) * head_w;
  std::vector<float> sims(static_cast<size_t>(Ph * C));  // [Ph, C]
  d.backend->min_sq_distance(*d.ctx, *d.prototypes, {.e = e.data(), .rows = Ph, .e_stride = D, .out = sims.data()});
  const float slope = static_cast<float>(m.sim_slope);  // in float, as the Detector
  for (float& v : sims) v = 1.0f / (1.0f + slope * std::sqrt(v));
  times.prototypes_ms = ms_since(t);

  std::vector<float> scores(static_cast<size_t>(Ph * C));  // [Ph, C]
  score_reference(m.np, Scoring::Baseline, logits.data(), sims.data(), Ph, scores.data());
  times.scoring_ms = ms_since(t);

  {
    const ThreadScope one(1);
    const UpsampleTables up = make_upsample_tables(head_h, head_w, img.height, img.width);
    anomaly.resize(static_cast<size_t>(img.width) * static_cast<size_t>(img.height));
    std::vector<float> horizontal(d.classes.size() * static_cast<size_t>(head_h) * static_cast<size_t>(img.width));
    d.backend->upsample_anomaly(*d.ctx, up, {.scores = scores.data(), .num_classes = static_cast<int>(C),
                                             .classes = d.classes, .anomaly = anomaly.data(),
                                             .scratch = horizontal.data()});
  }
  times.upsample_ms = ms_since(t);
  if (keep) {
    keep->classes = static_cast<int>(C);
    keep->features = std::move(features);
    keep->logits = std::move(logits);
    keep->sims = std::move(sims);
    keep->scores = std::move(scores);
  }
  times.total_ms = ms_between(t0, Clock::now());
}

}  // namespace pixood::bench
