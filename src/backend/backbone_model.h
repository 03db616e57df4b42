// The backbone's prepared weights (PreparedBackbone) and per-input-size plan (BackbonePlan): the types
// Backend::run_backbone takes, here so that a backend can override the forward pass without including the
// stages (prepare_backbone, plan_backbone and the default forward are stages/backbone.h).
#pragma once
#include <memory>
#include <span>
#include <vector>

#include "backend/backend.h"
#include "core/tensor.h"
#include "model/arch.h"

namespace pixood {

// How the forward pass lays out the tapped features.
enum class TapLayout {
  Stacked,      // [L, P, D]: tap after tap (get_intermediate_layers order)
  Interleaved,  // [P, L·D]: per patch, the taps concatenated along channels (the decoder's input)
};

struct PreparedBackbone {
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

struct BackbonePlan {
  int height = 0, width = 0;
  PatchGrid grid;
  int64_t tokens = 0;         // rows of x: prefix + patches
  Buffer patches;             // [P, 3·p·p] im2col
  Buffer pos_patch;           // [P, D] (DINOv2)
  Buffer rope_cos, rope_sin;  // [P, head_dim] (DINOv3)
  Buffer x, h, qkv, attn, ffn, ffn_gated;
  AttentionKernel attention = AttentionKernel::Own;  // a GPU backend's choice (SessionOptions::attention)
  size_t bytes() const;
};

// Checks the taps (at least one, each a block of `arch`) and returns the last block a forward must run.
int last_tap_block(const ArchConfig& arch, std::span<const int> taps);

}  // namespace pixood
