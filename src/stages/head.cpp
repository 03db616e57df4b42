// The head's chain of kernels.
#include "stages/head.h"

#include "backend/checks.h"
#include "core/check.h"

namespace pixood {

size_t PreparedHead::bytes() const {
  return decoder.bytes + (prototypes.prepared ? prototypes.prepared->bytes : 0) + (scorer ? scorer->bytes : 0);
}

HeadPlan plan_head(Backend& backend, const PreparedHead& m, PatchGrid grid, int out_h, int out_w, Scoring variant,
                   std::vector<int> classes) {
  PIXOOD_CHECK(!classes.empty(), "head: no classes selected");
  require_lut(m.scorer->has_lut, variant, "head");
  HeadPlan p;
  const int64_t P = grid.patches(), C = m.classes();
  p.decoder = plan_decoder(backend, m.decoder, P);
  p.prototypes = plan_prototypes(backend, m.prototypes, grid.height, grid.width);
  p.upsample = make_upsample_tables(p.prototypes.out_h, p.prototypes.out_w, out_h, out_w);
  const auto floats = [](int64_t n) { return static_cast<size_t>(n) * sizeof(float); };
  p.logits = backend.allocate(floats(P * C));
  p.scores = backend.allocate(floats(p.prototypes.head_patches() * C));
  p.horizontal = backend.allocate(floats(static_cast<int64_t>(classes.size()) * p.prototypes.out_h * out_w));
  p.argmax = backend.allocate(static_cast<size_t>(p.prototypes.head_patches()));
  p.variant = variant;
  p.classes = std::move(classes);
  return p;
}

size_t HeadPlan::bytes() const {
  return decoder.bytes() + prototypes.bytes() + logits.bytes() + scores.bytes() + horizontal.bytes() + argmax.bytes() +
         (upsample.rows.index.size() + upsample.cols.index.size()) * 2 * sizeof(float);
}

void head_forward(Backend& backend, ExecContext& ctx, const PreparedHead& m, HeadPlan& p, const float* features) {
  const int C = m.classes();
  const int64_t L = m.taps, D = m.embed_dim;
  decoder_forward(backend, ctx, m.decoder, p.decoder, features, p.logits.floats());
  ctx.mark(StageId::Decoder);
  const PrototypeOutput head =
      prototypes_forward(backend, ctx, m.prototypes, p.prototypes, features + (L - 1) * D, L * D, p.logits.floats());
  ctx.mark(StageId::Prototypes);
  backend.np_score(ctx, *m.scorer, {.variant = p.variant, .logits = head.logits, .sims = head.sims,
                                     .patches = p.prototypes.head_patches(), .scores = p.scores.floats()});
  ctx.mark(StageId::Scoring);
  backend.upsample_anomaly(ctx, p.upsample, {.scores = p.scores.floats(), .num_classes = C, .classes = p.classes,
                                             .anomaly = p.anomaly, .per_class = p.class_scores,
                                             .scratch = p.horizontal.floats()});
  if (p.class_map)
    backend.class_map(ctx, p.upsample, {.logits = head.logits, .num_classes = C, .out = p.class_map,
                                        .scratch = p.argmax.as<uint8_t>()});
  ctx.mark(StageId::Upsample);
}

}  // namespace pixood
