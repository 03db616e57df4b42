// The ViT forward: patch embedding (im2col + Linear), tokens [cls, registers, patches] with DINOv2 position
// embeddings or DINOv3 RoPE, pre-norm blocks with LayerScale residuals, and the final LayerNorm on each tap.
#include "stages/backbone.h"

#include <algorithm>
#include <cstring>

#include "core/check.h"
#include "stages/pos_embed.h"

namespace pixood {

struct BackboneStage::Block {
  std::vector<float> norm1_w, norm1_b, norm2_w, norm2_b, ls1, ls2;
  std::unique_ptr<PreparedLinear> qkv, proj, fc1, fc2;
};

// Everything that depends on the input size: buffers and position tables, built on the first frame of a size.
struct BackboneStage::SizeCache {
  PatchGrid grid;
  int64_t tokens = 0;
  std::vector<float> patches;    // [P, 3·p·p] im2col
  std::vector<float> pos_patch;  // [P, D] (DINOv2)
  RopeTables rope;               // (DINOv3)
  std::vector<float> x, h, qkv, attn, ffn, ffn_gated;
};

namespace {

std::vector<float> vec(const Tensor& t) { return t.empty() ? std::vector<float>{} : t.to_f32_vector(); }

}  // namespace

BackboneStage::BackboneStage(const BackboneWeights& w, Backend& backend, Precision precision)
    : arch_(w.arch), backend_(backend), precision_(precision) {
  PIXOOD_CHECK(backend.supports(precision), "backend '{}' does not support {}", backend.name(),
               precision_name(precision));
  const int64_t D = arch_.embed_dim, p = arch_.patch;
  patch_embed_ = backend.prepare_linear(w.patch_w.reshaped({D, 3 * p * p}), w.patch_b, precision);
  cls_ = vec(w.cls_token);
  registers_ = vec(w.registers);
  norm_w_ = vec(w.norm_w);
  norm_b_ = vec(w.norm_b);
  // An owning copy: a borrowed tensor would keep the whole checkpoint mapped.
  if (!w.pos_embed.empty()) pos_embed_ = Tensor::from_f32(w.pos_embed.shape(), vec(w.pos_embed));
  for (const BlockWeights& b : w.blocks) {
    auto k = std::make_unique<Block>();
    k->norm1_w = vec(b.norm1_w);
    k->norm1_b = vec(b.norm1_b);
    k->norm2_w = vec(b.norm2_w);
    k->norm2_b = vec(b.norm2_b);
    k->ls1 = vec(b.ls1);
    k->ls2 = vec(b.ls2);
    k->qkv = backend.prepare_linear(b.qkv_w, b.qkv_b, precision);
    k->proj = backend.prepare_linear(b.proj_w, b.proj_b, precision);
    k->fc1 = backend.prepare_linear(b.fc1_w, b.fc1_b, precision);
    k->fc2 = backend.prepare_linear(b.fc2_w, b.fc2_b, precision);
    blocks_.push_back(std::move(k));
  }
}

BackboneStage::~BackboneStage() = default;

PatchGrid BackboneStage::grid_for(int height, int width) const {
  const int p = arch_.patch;
  PIXOOD_CHECK(height >= p && width >= p, "input {}x{} (W x H) is smaller than one {}x{} patch", width, height, p, p);
  // The original DINOv2 asserts divisibility; DINOv3's patch conv floors the remainder away.
  PIXOOD_CHECK(arch_.family == Family::DINOv3 || (height % p == 0 && width % p == 0),
               "input {}x{} (W x H): DINOv2 needs both sides to be multiples of the patch size {}", width, height, p);
  return PatchGrid{height / p, width / p};
}

BackboneStage::SizeCache& BackboneStage::cache_for(int height, int width) {
  auto key = std::make_pair(height, width);
  auto it = caches_.find(key);
  if (it != caches_.end()) return *it->second;
  auto c = std::make_unique<SizeCache>();
  c->grid = grid_for(height, width);
  const int64_t P = c->grid.patches(), D = arch_.embed_dim, p = arch_.patch;
  c->tokens = arch_.prefix_tokens() + P;
  const auto N = static_cast<size_t>(c->tokens);
  c->patches.resize(static_cast<size_t>(P * 3 * p * p));
  if (arch_.family == Family::DINOv2) {
    c->pos_patch = interpolate_pos_embed(pos_embed_, arch_.pos_grid, c->grid.height, c->grid.width,
                                         arch_.pos_interp, arch_.interp_offset);
  } else {
    c->rope = make_rope_tables(c->grid.height, c->grid.width, arch_.head_dim(), arch_.rope_periods);
  }
  const size_t ffn_width = static_cast<size_t>(arch_.ffn_hidden) * (arch_.ffn == FfnKind::SwiGLU ? 2 : 1);
  c->x.resize(N * D);
  c->h.resize(N * D);
  c->qkv.resize(N * 3 * D);
  c->attn.resize(N * D);
  c->ffn.resize(N * ffn_width);
  if (arch_.ffn == FfnKind::SwiGLU) c->ffn_gated.resize(N * arch_.ffn_hidden);
  return *caches_.emplace(key, std::move(c)).first->second;
}

void BackboneStage::embed(const float* input, int height, int width, SizeCache& c) {
  const int p = arch_.patch, gw = c.grid.width;
  const int64_t D = arch_.embed_dim, P = c.grid.patches(), row = 3LL * p * p;
  // im2col in the conv weight's (channel, ky, kx) order; a DINOv3 remainder at the bottom/right is skipped.
#pragma omp parallel for schedule(static)
  for (int64_t t = 0; t < P; ++t) {
    const int py = static_cast<int>(t / gw), px = static_cast<int>(t % gw);
    float* dst = c.patches.data() + t * row;
    for (int ch = 0; ch < 3; ++ch) {
      for (int ky = 0; ky < p; ++ky) {
        const float* src = input + (static_cast<int64_t>(ch) * height + py * p + ky) * width + px * p;
        std::memcpy(dst + (ch * p + ky) * p, src, sizeof(float) * p);
      }
    }
  }
  const int64_t prefix = arch_.prefix_tokens();
  float* x = c.x.data();
  backend_.linear(*patch_embed_, c.patches.data(), P, x + prefix * D, Epilogue{});
  std::copy(cls_.begin(), cls_.end(), x);
  if (arch_.family == Family::DINOv2) {
    const float* pos = pos_embed_.data_as<float>();  // row 0: the cls position, never interpolated
    for (int64_t i = 0; i < D; ++i) x[i] += pos[i];
    float* patches = x + prefix * D;
    for (int64_t i = 0; i < P * D; ++i) patches[i] += c.pos_patch[static_cast<size_t>(i)];
  }
  // Registers come after the position add, so they carry none.
  std::copy(registers_.begin(), registers_.end(), x + D);
}

void BackboneStage::forward(const float* input, int height, int width, std::span<const int> taps, float* out,
                            TapLayout layout) {
  PIXOOD_CHECK(!taps.empty(), "no taps requested");
  int last = -1;
  for (int t : taps) {
    PIXOOD_CHECK(t >= 0 && t < arch_.depth, "tap {} is out of range: {} has blocks 0..{}", t, arch_.name,
                 arch_.depth - 1);
    last = std::max(last, t);
  }
  SizeCache& c = cache_for(height, width);
  embed(input, height, width, c);
  const int64_t N = c.tokens, D = arch_.embed_dim, P = c.grid.patches(), prefix = arch_.prefix_tokens();
  AttentionShape shape;
  shape.tokens = N;
  shape.heads = arch_.heads;
  shape.head_dim = arch_.head_dim();
  shape.precision = precision_;
  if (arch_.family == Family::DINOv3) {
    shape.rope_cos = c.rope.cos.data();
    shape.rope_sin = c.rope.sin.data();
    shape.prefix = prefix;
  }
  float* x = c.x.data();
  for (int i = 0; i <= last; ++i) {
    const Block& b = *blocks_[static_cast<size_t>(i)];
    backend_.layer_norm(x, N, D, b.norm1_w.data(), b.norm1_b.data(), arch_.ln_eps, c.h.data(), D);
    backend_.linear(*b.qkv, c.h.data(), N, c.qkv.data(), Epilogue{});
    backend_.attention(c.qkv.data(), shape, c.attn.data());
    backend_.linear(*b.proj, c.attn.data(), N, x, Epilogue{Epilogue::Kind::ScaledResidual, b.ls1.data()});
    backend_.layer_norm(x, N, D, b.norm2_w.data(), b.norm2_b.data(), arch_.ln_eps, c.h.data(), D);
    const float* hidden = c.ffn.data();
    if (arch_.ffn == FfnKind::Mlp) {
      backend_.linear(*b.fc1, c.h.data(), N, c.ffn.data(), Epilogue{Epilogue::Kind::Gelu});
    } else {
      backend_.linear(*b.fc1, c.h.data(), N, c.ffn.data(), Epilogue{});
      backend_.swiglu(c.ffn.data(), N, arch_.ffn_hidden, c.ffn_gated.data());
      hidden = c.ffn_gated.data();
    }
    backend_.linear(*b.fc2, hidden, N, x, Epilogue{Epilogue::Kind::ScaledResidual, b.ls2.data()});
    for (size_t l = 0; l < taps.size(); ++l) {
      if (taps[l] != i) continue;
      // LayerNorm is per token, so normalising only the patch tokens equals norm(whole sequence)[prefix:].
      const int64_t L = static_cast<int64_t>(taps.size());
      float* dst = layout == TapLayout::Stacked ? out + static_cast<int64_t>(l) * P * D : out + static_cast<int64_t>(l) * D;
      backend_.layer_norm(x + prefix * D, P, D, norm_w_.data(), norm_b_.data(), arch_.ln_eps, dst,
                          layout == TapLayout::Stacked ? D : L * D);
    }
  }
}

}  // namespace pixood
