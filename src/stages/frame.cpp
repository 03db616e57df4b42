// The frame's plan and its run.
#include "stages/frame.h"

#include <algorithm>
#include <atomic>
#include <cmath>

#include "core/check.h"
#include "core/thread_pool.h"
#include "model/pixood_model.h"
#include "stages/resample.h"

namespace pixood {

void check_head_fits_backbone(const PixoodModel& m, const ArchConfig& a, const std::string& what) {
  for (int tap : m.backbone.taps) {
    PIXOOD_CHECK(tap >= 0 && tap < a.depth, "{}: backbone tap {} is out of range for a {}-block backbone", what, tap,
                 a.depth);
  }
  const int64_t L = static_cast<int64_t>(m.backbone.taps.size());
  PIXOOD_CHECK(m.decoder.front().weight.dim(1) == L * a.embed_dim,
               "{}: the decoder expects {} input channels but {} taps of a width-{} backbone give {}", what,
               m.decoder.front().weight.dim(1), L, a.embed_dim, L * a.embed_dim);
  for (size_t c = 0; c < m.prototypes.size(); ++c) {
    PIXOOD_CHECK(m.prototypes[c].dim(1) == a.embed_dim, "{}: prototypes.{} have width {}, the backbone {}", what, c,
                 m.prototypes[c].dim(1), a.embed_dim);
  }
}

std::unique_ptr<PreparedModel> prepare_model(std::shared_ptr<Backend> backend, const BackboneWeights& backbone,
                                             const PixoodModel& m, Precision precision, const std::string& what) {
  if (!backend->supports(precision)) {
    std::string has;
    for (Precision p : all_precisions())
      if (backend->supports(p)) has += (has.empty() ? "" : ", ") + std::string(name(p));
    fail("the {} backend does not compute in {} (it has: {})", backend->name(), name(precision), has);
  }
  check_head_fits_backbone(m, backbone.arch, what);
  const ArchConfig& a = backbone.arch;
  const int64_t L = static_cast<int64_t>(m.backbone.taps.size());
  auto p = std::make_unique<PreparedModel>();
  p->backend = std::move(backend);
  p->precision = precision;
  Backend& b = *p->backend;
  p->backbone = prepare_backbone(b, backbone, precision);
  p->head.decoder = prepare_decoder(b, m.decoder, L * a.embed_dim, precision);
  p->head.prototypes = prepare_prototype_stage(b, m.prototypes, m.sim_slope, m.eval_scale_factor, precision);
  p->head.scorer = b.prepare_scorer(m.np);
  p->head.taps = L;
  p->head.embed_dim = a.embed_dim;
  return p;
}

void check_image(const ImageView& image) {
  PIXOOD_CHECK(image.width > 0 && image.height > 0, "image: size {}x{} (W x H) is empty", image.width, image.height);
  PIXOOD_CHECK(image.data != nullptr, "image: {}x{} view has no data", image.width, image.height);
  PIXOOD_CHECK(image.format != PixelFormat::RGB8 || image.stride() >= 3 * static_cast<int64_t>(image.width),
               "image: RGB8 row stride {} is below 3 x width = {}", image.stride(), 3 * static_cast<int64_t>(image.width));
  if (image.format == PixelFormat::PlanarF32) {
    // A NaN or Inf pixel would spread through the resize and the backbone into a silently wrong map.
    const auto* p = static_cast<const float*>(image.data);
    const int64_t n = 3 * static_cast<int64_t>(image.width) * image.height;
    // The first non-finite value: each block's first, then the least of them (order-free).
    constexpr int64_t kBlock = 1 << 16;
    std::atomic<int64_t> first_bad{n};
    parallel_blocks(n, kBlock, [&](int64_t lo, int64_t hi) {
      for (int64_t i = lo; i < hi; ++i) {
        if (!std::isfinite(p[i])) {
          int64_t seen = first_bad.load(std::memory_order_relaxed);
          while (i < seen && !first_bad.compare_exchange_weak(seen, i, std::memory_order_relaxed)) {
          }
          return;
        }
      }
    });
    const int64_t bad = first_bad.load();
    PIXOOD_CHECK(bad == n, "image: value {} at channel {}, pixel ({}, {}) is not finite (NaN or Inf)", p[bad],
                 bad / (static_cast<int64_t>(image.width) * image.height), bad % image.width,
                 bad / image.width % image.height);
  }
}

size_t FramePlan::bytes() const {
  return staging.bytes() + input.bytes() + features.bytes() + backbone.bytes() + head.bytes() + anomaly.bytes() +
         class_scores.bytes() + class_map.bytes() + (resize ? static_cast<size_t>(3) * in_h * size.width * sizeof(float) : 0);
}

size_t estimate_frame_bytes(const PreparedModel& m, const FrameSpec& spec, int height, int width,
                            PixelFormat format) {
  const ArchConfig& a = m.backbone->arch;
  const InputSize in = target_size(height, width, spec.label, a.patch, spec.rounding);
  const int64_t pixels = static_cast<int64_t>(height) * width, E = static_cast<int64_t>(spec.classes.size());
  const int64_t P = static_cast<int64_t>(in.height / a.patch) * (in.width / a.patch), N = P + a.prefix_tokens();
  const int64_t D = a.embed_dim, p = a.patch, C = m.head.classes(), L = static_cast<int64_t>(spec.taps.size());
  const int64_t hidden = a.ffn_hidden, gates = a.ffn == FfnKind::SwiGLU ? 3 : 1;
  const int scale = m.head.prototypes.scale;
  const int64_t gh = in.height / a.patch, gw = in.width / a.patch;
  const int64_t oh = scale > 1 ? scaled_size(static_cast<int>(gh), scale) : gh;
  const int64_t ow = scale > 1 ? scaled_size(static_cast<int>(gw), scale) : gw;
  const int64_t Po = oh * ow;
  int64_t f = 0;  // floats
  if (format == PixelFormat::RGB8) f += 3 * pixels;                                  // staging
  if (in.height != height || in.width != width) f += 3LL * height * in.width;        // resize's intermediate
  f += 3LL * in.height * in.width;                                                   // network input
  f += P * 3 * p * p + N * 6 * D + N * hidden * gates;                               // backbone
  f += N * D;                                                                        // position / RoPE tables
  f += P * L * D;                                                                    // taps
  for (const auto& layer : m.head.decoder.layers) f += P * layer->out_features;      // decoder
  if (scale > 1) f += std::max<int64_t>(m.head.prototypes.dim, C) * (P + Po) + Po * (m.head.prototypes.dim + C);
  f += 2 * Po * C + P * C + Po * C + E * oh * width + Po;                            // prototypes, scoring
  f += 2 * (height + width) * 2;                                                     // upsample tables
  f += pixels * (1 + (spec.class_scores ? E : 0)) + (spec.class_map ? pixels / 4 + 1 : 0);  // the Detection
  if (!m.backend->host_memory()) f += pixels * (1 + (spec.class_scores ? E : 0)) + pixels / 4 + 1;
  return static_cast<size_t>(f) * sizeof(float);
}

std::unique_ptr<FramePlan> build_frame_plan(const PreparedModel& m, const FrameSpec& spec, int height, int width,
                                            PixelFormat format) {
  Backend& b = *m.backend;
  const ArchConfig& a = m.backbone->arch;
  auto p = std::make_unique<FramePlan>();
  p->in_h = height;
  p->in_w = width;
  p->format = format;
  p->size = target_size(height, width, spec.label, a.patch, spec.rounding);
  if (p->size.height != height || p->size.width != width)
    p->resize = std::make_unique<Resampler>(ResampleMode::BilinearAA, PlanarDims{3, height, width}, p->size.height,
                                            p->size.width);
  p->ctx = b.create_context();
  const auto floats = [](int64_t n) { return static_cast<size_t>(n) * sizeof(float); };
  const int64_t pixels = static_cast<int64_t>(height) * width;
  if (format == PixelFormat::RGB8) p->staging = b.allocate(floats(3 * pixels));
  p->input = b.allocate(floats(3LL * p->size.height * p->size.width));
  p->backbone = plan_backbone(b, *m.backbone, p->size.height, p->size.width);
  p->backbone.attention = spec.attention;
  const PatchGrid g = p->backbone.grid;
  const int64_t L = static_cast<int64_t>(spec.taps.size());
  p->features = b.allocate(floats(g.patches() * L * a.embed_dim));
  p->head = plan_head(b, m.head, g, height, width, spec.scoring, spec.classes);
  if (!b.host_memory()) {
    p->anomaly = b.allocate(floats(pixels));
    if (spec.class_scores) p->class_scores = b.allocate(floats(pixels * static_cast<int64_t>(spec.classes.size())));
    if (spec.class_map) p->class_map = b.allocate(static_cast<size_t>(pixels));
  }
  return p;
}

void run_frame(const PreparedModel& m, const FrameSpec& spec, FramePlan& p, const ImageView& image, Detection& out) {
  Backend& b = *m.backend;
  ExecContext& ctx = *p.ctx;
  const size_t pixels = static_cast<size_t>(image.width) * static_cast<size_t>(image.height);
  const size_t E = spec.classes.size();
  out.width = image.width;
  out.height = image.height;
  out.grid_h = p.head.prototypes.out_h;
  out.grid_w = p.head.prototypes.out_w;
  out.classes = spec.classes;
  out.anomaly.resize(pixels);
  out.class_scores.resize(spec.class_scores ? pixels * E : 0);
  out.class_map.resize(spec.class_map ? pixels : 0);
  // Host backends write the maps straight into `out`; device backends into the plan's buffers, downloaded after.
  const bool host = b.host_memory();
  p.head.anomaly = host ? out.anomaly.data() : p.anomaly.floats();
  p.head.class_scores = !spec.class_scores ? nullptr : host ? out.class_scores.data() : p.class_scores.floats();
  p.head.class_map = !spec.class_map ? nullptr : host ? out.class_map.data() : p.class_map.as<uint8_t>();
  ctx.begin_frame();
  b.run_frame(ctx, [&] {
    b.preprocess(ctx, image, p.resize.get(), spec.norm, p.staging.floats(), p.input.floats());
    ctx.mark(StageId::Preprocess);
    b.run_backbone(ctx, *m.backbone, p.backbone, p.input.floats(), spec.taps, p.features.floats(), TapLayout::Interleaved);
    ctx.mark(StageId::Backbone);
    b.run_head(ctx, m.head, p.head, p.features.floats());
    if (!host) {
      b.download_in_frame(ctx, out.anomaly.data(), p.anomaly, 0, pixels * sizeof(float));
      if (spec.class_scores)
        b.download_in_frame(ctx, out.class_scores.data(), p.class_scores, 0, out.class_scores.size() * sizeof(float));
      if (spec.class_map) b.download_in_frame(ctx, out.class_map.data(), p.class_map, 0, pixels);
    }
  });
  ctx.end_frame();
  StageTimes& t = out.times;
  t.preprocess_ms = ctx.stage_ms(StageId::Preprocess);
  t.backbone_ms = ctx.stage_ms(StageId::Backbone);
  t.decoder_ms = ctx.stage_ms(StageId::Decoder);
  t.prototypes_ms = ctx.stage_ms(StageId::Prototypes);
  t.scoring_ms = ctx.stage_ms(StageId::Scoring);
  t.upsample_ms = ctx.stage_ms(StageId::Upsample);
  t.total_ms = ctx.total_ms();
  t.graph_replay = ctx.graph_status().last_replayed;
}

}  // namespace pixood
