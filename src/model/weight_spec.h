// The backbone's weights by role, and the declarative specs that map checkpoint names onto them:
// the original torch-hub state_dict layout and the Hugging Face layouts (docs/vit.md#weight-names).
#pragma once
#include <string>
#include <vector>

#include "core/tensor.h"
#include "model/arch.h"

namespace pixood {

// One transformer block, in the original (fused qkv) layout. All float32.
struct BlockWeights {
  Tensor norm1_w, norm1_b;  // [D]
  Tensor qkv_w, qkv_b;      // [3D, D], [3D] (q | k | v; DINOv3's K bias already masked)
  Tensor proj_w, proj_b;    // [D, D], [D]
  Tensor ls1;               // [D]
  Tensor norm2_w, norm2_b;  // [D]
  Tensor fc1_w, fc1_b;      // Mlp: [H, D]; SwiGLU: the fused gate|up projection [2H, D]
  Tensor fc2_w, fc2_b;      // [D, H]
  Tensor ls2;               // [D]
};

struct BackboneWeights {
  ArchConfig arch;
  Tensor patch_w, patch_b;  // [D, 3, p, p], [D]
  Tensor cls_token;         // [D]
  Tensor registers;         // [R, D] (empty when R = 0)
  Tensor pos_embed;         // DINOv2: [1 + G·G, D]
  Tensor norm_w, norm_b;    // final LayerNorm [D]
  std::vector<BlockWeights> blocks;
};

enum class CheckpointLayout { Original, HuggingFace };
std::string_view layout_name(CheckpointLayout layout);

// What a checkpoint's keys say about the architecture (everything readable from names and shapes).
struct DetectedShape {
  Family family = Family::DINOv2;
  CheckpointLayout layout = CheckpointLayout::Original;
  int embed_dim = 0, depth = 0, patch = 0, registers = 0, ffn_hidden = 0;
  FfnKind ffn = FfnKind::Mlp;
  int pos_grid = 0;
  bool has_rope_periods = false;
  int rope_periods = 0;  // DINOv3 original layout: the length of rope_embed.periods (head width / 4)
};
// Throws pixood::Error naming what is missing when the keys fit no known layout.
DetectedShape detect_shape(const TensorMap& tensors, const std::string& file);

// Checks names and shapes against the spec of `arch` in `layout` (first missing, extra or mis-shaped key reported
// by name) and gathers the tensors by role, converted to float32.
BackboneWeights map_weights(const TensorMap& tensors, const ArchConfig& arch, CheckpointLayout layout,
                            const std::string& file);

// The names and shapes a checkpoint of `arch` in `layout` holds (used by the checks and by tests that write files).
struct WeightSpecEntry {
  std::string name;
  Shape shape;
  bool optional = false;
};
std::vector<WeightSpecEntry> weight_spec(const ArchConfig& arch, CheckpointLayout layout);

}  // namespace pixood
