// The CUDA backend's whole-backbone entry point (Backend::run_backbone): the layer loop with the activations in
// the precision's type and the residual stream in fp32, the LayerScale residuals fused into their GEMMs, and the
// tapped final norms written straight into the features.
#pragma once
#include <span>

#include "backend/backbone_model.h"
#include "backend/cuda/cuda_context.h"

namespace pixood::cuda {

// As stages/backbone.h backbone_forward.
void fused_backbone(CudaContext& ctx, const PreparedBackbone& model, BackbonePlan& plan, const float* input,
                    std::span<const int> taps, float* features, TapLayout layout);

}  // namespace pixood::cuda
