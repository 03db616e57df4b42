// The head: decoder → prototype distances → similarity → N–P scores → upsample → 1 − max over the classes, as
// one chain of the backend's kernels (the shared default of Backend::run_head). PreparedHead holds the prepared
// weights (shared); HeadPlan one input size's buffers, tables and the session's choices (variant, classes).
#pragma once
#include <memory>
#include <vector>

#include "backend/backend.h"
#include "backend/upsample_tables.h"
#include "stages/decoder.h"
#include "stages/prototypes.h"

namespace pixood {

struct PreparedHead {
  PreparedDecoder decoder;
  PreparedPrototypeStage prototypes;
  std::unique_ptr<PreparedScorer> scorer;
  int64_t taps = 0, embed_dim = 0;  // the features' layout: [P, taps · embed_dim], last tap feeds the prototypes
  int classes() const { return prototypes.classes; }
  size_t bytes() const;
};

struct HeadPlan {
  DecoderPlan decoder;
  PrototypePlan prototypes;
  UpsampleTables upsample;
  Buffer logits, scores;          // [P, C], [head P, C]
  Buffer horizontal, argmax;      // upsample scratch
  Scoring variant = Scoring::Lut;
  std::vector<int> classes;       // of 1 − max
  // Outputs, set before each frame (backend memory): anomaly [H, W]; class_scores [classes, H, W] and
  // class_map [H, W] or null when not wanted.
  float* anomaly = nullptr;
  float* class_scores = nullptr;
  uint8_t* class_map = nullptr;
  size_t bytes() const;
};

// grid: the backbone's patch grid; out_h × out_w: the image's size.
HeadPlan plan_head(Backend& backend, const PreparedHead& model, PatchGrid grid, int out_h, int out_w, Scoring variant,
                   std::vector<int> classes);
// features [P, taps · D] (backend memory) → the plan's outputs. Marks the decoder, prototypes, scoring and upsample
// stages on ctx.
void head_forward(Backend& backend, ExecContext& ctx, const PreparedHead& model, HeadPlan& plan, const float* features);

}  // namespace pixood
