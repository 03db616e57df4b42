// Backbone architecture descriptions: the DINOv2 / DINOv3 ViT family and the torch-hub names of its members.
#pragma once
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "pixood/options.h"

namespace pixood {

enum class FfnKind { Mlp, SwiGLU };
// Family, PosInterp and their names: include/pixood/options.h.

struct ArchConfig {
  std::string name;  // torch-hub entry point, e.g. "dinov2_vits14", or "custom" for a file-only shape
  Family family = Family::DINOv2;
  int embed_dim = 384;
  int depth = 12;
  int heads = 6;
  int patch = 14;
  FfnKind ffn = FfnKind::Mlp;
  int ffn_hidden = 1536;  // hidden width of the MLP; for SwiGLU the width of each of the two gates
  int registers = 0;      // DINOv2 register tokens / DINOv3 storage tokens
  float ln_eps = 1e-6f;
  // DINOv2 only.
  int pos_grid = 37;
  PosInterp pos_interp = PosInterp::ScaleOffset;
  double interp_offset = 0.1;
  // DINOv3 only: RoPE periods (head_dim / 4 values), read from the checkpoint or computed from rope_base.
  double rope_base = 100.0;
  std::vector<float> rope_periods;

  int head_dim() const { return embed_dim / heads; }
  int prefix_tokens() const { return 1 + registers; }
};

// Bounds of what pixood runs, far beyond the published models (ViT-7B: D 4096, 40 blocks, 32 heads, FFN 8192,
// patch 16, 4 registers); a file or option outside them is refused by validate_arch.
inline constexpr int kMaxPatch = 64;
inline constexpr int kMaxEmbedDim = 16384;
inline constexpr int kMaxDepth = 128;
inline constexpr int kMaxFfnHidden = 65536;
inline constexpr int kMaxRegisters = 64;
inline constexpr int kMaxPosGrid = 512;

// Every size and setting of `arch` in range and consistent (heads divide the width; DINOv3: the head width a multiple
// of 4, as its 2-D RoPE rotates pairs per axis; periods finite, positive, head_dim / 4 of them; LayerNorm eps and
// RoPE base finite and positive). Errors begin with `what` and name the value and its range.
void validate_arch(const ArchConfig& arch, const std::string& what);

// The torch-hub names: dinov2_vit{s,b,l,g}14[_reg], dinov3_vit{s16,s16plus,b16,l16,h16plus,7b16}.
const std::vector<ArchConfig>& named_archs();
// Throws pixood::Error listing the known names when `name` is unknown.
const ArchConfig& find_arch(std::string_view name);
// The named architecture of this family and width (heads/FFN as in the hub), if there is one.
std::optional<ArchConfig> find_arch_by_shape(Family family, int embed_dim, FfnKind ffn);
// RoPE periods base^(2j / (head_dim / 2)), j < head_dim / 4, computed in float32 as Hugging Face does.
std::vector<float> default_rope_periods(double base, int head_dim);

// The original's default taps for a `depth`-block ViT: the last block of each quarter ([2, 5, 8, 11] for 12).
std::vector<int> default_taps(int depth);
// `taps` when given (the caller's choice), else default_taps(depth).
std::vector<int> taps_or_default(std::span<const int> taps, int depth);

}  // namespace pixood
