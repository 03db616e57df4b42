// The backbone + head graph. Arithmetic as the CPU backend's stages do it (stages/backbone.cpp, decoder.cpp,
// prototypes.cpp); where the ONNX form differs (LayerScale folded into proj/fc2, distances in the MatMul form)
// the difference is a float rounding, not a different function.
#include "export/head_graph.h"

#include <cfloat>
#include <cmath>
#include <numbers>

#include "backend/resample.h"
#include "core/check.h"
#include "stages/pos_embed.h"
#include "stages/rope.h"

namespace pixood::onnx_export {

namespace {

std::vector<float> values(const Tensor& t) { return t.empty() ? std::vector<float>{} : t.to_f32_vector(); }

// W [out, in] → Wᵀ [in, out], each output column scaled by gamma[o] when given (LayerScale folded).
std::vector<float> transposed(const Tensor& w, const std::vector<float>& gamma = {}) {
  const int64_t out = w.dim(0), in = w.dim(1);
  const std::vector<float> v = values(w);
  std::vector<float> t(static_cast<size_t>(out * in));
  for (int64_t o = 0; o < out; ++o) {
    const float g = gamma.empty() ? 1.0f : gamma[static_cast<size_t>(o)];
    for (int64_t i = 0; i < in; ++i) t[static_cast<size_t>(i * out + o)] = g * v[static_cast<size_t>(o * in + i)];
  }
  return t;
}

class HeadBuilder {
 public:
  HeadBuilder(GraphBuilder& b, bool fp16) : b_(b), wt_(fp16 ? Elem::F16 : Elem::F32) {}

  // y = x·Wᵀ + b (× gamma per output when given), in the GEMM precision; x is cast to it first.
  std::string linear(const std::string& x, const Tensor& w, const Tensor& bias, const std::string& name,
                     const std::vector<float>& gamma = {}) {
    const int64_t out = w.dim(0), in = w.dim(1);
    std::string y = b_.matmul(b_.cast(x, wt_), b_.constant(name + ".weight", transposed(w, gamma), {in, out}, wt_),
                              name + ".mm");
    if (!bias.empty()) {
      std::vector<float> bv = values(bias);
      if (!gamma.empty())
        for (size_t o = 0; o < bv.size(); ++o) bv[o] *= gamma[o];
      y = b_.add(y, b_.constant(name + ".bias", bv, {out}, wt_), name);
    }
    return y;
  }

  // Exact-erf GELU: 0.5 x (1 + erf(x / √2)), in x's precision.
  std::string gelu(const std::string& x, const std::string& name) {
    const Elem t = b_.type_of(x);
    const std::string e = b_.node("Erf", {b_.mul(x, b_.scalar("inv_sqrt2", static_cast<float>(1.0 / std::numbers::sqrt2), t))}, {}, name + ".erf");
    const std::string half_x = b_.mul(x, b_.scalar("half", 0.5f, t));
    return b_.mul(half_x, b_.add(e, b_.scalar("one", 1.0f, t)), name);
  }

  // LayerNormalization (opset 17) in float32 whatever the graph's precision.
  std::string layer_norm(const std::string& x, const Tensor& w, const Tensor& bias, float eps, int64_t dim,
                         const std::string& name) {
    return b_.node("LayerNormalization",
                   {b_.cast(x, Elem::F32), b_.constant(name + ".weight", values(w), {dim}),
                    b_.constant(name + ".bias", values(bias), {dim})},
                   {{"axis", int64_t{-1}}, {"epsilon", eps}}, name);
  }

  GraphBuilder& b() { return b_; }
  Elem wt() const { return wt_; }

