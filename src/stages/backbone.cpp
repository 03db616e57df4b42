// The ViT forward: patch embedding (im2col + Linear), tokens [cls, registers, patches] with DINOv2 position
// embeddings or DINOv3 RoPE, pre-norm blocks with LayerScale residuals, and the final LayerNorm on each tap.
#include "stages/backbone.h"

#include <algorithm>

#include "backend/checks.h"
#include "core/check.h"
#include "stages/pos_embed.h"
#include "stages/rope.h"

namespace pixood {

namespace {

std::vector<float> vec(const Tensor& t) { return t.empty() ? std::vector<float>{} : t.to_f32_vector(); }

size_t floats(int64_t n) { return static_cast<size_t>(n) * sizeof(float); }

}  // namespace

std::unique_ptr<PreparedBackbone> prepare_backbone(Backend& backend, const BackboneWeights& w, Precision precision) {
  require_precision(backend, precision);
  auto m = std::make_unique<PreparedBackbone>();
  m->arch = w.arch;
  m->precision = precision;
  const ArchConfig& a = m->arch;
  const int64_t D = a.embed_dim, p = a.patch;
  size_t bytes = 0;
  auto constant = [&](const Tensor& t) {
    const std::vector<float> v = vec(t);
    bytes += floats(static_cast<int64_t>(v.size()));
    return v.empty() ? Buffer() : backend.constant(v);
  };
  m->patch_embed = backend.prepare_linear(w.patch_w.reshaped({D, 3 * p * p}), w.patch_b, precision);
  bytes += m->patch_embed->bytes;
  m->cls = constant(w.cls_token);
  m->registers = constant(w.registers);
  m->norm_w = constant(w.norm_w);
  m->norm_b = constant(w.norm_b);
  if (!w.pos_embed.empty()) {
    // An owning copy: a borrowed tensor would keep the whole checkpoint mapped.
    m->pos_embed = Tensor::from_f32(w.pos_embed.shape(), vec(w.pos_embed));
    m->pos_cls = backend.constant({m->pos_embed.data_as<float>(), static_cast<size_t>(D)});  // row 0: never resampled
    bytes += m->pos_embed.nbytes() + floats(D);
  }
  for (const BlockWeights& b : w.blocks) {
    PreparedBackbone::Block k;
    k.norm1_w = constant(b.norm1_w);
    k.norm1_b = constant(b.norm1_b);
    k.norm2_w = constant(b.norm2_w);
    k.norm2_b = constant(b.norm2_b);
    k.ls1 = constant(b.ls1);
    k.ls2 = constant(b.ls2);
    k.qkv = backend.prepare_linear(b.qkv_w, b.qkv_b, precision);
    k.proj = backend.prepare_linear(b.proj_w, b.proj_b, precision);
    k.fc1 = backend.prepare_linear(b.fc1_w, b.fc1_b, precision);
    k.fc2 = backend.prepare_linear(b.fc2_w, b.fc2_b, precision);
    bytes += k.qkv->bytes + k.proj->bytes + k.fc1->bytes + k.fc2->bytes;
    m->blocks.push_back(std::move(k));
  }
  m->bytes = bytes;
  return m;
}

BackbonePlan plan_backbone(Backend& backend, const PreparedBackbone& m, int height, int width) {
  const ArchConfig& a = m.arch;
  BackbonePlan c;
  c.height = height;
  c.width = width;
  c.grid = m.grid_for(height, width);
  const int64_t P = c.grid.patches(), D = a.embed_dim, p = a.patch;
  c.tokens = a.prefix_tokens() + P;
  const int64_t N = c.tokens;
  c.patches = backend.allocate(floats(P * 3 * p * p));
  if (a.family == Family::DINOv2) {
    c.pos_patch = backend.constant(
        interpolate_pos_embed(m.pos_embed, a.pos_grid, c.grid.height, c.grid.width, a.pos_interp, a.interp_offset));
  } else {
    const RopeTables rope = make_rope_tables(c.grid.height, c.grid.width, a.head_dim(), a.rope_periods);
    c.rope_cos = backend.constant(rope.cos);
    c.rope_sin = backend.constant(rope.sin);
  }
  const int64_t ffn_width = static_cast<int64_t>(a.ffn_hidden) * (a.ffn == FfnKind::SwiGLU ? 2 : 1);
  c.x = backend.allocate(floats(N * D));
  c.h = backend.allocate(floats(N * D));
  c.qkv = backend.allocate(floats(N * 3 * D));
  c.attn = backend.allocate(floats(N * D));
  c.ffn = backend.allocate(floats(N * ffn_width));
  if (a.ffn == FfnKind::SwiGLU) c.ffn_gated = backend.allocate(floats(N * a.ffn_hidden));
  return c;
}

void backbone_forward(Backend& backend, ExecContext& ctx, const PreparedBackbone& m, BackbonePlan& c, const float* input,
                      std::span<const int> taps, float* out, TapLayout layout) {
  const ArchConfig& a = m.arch;
  const int last = last_tap_block(a, taps);
  const int64_t rows = c.tokens, D = a.embed_dim, P = c.grid.patches(), prefix = a.prefix_tokens();
  const int64_t L = static_cast<int64_t>(taps.size());
  float* x = c.x.floats();
  backend.patch_embed(ctx, *m.patch_embed,
                      {.input = input, .height = c.height, .width = c.width, .patch = a.patch, .grid = c.grid,
                       .patches = c.patches.floats(), .tokens = x + prefix * D});
  backend.embed_tokens(ctx, {.x = x, .dim = D, .cls = m.cls.floats(), .pos_cls = m.pos_cls.floats(),
                             .registers = m.registers.floats(), .num_registers = a.registers,
                             .pos_patch = c.pos_patch.floats(), .patches = P});
  AttentionShape shape;
  shape.tokens = rows;
  shape.heads = a.heads;
  shape.head_dim = a.head_dim();
  shape.precision = m.precision;
  if (a.family == Family::DINOv3) {
    shape.rope_cos = c.rope_cos.floats();
    shape.rope_sin = c.rope_sin.floats();
    shape.prefix = prefix;
  }
  float* h = c.h.floats();
  for (int i = 0; i <= last; ++i) {
    const PreparedBackbone::Block& b = m.blocks[static_cast<size_t>(i)];
    backend.layer_norm(ctx, {.x = x, .rows = rows, .dim = D, .weight = b.norm1_w.floats(), .bias = b.norm1_b.floats(),
                             .eps = a.ln_eps, .y = h, .y_stride = D});
    backend.linear(ctx, *b.qkv, h, rows, c.qkv.floats(), Epilogue{});
    backend.attention(ctx, c.qkv.floats(), shape, c.attn.floats());
    backend.linear(ctx, *b.proj, c.attn.floats(), rows, x, Epilogue{Epilogue::Kind::ScaledResidual, b.ls1.floats()});
    backend.layer_norm(ctx, {.x = x, .rows = rows, .dim = D, .weight = b.norm2_w.floats(), .bias = b.norm2_b.floats(),
                             .eps = a.ln_eps, .y = h, .y_stride = D});
    const float* hidden = c.ffn.floats();
    if (a.ffn == FfnKind::Mlp) {
      backend.linear(ctx, *b.fc1, h, rows, c.ffn.floats(), Epilogue{Epilogue::Kind::Gelu});
    } else {
      backend.linear(ctx, *b.fc1, h, rows, c.ffn.floats(), Epilogue{});
      backend.swiglu(ctx, c.ffn.floats(), rows, a.ffn_hidden, c.ffn_gated.floats());
      hidden = c.ffn_gated.floats();
    }
    backend.linear(ctx, *b.fc2, hidden, rows, x, Epilogue{Epilogue::Kind::ScaledResidual, b.ls2.floats()});
    for (size_t l = 0; l < taps.size(); ++l) {
      if (taps[l] != i) continue;
      // LayerNorm is per token, so normalising only the patch tokens equals norm(whole sequence)[prefix:].
      float* dst = out + static_cast<int64_t>(l) * (layout == TapLayout::Stacked ? P * D : D);
      backend.layer_norm(ctx, {.x = x + prefix * D, .rows = P, .dim = D, .weight = m.norm_w.floats(),
                               .bias = m.norm_b.floats(), .eps = a.ln_eps, .y = dst,
                               .y_stride = layout == TapLayout::Stacked ? D : L * D});
    }
  }
}

// One size's plan for BackboneStage: the backbone's buffers, its context, and (device backends) the host ↔ device
// staging of the input and the features.
struct BackboneStage::Plan {
  BackbonePlan backbone;
  std::unique_ptr<ExecContext> ctx;
  Buffer input, features;  // device backends only
  size_t features_floats = 0;
  size_t bytes() const { return backbone.bytes() + input.bytes() + features.bytes(); }
};

BackboneStage::BackboneStage(const BackboneWeights& weights, std::shared_ptr<Backend> backend, Precision precision,
                             PlanLimits limits)
    : backend_(std::move(backend)),
      model_(prepare_backbone(*backend_, weights, precision)),
      plans_(limits.max_plans, plan_byte_budget(limits.max_bytes, model_->bytes)) {}

BackboneStage::~BackboneStage() = default;

void BackboneStage::forward(const float* input, int height, int width, std::span<const int> taps, float* out,
                            TapLayout layout) {
  Plan& p = plans_.get({height, width}, [&] {
    auto plan = std::make_unique<Plan>();
    plan->backbone = plan_backbone(*backend_, *model_, height, width);
    plan->ctx = backend_->create_context();
    return plan;
  });
  const size_t n_in = 3 * static_cast<size_t>(height) * static_cast<size_t>(width);
  const size_t n_out = taps.size() * static_cast<size_t>(p.backbone.grid.patches()) * static_cast<size_t>(arch().embed_dim);
  if (backend_->host_memory()) {
    backend_->run_backbone(*p.ctx, *model_, p.backbone, input, taps, out, layout);
    return;
  }
  if (p.input.empty()) p.input = backend_->allocate(n_in * sizeof(float));
  if (p.features_floats < n_out) {
    p.features = backend_->allocate(n_out * sizeof(float));
    p.features_floats = n_out;
  }
  backend_->upload(p.input, 0, input, n_in * sizeof(float));
  backend_->run_backbone(*p.ctx, *model_, p.backbone, p.input.floats(), taps, p.features.floats(), layout);
  backend_->download(out, p.features, 0, n_out * sizeof(float));
}

}  // namespace pixood
