// The named DINOv2 / DINOv3 architectures (as the torch-hub entry points build them) and RoPE defaults.
#include "model/arch.h"

#include <cmath>

#include "core/check.h"

namespace pixood {

namespace {

ArchConfig dinov2(std::string name, int dim, int depth, int heads, FfnKind ffn, int hidden, bool reg) {
  ArchConfig a;
  a.name = std::move(name);
  a.family = Family::DINOv2;
  a.embed_dim = dim;
  a.depth = depth;
  a.heads = heads;
  a.patch = 14;
  a.ffn = ffn;
  a.ffn_hidden = hidden;
  a.registers = reg ? 4 : 0;
  a.ln_eps = 1e-6f;
  a.pos_grid = 37;
  // The register models were trained with antialiased, offset-free interpolation (hub/backbones.py).
  a.pos_interp = reg ? PosInterp::SizeAntialias : PosInterp::ScaleOffset;
  a.interp_offset = reg ? 0.0 : 0.1;
  return a;
}

ArchConfig dinov3(std::string name, int dim, int depth, int heads, FfnKind ffn, int hidden) {
  ArchConfig a;
  a.name = std::move(name);
  a.family = Family::DINOv3;
  a.embed_dim = dim;
  a.depth = depth;
  a.heads = heads;
  a.patch = 16;
  a.ffn = ffn;
  a.ffn_hidden = hidden;
  a.registers = 4;
  a.ln_eps = 1e-5f;
  a.rope_base = 100.0;
  a.rope_periods = default_rope_periods(a.rope_base, a.head_dim());
  return a;
}

std::vector<ArchConfig> make_named_archs() {
  std::vector<ArchConfig> v;
  for (bool reg : {false, true}) {
    const std::string s = reg ? "_reg" : "";
    v.push_back(dinov2("dinov2_vits14" + s, 384, 12, 6, FfnKind::Mlp, 1536, reg));
    v.push_back(dinov2("dinov2_vitb14" + s, 768, 12, 12, FfnKind::Mlp, 3072, reg));
    v.push_back(dinov2("dinov2_vitl14" + s, 1024, 24, 16, FfnKind::Mlp, 4096, reg));
    // SwiGLUFFNFused: hidden = (int(4·D·2/3) + 7) // 8 · 8 = 4096 per gate.
    v.push_back(dinov2("dinov2_vitg14" + s, 1536, 40, 24, FfnKind::SwiGLU, 4096, reg));
  }
  v.push_back(dinov3("dinov3_vits16", 384, 12, 6, FfnKind::Mlp, 1536));
  // SwiGLUFFN: d = int(ratio·D·2/3) rounded up to a multiple of 8.
  v.push_back(dinov3("dinov3_vits16plus", 384, 12, 6, FfnKind::SwiGLU, 1536));
  v.push_back(dinov3("dinov3_vitb16", 768, 12, 12, FfnKind::Mlp, 3072));
  v.push_back(dinov3("dinov3_vitl16", 1024, 24, 16, FfnKind::Mlp, 4096));
  v.push_back(dinov3("dinov3_vith16plus", 1280, 32, 20, FfnKind::SwiGLU, 5120));
  v.push_back(dinov3("dinov3_vit7b16", 4096, 40, 32, FfnKind::SwiGLU, 8192));
  return v;
}

}  // namespace

const std::vector<ArchConfig>& named_archs() {
  static const std::vector<ArchConfig> archs = make_named_archs();
  return archs;
}

const ArchConfig& find_arch(std::string_view name) {
  std::string known;
  for (const ArchConfig& a : named_archs()) {
    if (a.name == name) return a;
    known += (known.empty() ? "" : ", ") + a.name;
  }
  fail("unknown architecture '{}' (known: {})", name, known);
}

std::optional<ArchConfig> find_arch_by_shape(Family family, int embed_dim, FfnKind ffn) {
  for (const ArchConfig& a : named_archs()) {
    if (a.family == family && a.embed_dim == embed_dim && a.ffn == ffn && a.name.find("_reg") == std::string::npos) {
      return a;
    }
  }
  return std::nullopt;
}

void validate_arch(const ArchConfig& a, const std::string& what) {
  const auto in = [&](int64_t v, const char* name, int64_t lo, int64_t hi) {
    PIXOOD_CHECK(v >= lo && v <= hi, "{}: {} {} is outside {}..{}", what, name, v, lo, hi);
  };
  in(a.patch, "patch size", 1, kMaxPatch);
  in(a.embed_dim, "width D", 1, kMaxEmbedDim);
  in(a.depth, "depth (blocks)", 1, kMaxDepth);
  in(a.heads, "heads", 1, a.embed_dim);
  PIXOOD_CHECK(a.embed_dim % a.heads == 0, "{}: width {} is not divisible into {} heads", what, a.embed_dim, a.heads);
  in(a.ffn_hidden, "MLP hidden width", 1, kMaxFfnHidden);
  in(a.registers, "register tokens", 0, kMaxRegisters);
  PIXOOD_CHECK(std::isfinite(a.ln_eps) && a.ln_eps > 0 && a.ln_eps <= 0.1f,
               "{}: LayerNorm eps {} is outside (0, 0.1]", what, a.ln_eps);
  if (a.family == Family::DINOv2) {
    in(a.pos_grid, "position grid side", 1, kMaxPosGrid);
    return;
  }
  PIXOOD_CHECK(a.head_dim() % 4 == 0,
               "{}: DINOv3 RoPE needs a head width (D / heads = {} / {}) divisible by 4, got {}", what, a.embed_dim,
               a.heads, a.head_dim());
  PIXOOD_CHECK(std::isfinite(a.rope_base) && a.rope_base > 0 && a.rope_base <= 1e9,
               "{}: RoPE base {} is outside (0, 1e9]", what, a.rope_base);
  PIXOOD_CHECK(a.rope_periods.size() == static_cast<size_t>(a.head_dim() / 4),
               "{}: {} RoPE periods for a head width of {} (need head width / 4 = {})", what, a.rope_periods.size(),
               a.head_dim(), a.head_dim() / 4);
  for (size_t j = 0; j < a.rope_periods.size(); ++j) {
    const float p = a.rope_periods[j];
    PIXOOD_CHECK(std::isfinite(p) && p > 0 && p <= 1e30f, "{}: RoPE period {} is {}, not a finite positive number",
                 what, j, p);
  }
}

std::vector<float> default_rope_periods(double base, int head_dim) {
  std::vector<float> periods(static_cast<size_t>(head_dim / 4));
  for (size_t j = 0; j < periods.size(); ++j) {
    const float exponent = static_cast<float>(2.0 * static_cast<double>(j) / (head_dim / 2));
    periods[j] = std::pow(static_cast<float>(base), exponent);
  }
  return periods;
}

std::vector<int> default_taps(int depth) {
  std::vector<int> taps;
  for (int k = 1; k <= 4; ++k) {
    const int t = (k * depth + 3) / 4 - 1;
    if (taps.empty() || taps.back() != t) taps.push_back(t);
  }
  return taps;
}

std::vector<int> taps_or_default(std::span<const int> taps, int depth) {
  return taps.empty() ? default_taps(depth) : std::vector<int>(taps.begin(), taps.end());
}

}  // namespace pixood
