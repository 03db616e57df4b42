// The backbone stage: a DINOv2 / DINOv3 ViT forward pass on a backend, with get_intermediate_layers(taps,
// norm=True) semantics (each tapped block's output, final LayerNorm applied, prefix tokens dropped).
//
// Split as every stage: the prepared weights (PreparedBackbone, immutable, shared by every plan and session), the
// per-input-size plan (BackbonePlan: every buffer and table a frame of that size needs) and the forward pass
// (backbone_forward, the layer loop written in the backend's kernels). BackboneStage bundles the three for callers
// with host arrays (fit, tests, benchmarks).
#pragma once
#include <memory>
#include <span>
#include <vector>

#include "backend/backbone_model.h"
#include "backend/backend.h"
#include "core/lru.h"
#include "model/weight_spec.h"

namespace pixood {

// Prepares every weight on `backend` once.
std::unique_ptr<PreparedBackbone> prepare_backbone(Backend& backend, const BackboneWeights& weights, Precision precision);

// One frame of H×W per forward (batched plans had no caller outside their tests and were removed:
// docs/architecture.md).
BackbonePlan plan_backbone(Backend& backend, const PreparedBackbone& model, int height, int width);
// input: normalised [3, H, W] (backend memory). out: [L, h, w, D] (Stacked) or [h, w, L·D] (Interleaved) with
// L = taps.size(), taps 0-based block indices. The shared default of Backend::run_backbone.
void backbone_forward(Backend& backend, ExecContext& ctx, const PreparedBackbone& model, BackbonePlan& plan,
                      const float* input, std::span<const int> taps, float* out, TapLayout layout);

// Weights + a small LRU of plans + a context, over host arrays (uploaded/downloaded for device backends).
// One thread at a time.
class BackboneStage {
 public:
  BackboneStage(const BackboneWeights& weights, std::shared_ptr<Backend> backend, Precision precision,
                PlanLimits limits = {});
  ~BackboneStage();
  BackboneStage(const BackboneStage&) = delete;
  BackboneStage& operator=(const BackboneStage&) = delete;

  const ArchConfig& arch() const { return model_->arch; }
  Precision precision() const { return model_->precision; }
  PatchGrid grid_for(int height, int width) const { return model_->grid_for(height, width); }
  // input: normalised [3, H, W] f32 (host). out: as backbone_forward (host).
  void forward(const float* input, int height, int width, std::span<const int> taps, float* out,
               TapLayout layout = TapLayout::Stacked);

 private:
  struct Plan;
  std::shared_ptr<Backend> backend_;
  std::unique_ptr<PreparedBackbone> model_;
  LruCache<std::pair<int, int>, Plan> plans_;
};

}  // namespace pixood
