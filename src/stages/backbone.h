// The backbone stage: a DINOv2 / DINOv3 ViT forward pass on a backend, with get_intermediate_layers(taps,
// norm=True) semantics (each tapped block's output, final LayerNorm applied, prefix tokens dropped).
//
// Split as every stage: the prepared weights (BackboneModel, immutable, shared by every plan and session), the
// per-input-size plan (BackbonePlan: every buffer and table a frame of that size needs) and the forward pass
// (backbone_forward, the layer loop written in the backend's kernels). BackboneStage bundles the three for callers
// with host arrays (fit, tests, benchmarks).
#pragma once
#include <memory>
#include <span>
#include <vector>

#include "backend/backend.h"
#include "core/lru.h"
#include "model/weight_spec.h"

namespace pixood {

// How the forward pass lays out the tapped features.
enum class TapLayout {
  Stacked,      // [L, P, D]: tap after tap (get_intermediate_layers order)
  Interleaved,  // [P, L·D]: per patch, the taps concatenated along channels (the decoder's input)
};

struct BackboneModel {
  ArchConfig arch;
  Precision precision = Precision::FP32;
  std::unique_ptr<PreparedLinear> patch_embed;
  Buffer cls, registers, pos_cls, norm_w, norm_b;  // [D], [R, D], [D] (DINOv2 only), [D], [D]
  Tensor pos_embed;                                // host copy of the learned grid (DINOv2), resampled per size
  struct Block {
    Buffer norm1_w, norm1_b, norm2_w, norm2_b, ls1, ls2;
    std::unique_ptr<PreparedLinear> qkv, proj, fc1, fc2;
  };
  std::vector<Block> blocks;
  size_t bytes = 0;

  // The patch grid for an input of H×W pixels; throws naming the sizes when DINOv2's divisibility rule fails or
  // the input is smaller than one patch.
  PatchGrid grid_for(int height, int width) const;
};

// Prepares every weight on `backend` once.
std::unique_ptr<BackboneModel> prepare_backbone(Backend& backend, const BackboneWeights& weights, Precision precision);

struct BackbonePlan {
  int height = 0, width = 0;
  int batch = 1;              // frames per forward, each `tokens` rows of the buffers
  PatchGrid grid;
  int64_t tokens = 0;         // per frame
  Buffer patches;             // [P, 3·p·p] im2col
  Buffer pos_patch;           // [P, D] (DINOv2)
  Buffer rope_cos, rope_sin;  // [P, head_dim] (DINOv3)
  Buffer x, h, qkv, attn, ffn, ffn_gated;
  AttentionKernel attention = AttentionKernel::Own;  // a GPU backend's choice (SessionOptions::attention)
  size_t bytes() const;
};

BackbonePlan plan_backbone(Backend& backend, const BackboneModel& model, int height, int width, int batch = 1);
// Checks the taps (at least one, each a block of `arch`) and returns the last block a forward must run.
int last_tap_block(const ArchConfig& arch, std::span<const int> taps);
// input: normalised [3, H, W] (backend memory). out: [L, h, w, D] (Stacked) or [h, w, L·D] (Interleaved) with
// L = taps.size(), taps 0-based block indices. The shared default of Backend::run_backbone. With plan.batch = B:
// B inputs and B outputs one after the other; the GEMMs and norms run over all B·tokens rows, attention per frame.
void backbone_forward(Backend& backend, ExecContext& ctx, const BackboneModel& model, BackbonePlan& plan,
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
  std::unique_ptr<BackboneModel> model_;
  LruCache<std::pair<int, int>, Plan> plans_;
};

}  // namespace pixood
