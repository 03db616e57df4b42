// Backend::run_backbone and Backend::run_head's defaults: the backbone and head chains of the stages, written in
// the backend's kernels. Defined here, in the stages layer, so that backend/ includes nothing above it; a backend
// with a fused forward (cuda) overrides them.
#include "backend/backend.h"
#include "stages/backbone.h"
#include "stages/head.h"

namespace pixood {

void Backend::run_backbone(ExecContext& ctx, const PreparedBackbone& model, BackbonePlan& plan, const float* input,
                           std::span<const int> taps, float* features, TapLayout layout) {
  backbone_forward(*this, ctx, model, plan, input, taps, features, layout);
}

void Backend::run_head(ExecContext& ctx, const PreparedHead& model, HeadPlan& plan, const float* features) {
  head_forward(*this, ctx, model, plan, features);
}

}  // namespace pixood
