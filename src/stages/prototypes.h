// The prototype stage (the original's "KNN module"): per class, the distance of each patch's last-tap feature to
// its nearest valid prototype, d_c = min_k ‖e − μ_ck‖, and the similarity sim_c = 1 / (1 + slope · d_c). With an
// eval_scale_factor f > 1 the features and the logits are first bilinearly upsampled by f (align_corners=False),
// so the head runs on an f·h × f·w grid.
#pragma once
#include <memory>
#include <vector>

#include "backend/backend.h"
#include "backend/resample.h"

namespace pixood {

struct PreparedPrototypeStage {
  std::unique_ptr<PreparedPrototypes> prepared;
  int64_t dim = 0;
  int classes = 0;
  float slope = 0.5f;
  int scale = 1;
};

PreparedPrototypeStage prepare_prototype_stage(Backend& backend, const std::vector<Tensor>& prototypes, double sim_slope,
                                       int scale_factor, Precision precision);

struct PrototypePlan {
  int grid_h = 0, grid_w = 0;  // the backbone's grid
  int out_h = 0, out_w = 0;    // the head's grid (× scale)
  std::unique_ptr<Resampler> feature_up, logit_up;  // scale > 1 only
  Buffer planes, features, logits;                  // scale > 1 only: resampling scratch, upsampled rows
  Buffer d2, sims;                                  // [out_h·out_w, C]
  int64_t head_patches() const { return static_cast<int64_t>(out_h) * out_w; }
  size_t bytes() const;
};

PrototypePlan plan_prototypes(Backend& backend, const PreparedPrototypeStage& model, int grid_h, int grid_w);

struct PrototypeOutput {
  const float* logits = nullptr;  // [head patches, C]: the input logits, or their upsampled copy
  const float* sims = nullptr;    // [head patches, C]
};
// e: last-tap features, row p at e + p·e_stride ([h·w, D]); logits [h·w, C] (backend memory).
PrototypeOutput prototypes_forward(Backend& backend, ExecContext& ctx, const PreparedPrototypeStage& model, PrototypePlan& plan,
                                   const float* e, int64_t e_stride, const float* logits);

}  // namespace pixood
