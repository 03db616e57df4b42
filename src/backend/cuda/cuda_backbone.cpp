// The fused ViT forward on the GPU. Per block: LayerNorm (fp32 stats) → h in the operand type; qkv GEMM (bias
// fused) → flash attention → proj GEMM with the LayerScale residual fused (β = 1, γ folded into the weights);
// LayerNorm → fc1 GEMM (bias fused) → exact GELU in place or SwiGLU → fc2 GEMM with the residual fused. The
// residual stream x stays fp32 in every precision. One frame per plan (the launchers take several: `frames` 1).
#include "backend/cuda/cuda_backbone.h"

#include <algorithm>

#include "backend/cuda/cudnn_attention.h"
#include "backend/cuda/gemm.h"
#include "backend/cuda/kernels.h"
#include "core/check.h"

namespace pixood::cuda {

namespace {

const CudaLinear& lin(const std::unique_ptr<PreparedLinear>& l) {
  return backend_cast<const CudaLinear>(*l, "cuda", "a linear layer");
}

}  // namespace

void fused_backbone(CudaContext& c, const PreparedBackbone& m, BackbonePlan& plan, const float* input,
                    std::span<const int> taps, float* out, TapLayout layout) {
  const ArchConfig& a = m.arch;
  const int last = last_tap_block(a, taps);
  PIXOOD_CHECK(a.head_dim() <= max_attention_head_dim() && (a.family != Family::DINOv3 || a.head_dim() % 2 == 0),
               "CUDA attention: head dimension {} is not supported (at most {})", a.head_dim(),
               max_attention_head_dim());
  if (c.skip()) return;
  const DType t = dtype_of(m.precision);
  const cudaStream_t s = c.stream();
  const int64_t N = plan.tokens, D = a.embed_dim, P = plan.grid.patches(), prefix = a.prefix_tokens();
  const int64_t rows = N;
  float* x = plan.x.floats();

  // Patch embedding: im2col in the operand type, one GEMM over the patches into an fp32 staging (h is free until
  // the first block), then the tokens with their positions.
  const CudaLinear& embed = lin(m.patch_embed);
  PIXOOD_CHECK(embed.a_pitch * static_cast<int64_t>(dtype_bytes(t)) <= embed.in_features * 4,
               "CUDA backbone: patch rows padded to {} elements do not fit the plan's buffer", embed.a_pitch);
  im2col(s, input, plan.height, plan.width, a.patch, plan.grid.height, plan.grid.width, 1, plan.patches.data(), t,
         embed.a_pitch);
  float* patch_tokens = plan.h.floats();
  gemm(c, embed, plan.patches.data(), P, patch_tokens, DType::F32);
  embed_tokens(s, x, D, m.cls.floats(), m.pos_cls.floats(), m.registers.floats(), a.registers, plan.pos_patch.floats(),
               P, 1, N, patch_tokens);

  LayerNormArgs ln;
  ln.x = x;
  ln.rows = rows;
  ln.dim = D;
  ln.eps = a.ln_eps;
  ln.y = plan.h.data();
  ln.yt = t;
  ln.y_stride = D;
  AttentionArgs at;
  at.qkv = plan.qkv.data();
  at.out = plan.attn.data();
  at.t = t;
  at.tokens = N;
  at.heads = a.heads;
  at.head_dim = a.head_dim();
  at.frames = 1;
  if (a.family == Family::DINOv3) {
    at.rope_cos = plan.rope_cos.floats();
    at.rope_sin = plan.rope_sin.floats();
    at.prefix = prefix;
  }
  const int64_t L = static_cast<int64_t>(taps.size());
  for (int i = 0; i <= last; ++i) {
    const PreparedBackbone::Block& b = m.blocks[static_cast<size_t>(i)];
    for (const auto* layer : {&b.qkv, &b.proj, &b.fc1, &b.fc2})  // the plan's activations are unpadded
      PIXOOD_CHECK(lin(*layer).a_pitch == lin(*layer).in_features,
                   "CUDA backbone: block {} has a layer of {} inputs, not a multiple of 8", i, lin(*layer).in_features);
    ln.weight = b.norm1_w.floats();
    ln.bias = b.norm1_b.floats();
    layer_norm(s, ln);
    gemm(c, lin(b.qkv), plan.h.data(), rows, plan.qkv.data(), t);
    if (plan.attention == AttentionKernel::Cudnn) cudnn_attention(c, at); else attention(s, at);
    gemm(c, lin(b.proj), plan.attn.data(), rows, x, DType::F32, b.ls1.floats());
    ln.weight = b.norm2_w.floats();
    ln.bias = b.norm2_b.floats();
    layer_norm(s, ln);
    gemm(c, lin(b.fc1), plan.h.data(), rows, plan.ffn.data(), t);
    const void* hidden = plan.ffn.data();
    if (a.ffn == FfnKind::Mlp) {
      gelu_inplace(s, plan.ffn.data(), t, rows * a.ffn_hidden);
    } else {
      swiglu(s, plan.ffn.data(), t, rows, a.ffn_hidden, plan.ffn_gated.data());
      hidden = plan.ffn_gated.data();
    }
    gemm(c, lin(b.fc2), hidden, rows, x, DType::F32, b.ls2.floats());
    for (int64_t l = 0; l < L; ++l) {
      if (taps[static_cast<size_t>(l)] != i) continue;
      // The final norm on the patch tokens only, straight into the features.
      LayerNormArgs tn;
      tn.x = x + prefix * D;
      tn.rows = P;
      tn.dim = D;
      tn.weight = m.norm_w.floats();
      tn.bias = m.norm_b.floats();
      tn.eps = a.ln_eps;
      tn.y = out + (layout == TapLayout::Stacked ? l * P * D : l * D);
      tn.yt = DType::F32;
      tn.y_stride = layout == TapLayout::Stacked ? D : L * D;
      layer_norm(s, tn);
    }
  }
}

}  // namespace pixood::cuda
