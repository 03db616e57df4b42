// The frame's plan and its run.
#include "stages/frame.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iterator>
#include <utility>
#include <vector>

#include "backend/checks.h"
#include "backend/resample.h"
#include "core/check.h"
#include "model/pixood_file.h"

namespace pixood {

namespace {

// kStageTimeFields is indexed by StageId: the same stages in the same order.
constexpr double StageTimes::*stage_field(StageId s) { return kStageTimeFields[static_cast<int>(s)].ms; }

}  // namespace

static_assert(std::size(kStageTimeFields) == static_cast<size_t>(StageId::kCount));
static_assert(stage_field(StageId::Preprocess) == &StageTimes::preprocess_ms &&
              stage_field(StageId::Backbone) == &StageTimes::backbone_ms &&
              stage_field(StageId::Decoder) == &StageTimes::decoder_ms &&
              stage_field(StageId::Prototypes) == &StageTimes::prototypes_ms &&
              stage_field(StageId::Scoring) == &StageTimes::scoring_ms &&
              stage_field(StageId::Upsample) == &StageTimes::upsample_ms);

void check_head_fits_backbone(const PixoodFile& m, const ArchConfig& a, const std::string& what) {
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

std::unique_ptr<PreparedNetwork> prepare_network(std::shared_ptr<Backend> backend, const BackboneWeights& backbone,
                                             const PixoodFile& m, Precision precision, const std::string& what) {
  require_precision(*backend, precision);
  check_head_fits_backbone(m, backbone.arch, what);
  const ArchConfig& a = backbone.arch;
  const int64_t L = static_cast<int64_t>(m.backbone.taps.size());
  auto p = std::make_unique<PreparedNetwork>();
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
    // A NaN or Inf pixel would spread through the resize and the backbone into a silently wrong map; a value
    // outside [0, 1] (an 8-bit image passed as float, 0-255) gives a different map without a word.
    const auto* p = static_cast<const float*>(image.data);
    const int64_t n = 3 * static_cast<int64_t>(image.width) * image.height;
    // Fast pass on the bits (an integer max that vectorises): [+0, 1] are the patterns 0..0x3f800000; negatives
    // (sign bit), values above 1, Inf and NaN all compare above. The exact pass below runs only then (and lets -0
    // through).
    uint32_t top = 0;
    for (int64_t i = 0; i < n; ++i) {
      uint32_t bits;
      std::memcpy(&bits, p + i, sizeof bits);
      top = std::max(top, bits);
    }
    if (top <= 0x3f800000u) return;
    // Where, and the range found.
    int64_t bad = n;
    float lo = 0, hi = 1;
    for (int64_t i = 0; i < n; ++i) {
      const float v = p[i];
      if (!(v >= 0.0f && v <= 1.0f) && i < bad) bad = i;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    if (bad < n) {
      const int64_t plane = static_cast<int64_t>(image.width) * image.height;
      PIXOOD_CHECK(std::isfinite(p[bad]), "image: value {} at channel {}, pixel ({}, {}) is not finite (NaN or Inf)",
                   p[bad], bad / plane, bad % image.width, bad / image.width % image.height);
      fail("image: float values must lie in [0, 1] (RGB / 255), but they span [{:g}, {:g}] (first outside: {:g} at "
           "channel {}, pixel ({}, {})){}",
           lo, hi, p[bad], bad / plane, bad % image.width, bad / image.width % image.height,
           hi > 1.5f && hi <= 255.0f ? ": an 8-bit image? divide it by 255, or pass it as uint8" : "");
    }
  }
}

namespace {

// Whether v[0, n) holds a NaN or Inf: the largest magnitude bits, an integer max that vectorises (0.3 ms for a
// 2048x1024 map on one core), where a float test with an early exit would not. One thread: an OpenMP team costs
// more than the scan on a loaded machine.
bool any_non_finite(const float* v, size_t n) {
  uint32_t m = 0;
  for (size_t i = 0; i < n; ++i) {
    uint32_t bits;
    std::memcpy(&bits, v + i, sizeof bits);
    m = std::max(m, bits & 0x7fffffffu);
  }
  return m >= 0x7f800000u;
}

// The same for a backend buffer (downloaded first where it is device memory; only on the way to an error).
bool buffer_non_finite(Backend& b, const Buffer& buf) {
  const size_t n = buf.bytes() / sizeof(float);
  if (n == 0) return false;
  if (b.host_memory()) return any_non_finite(buf.floats(), n);
  std::vector<float> host(n);
  b.download(host.data(), buf, 0, n * sizeof(float));
  return any_non_finite(host.data(), n);
}

}  // namespace

void check_frame_finite(const PreparedNetwork& m, FramePlan& p, const Detection& out) {
  const size_t n = out.anomaly.size();
  const char* map = "anomaly map";
  if (!any_non_finite(out.anomaly.data(), n)) {
    if (out.class_scores.empty() || !any_non_finite(out.class_scores.data(), out.class_scores.size())) return;
    map = "class scores";
  }
  int64_t count = 0;
  for (float v : out.anomaly) count += std::isfinite(v) ? 0 : 1;
  // The first stage whose output holds a non-finite value: inspected only now, on the way to the error.
  Backend& b = *m.backend;
  const std::pair<const char*, const Buffer*> stages[] = {
      {"preprocess (the normalised image)", &p.input},
      {"backbone (the tapped features)", &p.features},
      {"decoder (the class logits)", &p.head.logits},
      {"prototypes (the similarities)", &p.head.prototypes.sims},
      {"scoring (the class scores F_c)", &p.head.scores},
  };
  std::string stage = "upsample (the full-resolution map)";
  for (const auto& [name, buf] : stages) {
    if (buffer_non_finite(b, *buf)) {
      stage = name;
      break;
    }
  }
  fail("the {} of this {}x{} frame holds NaN or Inf ({} of {} anomaly-map pixels); the first stage whose output "
       "does: {}. The model's weights or settings overflow float32 on this input; no map is given",
       map, out.width, out.height, count, n, stage);
}

size_t FramePlan::bytes() const {
  return staging.bytes() + input.bytes() + features.bytes() + backbone.bytes() + head.bytes() + anomaly.bytes() +
         class_scores.bytes() + class_map.bytes() + (resize ? static_cast<size_t>(3) * in_h * size.width * sizeof(float) : 0);
}

size_t estimate_frame_bytes(const PreparedNetwork& m, const FrameSpec& spec, int height, int width,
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

std::unique_ptr<FramePlan> build_frame_plan(const PreparedNetwork& m, const FrameSpec& spec, int height, int width,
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

void run_frame(const PreparedNetwork& m, const FrameSpec& spec, FramePlan& p, const ImageView& image, Detection& out) {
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
  b.run_captured(ctx, [&] {
    b.preprocess(ctx, {.image = image, .resize = p.resize.get(), .norm = spec.norm, .staging = p.staging.floats(),
                       .out = p.input.floats()});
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
  for (size_t s = 0; s < std::size(kStageTimeFields); ++s)
    t.*kStageTimeFields[s].ms = ctx.stage_ms(static_cast<StageId>(static_cast<int>(s)));
  t.total_ms = ctx.total_ms();
  t.graph_replay = ctx.graph_status().last_replayed;
}

}  // namespace pixood
