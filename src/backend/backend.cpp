// The interface's shared defaults: host-clock stage marks, constants, and the coarse entry points' default
// (the stages' kernel-level loops).
#include "backend/backend.h"

#include "stages/backbone.h"
#include "stages/head.h"

namespace pixood {

void ExecContext::begin_frame() {
  ms_.fill(0.0);
  total_ms_ = 0;
  start_ = last_ = Clock::now();
}

void ExecContext::mark(StageId stage) { ms_[static_cast<size_t>(stage)] += ms_since(last_); }

void ExecContext::end_frame() { total_ms_ = ms_between(start_, Clock::now()); }

Buffer Backend::constant(std::span<const float> values) {
  Buffer b = allocate(values.size_bytes());
  upload(b, 0, values.data(), values.size_bytes());
  return b;
}

void Backend::run_backbone(ExecContext& ctx, const BackboneModel& model, BackbonePlan& plan, const float* input,
                           std::span<const int> taps, float* features, TapLayout layout) {
  backbone_forward(*this, ctx, model, plan, input, taps, features, layout);
}

void Backend::run_head(ExecContext& ctx, const HeadModel& model, HeadPlan& plan, const float* features) {
  head_forward(*this, ctx, model, plan, features);
}

}  // namespace pixood