 private:
  GraphBuilder& b_;
  Elem wt_;
};

// rotate-half RoPE on [1, H, N, d]: x·cos + [−x₂, x₁]·sin with cos/sin [N, d] (prefix rows 1 / 0).
std::string rope(GraphBuilder& b, const std::string& x, const std::string& cos, const std::string& sin, int d,
                 const std::string& name) {
  const std::string x1 = b.slice(x, 3, 0, d / 2, name + ".x1"), x2 = b.slice(x, 3, d / 2, d, name + ".x2");
  const std::string rot = b.node("Concat", {b.node("Neg", {x2}, {}, name + ".neg"), x1}, {{"axis", int64_t{3}}}, name + ".rot");
  return b.add(b.mul(x, cos, name + ".cos"), b.mul(rot, sin, name + ".sin"), name);
}

}  // namespace

HeadGraphValues add_head_graph(GraphBuilder& gb, const std::string& image, const BackboneWeights& w,
                               const PixoodFile& m, const HeadGraphSpec& spec) {
  const ArchConfig& a = w.arch;
  const int p = a.patch;
  PIXOOD_CHECK(spec.input_h % p == 0 && spec.input_w % p == 0 && spec.input_h >= p && spec.input_w >= p,
               "export: network input {}x{} (W x H) is not a multiple of the patch size {}", spec.input_w,
               spec.input_h, p);
  HeadBuilder hb(gb, spec.fp16);
  GraphBuilder& b = gb;
  HeadGraphValues r;
  r.grid_h = spec.input_h / p;
  r.grid_w = spec.input_w / p;
  const int64_t D = a.embed_dim, P = static_cast<int64_t>(r.grid_h) * r.grid_w, prefix = a.prefix_tokens();
  const int64_t N = prefix + P, H = a.heads, hd = a.head_dim();

  // Patch embedding: a p×p / stride p convolution, then [1, P, D] tokens.
  std::string x = b.node("Conv",
                         {b.cast(image, hb.wt()), b.constant("patch_embed.weight", values(w.patch_w), {D, 3, p, p}, hb.wt()),
                          b.constant("patch_embed.bias", values(w.patch_b), {D}, hb.wt())},
                         {{"kernel_shape", std::vector<int64_t>{p, p}}, {"strides", std::vector<int64_t>{p, p}}},
                         "patch_embed");
  x = b.transpose(b.reshape(b.cast(x, Elem::F32), {1, D, P}), {0, 2, 1}, "patch_tokens");
  std::vector<float> cls = values(w.cls_token);
  if (a.family == Family::DINOv2) {
    // Position embeddings resampled for this grid at export time (the checkpoint layout's own rule).
    const std::vector<float> pos = interpolate_pos_embed(Tensor::from_f32(w.pos_embed.shape(), values(w.pos_embed)),
                                                         a.pos_grid, r.grid_h, r.grid_w, a.pos_interp, a.interp_offset);
    x = b.add(x, b.constant("pos_embed.patches", pos, {1, P, D}), "patch_tokens_pos");
    const float* pos0 = w.pos_embed.as_f32().data_as<float>();
    for (int64_t i = 0; i < D; ++i) cls[static_cast<size_t>(i)] += pos0[i];
  }
  std::vector<std::string> parts{b.constant("cls_token", cls, {1, 1, D})};
  if (a.registers > 0) parts.push_back(b.constant("registers", values(w.registers), {1, a.registers, D}));
  parts.push_back(x);
  x = b.node("Concat", parts, {{"axis", int64_t{1}}}, "tokens");  // [1, N, D] f32

  std::string cos, sin;
  if (a.family == Family::DINOv3) {
    const RopeTables t = make_rope_tables(r.grid_h, r.grid_w, static_cast<int>(hd), a.rope_periods);
    std::vector<float> c(static_cast<size_t>(N * hd), 1.0f), s(static_cast<size_t>(N * hd), 0.0f);
    std::copy(t.cos.begin(), t.cos.end(), c.begin() + prefix * hd);
    std::copy(t.sin.begin(), t.sin.end(), s.begin() + prefix * hd);
    cos = b.constant("rope.cos", c, {N, hd});
    sin = b.constant("rope.sin", s, {N, hd});
  }

  const std::vector<int>& taps = m.backbone.taps;
  int last = 0;
  for (int t : taps) {
    PIXOOD_CHECK(t >= 0 && t < a.depth, "export: tap {} is out of range for a {}-block backbone", t, a.depth);
    last = std::max(last, t);
  }
  std::vector<std::string> tapped(taps.size());
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(hd)));
  for (int i = 0; i <= last; ++i) {
    const BlockWeights& k = w.blocks[static_cast<size_t>(i)];
    const std::string n = "blocks." + std::to_string(i);
    // Attention: qkv in one GEMM, scores and softmax in fp32, explicit MatMul → Softmax → MatMul.
    std::string h = hb.layer_norm(x, k.norm1_w, k.norm1_b, a.ln_eps, D, n + ".norm1");
    std::string qkv = hb.linear(h, k.qkv_w, k.qkv_b, n + ".attn.qkv");
    qkv = b.transpose(b.reshape(qkv, {1, N, 3, H, hd}), {2, 0, 3, 1, 4}, n + ".attn.qkv_heads");  // [3, 1, H, N, d]
    std::string q = b.node("Gather", {qkv, b.constant_i64("index", {0}, {})}, {{"axis", int64_t{0}}}, n + ".attn.q");
    std::string kk = b.node("Gather", {qkv, b.constant_i64("index", {1}, {})}, {{"axis", int64_t{0}}}, n + ".attn.k");
    std::string v = b.node("Gather", {qkv, b.constant_i64("index", {2}, {})}, {{"axis", int64_t{0}}}, n + ".attn.v");
    q = b.cast(q, Elem::F32);
    kk = b.cast(kk, Elem::F32);
    if (!cos.empty()) {
      q = rope(b, q, cos, sin, static_cast<int>(hd), n + ".attn.q_rope");
      kk = rope(b, kk, cos, sin, static_cast<int>(hd), n + ".attn.k_rope");
    }
    std::string s = b.matmul(q, b.transpose(kk, {0, 1, 3, 2}), n + ".attn.scores");
    s = b.mul(s, b.scalar("attn_scale", scale), n + ".attn.scaled");
    s = b.node("Softmax", {s}, {{"axis", int64_t{-1}}}, n + ".attn.softmax");
    std::string o = b.matmul(b.cast(s, hb.wt()), v, n + ".attn.context");  // [1, H, N, d]
    o = b.reshape(b.transpose(o, {0, 2, 1, 3}), {1, N, D}, n + ".attn.merged");
    o = hb.linear(o, k.proj_w, k.proj_b, n + ".attn.proj", values(k.ls1));
    x = b.add(x, b.cast(o, Elem::F32), n + ".resid1");
    // FFN.
    h = hb.layer_norm(x, k.norm2_w, k.norm2_b, a.ln_eps, D, n + ".norm2");
    std::string f = hb.linear(h, k.fc1_w, k.fc1_b, n + ".mlp.fc1");
    if (a.ffn == FfnKind::Mlp) {
      f = hb.gelu(f, n + ".mlp.gelu");
    } else {
      const std::vector<std::string> ab =
          b.node_n("Split", {f}, 2, {{"axis", int64_t{-1}}}, n + ".mlp.gate");  // equal halves [1, N, H]
      f = b.mul(b.mul(ab[0], b.node("Sigmoid", {ab[0]})), ab[1], n + ".mlp.swiglu");
    }
    f = hb.linear(f, k.fc2_w, k.fc2_b, n + ".mlp.fc2", values(k.ls2));
    x = b.add(x, b.cast(f, Elem::F32), n + ".resid2");
    for (size_t l = 0; l < taps.size(); ++l) {
      if (taps[l] != i) continue;
      // Final LayerNorm on the patch tokens only (per token, so equal to norm(all)[prefix:]).
      tapped[l] = hb.layer_norm(b.slice(x, 1, prefix, N), w.norm_w, w.norm_b, a.ln_eps, D,
                                "taps." + std::to_string(l) + ".norm");
    }
  }
  const int64_t L = static_cast<int64_t>(taps.size());
  std::string features = tapped.size() == 1 ? tapped[0] : b.node("Concat", tapped, {{"axis", int64_t{-1}}}, "features");
  features = b.reshape(features, {P, L * D}, "features_2d");  // [P, L·D] f32

  // Decoder MLP.
  std::string logits = features;
  for (size_t i = 0; i < m.decoder.size(); ++i) {
    const DecoderLayer& d = m.decoder[i];
    logits = hb.linear(logits, d.weight, d.bias, "decoder." + std::to_string(i));
    if (d.gelu) logits = hb.gelu(logits, "decoder." + std::to_string(i) + ".gelu");
  }
  logits = b.cast(logits, Elem::F32);
  const int64_t C = static_cast<int64_t>(m.prototypes.size());
  std::string e = b.reshape(tapped.back(), {P, D}, "last_tap");

  // eval_scale_factor: bilinear (align_corners=False) upsampling of the last tap and the logits by f.
  const int f = m.eval_scale_factor;
  r.head_h = f > 1 ? scaled_size(r.grid_h, f) : r.grid_h;
  r.head_w = f > 1 ? scaled_size(r.grid_w, f) : r.grid_w;
  const int64_t Ph = static_cast<int64_t>(r.head_h) * r.head_w;
  if (f > 1) {
    const std::string scales = b.constant("head_scales", {1.0f, 1.0f, static_cast<float>(f), static_cast<float>(f)}, {4});
    auto up = [&](const std::string& v, int64_t ch, const std::string& name) {
      const std::string planes = b.transpose(b.reshape(v, {1, r.grid_h, r.grid_w, ch}), {0, 3, 1, 2});
      const std::string u = b.node("Resize", {planes, "", scales},
                                   {{"mode", std::string("linear")},
                                    {"coordinate_transformation_mode", std::string("half_pixel")}},
                                   name + ".up");
      return b.reshape(b.transpose(u, {0, 2, 3, 1}), {Ph, ch}, name + ".head");
    };
    e = up(e, D, "last_tap");
    logits = up(logits, C, "logits");
  }
  r.logits = b.node("Identity", {logits}, {}, "", "logits");

  // Distances: min_k ‖e − μ_ck‖² = ‖e‖² + min_k (‖μ_ck‖² − 2 e·μ_ck), one MatMul + ReduceMin per class, in fp32.
  std::vector<std::string> per_class;
  for (int64_t c = 0; c < C; ++c) {
    const Tensor mu = m.prototypes[static_cast<size_t>(c)].as_f32();
    const int64_t K = mu.dim(0);
    const float* v = mu.data_as<float>();
    std::vector<float> mt(static_cast<size_t>(D * K)), norms(static_cast<size_t>(K));
    for (int64_t j = 0; j < K; ++j) {
      double n2 = 0;
      for (int64_t i = 0; i < D; ++i) {
        const float x_ji = v[j * D + i];
        mt[static_cast<size_t>(i * K + j)] = -2.0f * x_ji;
        n2 += static_cast<double>(x_ji) * x_ji;
      }
      norms[static_cast<size_t>(j)] = static_cast<float>(n2);
    }
    const std::string name = "prototypes." + std::to_string(c);
    const std::string t = b.add(b.matmul(e, b.constant(name + ".m2t", mt, {D, K})), b.constant(name + ".norm2", norms, {K}));
    per_class.push_back(b.node("ReduceMin", {t}, {{"axes", std::vector<int64_t>{1}}, {"keepdims", int64_t{1}}}, name + ".min"));
  }
  std::string d2 = per_class.size() == 1 ? per_class[0] : b.node("Concat", per_class, {{"axis", int64_t{1}}}, "proto_min");
  const std::string e2 = b.node("ReduceSumSquare", {e}, {{"axes", std::vector<int64_t>{1}}, {"keepdims", int64_t{1}}}, "feature_norm2");
  d2 = b.node("Max", {b.add(d2, e2), b.scalar("zero", 0.0f)}, {}, "", "distances");  // clamped at 0 as the CPU does
  r.distances = d2;
  return r;
}

}  // namespace pixood::onnx_export
