// The backbone stage: a DINOv2 / DINOv3 ViT forward pass on a backend, with get_intermediate_layers(taps,
// norm=True) semantics (each tapped block's output, final LayerNorm applied, prefix tokens dropped).
#pragma once
#include <map>
#include <memory>
#include <span>
#include <vector>

#include "backend/backend.h"
#include "model/weight_spec.h"
#include "stages/rope.h"

namespace pixood {

// How forward() lays out the tapped features.
enum class TapLayout {
  Stacked,      // [L, P, D]: tap after tap (get_intermediate_layers order)
  Interleaved,  // [P, L·D]: per patch, the taps concatenated along channels (the decoder's input)
};

struct PatchGrid {
  int height = 0, width = 0;  // patches
  int64_t patches() const { return static_cast<int64_t>(height) * width; }
};

class BackboneStage {
 public:
  // Prepares every weight on `backend` once. The backend must outlive the stage.
  BackboneStage(const BackboneWeights& weights, Backend& backend, Precision precision);
  ~BackboneStage();
  BackboneStage(const BackboneStage&) = delete;
  BackboneStage& operator=(const BackboneStage&) = delete;

  const ArchConfig& arch() const { return arch_; }
  Precision precision() const { return precision_; }
  // The patch grid for an input of H×W pixels; throws naming the sizes when DINOv2's divisibility rule fails or the
  // input is smaller than one patch.
  PatchGrid grid_for(int height, int width) const;
  // input: normalised [3, H, W] f32. out: [L, h, w, D] (Stacked) or [h, w, L·D] (Interleaved) f32 with
  // L = taps.size(), taps 0-based block indices. Not thread-safe: buffers are reused across calls (allocated on the
  // first frame of each size).
  void forward(const float* input, int height, int width, std::span<const int> taps, float* out,
               TapLayout layout = TapLayout::Stacked);

 private:
  struct Block;
  struct SizeCache;
  SizeCache& cache_for(int height, int width);
  void embed(const float* input, int height, int width, SizeCache& c);

  ArchConfig arch_;
  Backend& backend_;
  Precision precision_;
  std::unique_ptr<PreparedLinear> patch_embed_;
  std::vector<float> cls_, registers_, norm_w_, norm_b_;
  Tensor pos_embed_;
  std::vector<std::unique_ptr<Block>> blocks_;
  std::map<std::pair<int, int>, std::unique_ptr<SizeCache>> caches_;
};

}  // namespace pixood
