// The analytic work per stage (docs/vit.md#work-counted, docs/algorithm.md#work-per-frame): FLOP of the backbone,
// decoder and prototype distances for a model at an input size, so that GFLOP/s can be printed next to each time.
#pragma once
#include <cstdint>
#include <utility>
#include <vector>

#include "model/arch.h"

namespace pixood {
struct PixoodFile;
}

namespace pixood::bench {

// Linear layers and attention matmuls only (LayerNorm, GELU, softmax, RoPE are excluded, < ~2 %). Per token per
// block: QKV 3·D² + proj D² MAC, FFN 2·D·H MAC (MLP) or 3·D·H MAC (SwiGLU: two gates of width H, one output),
// attention QKᵀ N·D + AV N·D MAC; FLOP = 2 · MAC. Patch embedding: 2 · P · D · 3·p². With H = 4·D (MLP) this is
// 24·D² + 4·N·D per token per block. N = P + prefix tokens (cls + registers).
double backbone_flops(const ArchConfig& arch, int grid_h, int grid_w);
// Σ over layers of 2 · rows · in · out; `layers` lists (in, out) per Linear layer.
double decoder_flops(const std::vector<std::pair<int64_t, int64_t>>& layers, int64_t rows);
// 2 · rows · ΣK · D: the dot products of every patch with every prototype (the GEMM form of the distances).
double prototype_flops(int64_t rows, int64_t total_prototypes, int64_t dim);

struct StageWork {
  int grid_h = 0, grid_w = 0;  // backbone patch grid
  int head_h = 0, head_w = 0;  // grid the decoder output is scored on (× eval_scale_factor)
  int64_t tokens = 0;          // backbone sequence length N
  double backbone = 0, decoder = 0, prototypes = 0;  // FLOP
  double total() const { return backbone + decoder + prototypes; }
};

// The work of one frame of a model whose network input is in_h × in_w pixels (after preprocessing).
StageWork count_work(const ArchConfig& arch, const PixoodFile& model, int in_h, int in_w);

}  // namespace pixood::bench
