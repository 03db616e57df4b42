// Prototype distances and similarities, with the optional eval_scale_factor upsampling in front.
#include "stages/prototypes.h"

#include <algorithm>

#include "core/check.h"

namespace pixood {

PreparedPrototypeStage prepare_prototype_stage(Backend& backend, const std::vector<Tensor>& prototypes, double sim_slope,
                                       int scale_factor, Precision precision) {
  PIXOOD_CHECK(!prototypes.empty(), "prototype stage: no classes");
  PIXOOD_CHECK(sim_slope > 0 && scale_factor >= 1, "prototype stage: slope {} / scale factor {}", sim_slope, scale_factor);
  PreparedPrototypeStage m;
  m.prepared = backend.prepare_prototypes(prototypes, precision);
  m.dim = prototypes[0].dim(1);
  m.classes = static_cast<int>(prototypes.size());
  m.slope = static_cast<float>(sim_slope);
  m.scale = scale_factor;
  return m;
}

PrototypePlan plan_prototypes(Backend& backend, const PreparedPrototypeStage& m, int grid_h, int grid_w) {
  PrototypePlan p;
  p.grid_h = grid_h;
  p.grid_w = grid_w;
  p.out_h = m.scale > 1 ? scaled_size(grid_h, m.scale) : grid_h;
  p.out_w = m.scale > 1 ? scaled_size(grid_w, m.scale) : grid_w;
  const int64_t P = static_cast<int64_t>(grid_h) * grid_w, Po = p.head_patches(), C = m.classes;
  auto floats = [](int64_t n) { return static_cast<size_t>(n) * sizeof(float); };
  if (m.scale > 1) {
    const ResampleScales s{static_cast<double>(m.scale), static_cast<double>(m.scale)};
    p.feature_up = std::make_unique<Resampler>(ResampleMode::Bilinear, PlanarDims{static_cast<int>(m.dim), grid_h, grid_w},
                                               p.out_h, p.out_w, s);
    p.logit_up = std::make_unique<Resampler>(ResampleMode::Bilinear, PlanarDims{m.classes, grid_h, grid_w}, p.out_h,
                                             p.out_w, s);
    const int64_t widest = std::max<int64_t>(m.dim, C);
    p.planes = backend.allocate(floats(widest * (P + Po)));
    p.features = backend.allocate(floats(Po * m.dim));
    p.logits = backend.allocate(floats(Po * C));
  }
  p.d2 = backend.allocate(floats(Po * C));
  p.sims = backend.allocate(floats(Po * C));
  return p;
}

size_t PrototypePlan::bytes() const { return planes.bytes() + features.bytes() + logits.bytes() + d2.bytes() + sims.bytes(); }

PrototypeOutput prototypes_forward(Backend& backend, ExecContext& ctx, const PreparedPrototypeStage& m, PrototypePlan& p,
                                   const float* e, int64_t e_stride, const float* logits) {
  const int64_t Po = p.head_patches(), C = m.classes;
  PrototypeOutput out{logits, p.sims.floats()};
  if (m.scale > 1) {
    backend.resample_rows(ctx, *p.feature_up, {.in = e, .in_stride = e_stride, .channels = m.dim,
                                               .out = p.features.floats(), .planes = p.planes.floats()});
    backend.resample_rows(ctx, *p.logit_up, {.in = logits, .in_stride = C, .channels = C, .out = p.logits.floats(),
                                             .planes = p.planes.floats()});
    e = p.features.floats();
    e_stride = m.dim;
    out.logits = p.logits.floats();
  }
  backend.min_sq_distance(ctx, *m.prepared, {.e = e, .rows = Po, .e_stride = e_stride, .out = p.d2.floats()});
  backend.similarity(ctx, p.d2.floats(), Po * C, m.slope, p.sims.floats());
  return out;
}

}  // namespace pixood
