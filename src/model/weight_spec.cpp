// Weight specs per layout: expected names and shapes, Hugging Face name generations, mapping to BackboneWeights.
#include "model/weight_spec.h"

#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <set>

#include "core/check.h"

namespace pixood {

std::string_view layout_name(CheckpointLayout layout) {
  return layout == CheckpointLayout::Original ? "original torch-hub" : "Hugging Face";
}

namespace {

bool has(const TensorMap& t, const std::string& k) { return t.count(k) != 0; }

std::string hf_block_prefix(const ArchConfig& arch, int i) {
  return arch.family == Family::DINOv2 ? fmt::format("encoder.layer.{}.", i) : fmt::format("model.layer.{}.", i);
}

// Older Hugging Face releases (the files on the hub) used other names; transformers 5 renames them on load
// (conversion_mapping.py). We do the same, so one spec covers both generations.
TensorMap normalize_hf_names(const TensorMap& in, const std::string& file) {
  TensorMap out;
  auto replace = [](std::string s, const std::string& from, const std::string& to) {
    const size_t pos = s.find(from);
    if (pos != std::string::npos) s.replace(pos, from.size(), to);
    return s;
  };
  for (const auto& [name, t] : in) {
    std::string n = name;
    n = replace(n, "attention.attention.query", "attention.q_proj");
    n = replace(n, "attention.attention.key", "attention.k_proj");
    n = replace(n, "attention.attention.value", "attention.v_proj");
    n = replace(n, "attention.output.dense", "attention.o_proj");
    n = replace(n, "mlp.weights_out", "mlp.down_proj");
    if (n.rfind("layer.", 0) == 0) n = "model." + n;  // DINOv3: "layer.i." -> "model.layer.i."
    const size_t w_in = n.find("mlp.weights_in.");
    if (w_in != std::string::npos) {  // fused SwiGLU input: first half gate, second half up
      const std::string base = n.substr(0, w_in) + "mlp.";
      const std::string suffix = n.substr(w_in + std::strlen("mlp.weights_in."));
      PIXOOD_CHECK(t.rank() >= 1 && t.dim(0) % 2 == 0, "{}: '{}' has shape {}: the fused SwiGLU input needs an even "
                   "number of rows (gate | up)", file, name, shape_str(t.shape()));
      const int64_t rows = t.dim(0) / 2;
      out[base + "gate_proj." + suffix] = t.slice_rows(0, rows);
      out[base + "up_proj." + suffix] = t.slice_rows(rows, t.dim(0));
      continue;
    }
    out[n] = t;
  }
  return out;
}

int count_blocks(const TensorMap& t, const std::string& prefix, const std::string& file) {
  int depth = 0;
  while (depth <= kMaxDepth && has(t, fmt::format("{}{}.norm1.weight", prefix, depth))) ++depth;
  PIXOOD_CHECK(depth > 0, "{}: no transformer blocks found (expected '{}0.norm1.weight')", file, prefix);
  PIXOOD_CHECK(depth <= kMaxDepth, "{}: more than {} transformer blocks ('{}{}.norm1.weight')", file, kMaxDepth, prefix,
               kMaxDepth);
  return depth;
}

// The tensor `key` with `rank` dimensions (what a shape is read from), else an error naming the key and the shape
// found: a rank-0 tensor has no width to read.
const Tensor& ranked(const TensorMap& m, const std::string& key, int rank, const char* layout, const std::string& file) {
  const auto it = m.find(key);
  PIXOOD_CHECK(it != m.end(), "{}: missing key '{}'", file, key);
  PIXOOD_CHECK(it->second.rank() == rank, "{}: '{}' has shape {}, expected {}", file, key,
               shape_str(it->second.shape()), layout);
  return it->second;
}

// Dimension i of `t` as an int, refused outside 0..max (a dimension of 2^40 with another of 0 holds no bytes, so
// the file's size does not bound it).
int dim_within(const Tensor& t, int i, int64_t max, const std::string& key, const char* what, const std::string& file) {
  const int64_t v = t.dim(i);
  PIXOOD_CHECK(v >= 0 && v <= max, "{}: '{}' has shape {}: its {} {} is outside 0..{}", file, key, shape_str(t.shape()),
               what, v, max);
  return static_cast<int>(v);
}

}  // namespace

DetectedShape detect_shape(const TensorMap& in, const std::string& file) {
  DetectedShape s;
  const bool original = has(in, "cls_token") && has(in, "patch_embed.proj.weight");
  const bool hf = has(in, "embeddings.cls_token");
  PIXOOD_CHECK(original || hf,
               "{}: not a DINOv2/DINOv3 backbone: neither 'cls_token' + 'patch_embed.proj.weight' (original layout) "
               "nor 'embeddings.cls_token' (Hugging Face layout) is present",
               file);
  s.layout = original ? CheckpointLayout::Original : CheckpointLayout::HuggingFace;
  const TensorMap t = original ? TensorMap{} : normalize_hf_names(in, file);
  const TensorMap& m = original ? in : t;
  std::string block, fc1, patch, cls, regs;
  if (original) {
    s.family = has(m, "pos_embed") ? Family::DINOv2 : Family::DINOv3;
    block = "blocks.";
    patch = "patch_embed.proj.weight";
    cls = "cls_token";
    regs = s.family == Family::DINOv2 ? "register_tokens" : "storage_tokens";
    s.has_rope_periods = has(m, "rope_embed.periods");
  } else {
    s.family = has(m, "embeddings.position_embeddings") ? Family::DINOv2 : Family::DINOv3;
    block = s.family == Family::DINOv2 ? "encoder.layer." : "model.layer.";
    patch = s.family == Family::DINOv2 ? "embeddings.patch_embeddings.projection.weight"
                                       : "embeddings.patch_embeddings.weight";
    cls = "embeddings.cls_token";
    regs = "embeddings.register_tokens";
  }
  s.depth = count_blocks(m, block, file);
  s.embed_dim = dim_within(ranked(m, cls, 3, "[1, 1, D]", file), 2, kMaxEmbedDim, cls, "width D", file);
  const Tensor& pw = ranked(m, patch, 4, "[D, 3, p, p]", file);
  PIXOOD_CHECK(pw.dim(2) == pw.dim(3), "{}: '{}' has shape {}, expected [D, 3, p, p]", file, patch,
               shape_str(pw.shape()));
  s.patch = dim_within(pw, 2, kMaxPatch, patch, "patch size", file);
  s.registers = has(m, regs) ? dim_within(ranked(m, regs, 3, "[1, R, D]", file), 1, kMaxRegisters, regs,
                                          "register count", file)
                             : 0;
  if (s.has_rope_periods) {
    const Tensor& p = ranked(m, "rope_embed.periods", 1, "[head width / 4]", file);
    s.rope_periods = dim_within(p, 0, kMaxEmbedDim / 4, "rope_embed.periods", "length", file);
  }
  const std::string b0 = block + "0.";
  const std::vector<std::pair<std::string, FfnKind>> ffn_keys = {
      {"mlp.fc1.weight", FfnKind::Mlp},  {"mlp.up_proj.weight", FfnKind::Mlp},
      {"mlp.w12.weight", FfnKind::SwiGLU}, {"mlp.w1.weight", FfnKind::SwiGLU}, {"mlp.gate_proj.weight", FfnKind::SwiGLU}};
  bool found = false;
  for (const auto& [key, kind] : ffn_keys) {
    if (!has(m, b0 + key)) continue;
    // HF DINOv3's plain MLP is named up/down; a gate marks SwiGLU.
    if (key == "mlp.up_proj.weight" && has(m, b0 + "mlp.gate_proj.weight")) continue;
    s.ffn = kind;
    const bool fused = key == "mlp.w12.weight";
    const int rows = dim_within(ranked(m, b0 + key, 2, "[hidden, D]", file), 0, (fused ? 2 : 1) * int64_t{kMaxFfnHidden},
                                b0 + key, "hidden width", file);
    s.ffn_hidden = fused ? rows / 2 : rows;
    found = true;
    break;
  }
  PIXOOD_CHECK(found, "{}: block 0 has no MLP weights (looked for {}fc1 / up_proj / w12 / w1 / gate_proj)", file, b0);
  if (s.family == Family::DINOv2) {
    const std::string pos = original ? "pos_embed" : "embeddings.position_embeddings";
    const Tensor& pt = ranked(m, pos, 3, "[1, 1 + G*G, D]", file);
    const int64_t n = dim_within(pt, 1, int64_t{kMaxPosGrid} * kMaxPosGrid + 1, pos, "position count", file) - 1;
    const int64_t g = static_cast<int64_t>(std::llround(std::sqrt(static_cast<double>(std::max<int64_t>(n, 0)))));
    PIXOOD_CHECK(g * g == n && g > 0, "{}: '{}' has shape {}: {} grid positions after the cls token, not a square grid",
                 file, pos, shape_str(pt.shape()), n);
    s.pos_grid = static_cast<int>(g);
  }
  return s;
}

std::vector<WeightSpecEntry> weight_spec(const ArchConfig& a, CheckpointLayout layout) {
  const int64_t D = a.embed_dim, H = a.ffn_hidden, R = a.registers, p = a.patch;
  const int64_t G2 = static_cast<int64_t>(a.pos_grid) * a.pos_grid;
  std::vector<WeightSpecEntry> v;
  auto add = [&](std::string name, Shape shape, bool optional = false) {
    v.push_back({std::move(name), std::move(shape), optional});
  };
  const bool v2 = a.family == Family::DINOv2;
  if (layout == CheckpointLayout::Original) {
    add("cls_token", {1, 1, D});
    add("mask_token", {1, D});
    add("patch_embed.proj.weight", {D, 3, p, p});
    add("patch_embed.proj.bias", {D});
    if (v2) {
      add("pos_embed", {1, 1 + G2, D});
      if (R) add("register_tokens", {1, R, D});
    } else {
      if (R) add("storage_tokens", {1, R, D});
      add("rope_embed.periods", {a.head_dim() / 4}, true);
      // Present only in the variants with separate cls norms; they never touch patch tokens.
      add("cls_norm.weight", {D}, true);
      add("cls_norm.bias", {D}, true);
      add("local_cls_norm.weight", {D}, true);
      add("local_cls_norm.bias", {D}, true);
    }
    for (int i = 0; i < a.depth; ++i) {
      const std::string b = fmt::format("blocks.{}.", i);
      for (const char* n : {"norm1.weight", "norm1.bias", "norm2.weight", "norm2.bias", "attn.proj.bias"}) add(b + n, {D});
      add(b + "attn.qkv.weight", {3 * D, D});
      add(b + "attn.qkv.bias", {3 * D});
      if (!v2) add(b + "attn.qkv.bias_mask", {3 * D}, true);
      add(b + "attn.proj.weight", {D, D});
      add(b + "ls1.gamma", {D});
      add(b + "ls2.gamma", {D});
      if (a.ffn == FfnKind::Mlp) {
        add(b + "mlp.fc1.weight", {H, D});
        add(b + "mlp.fc1.bias", {H});
        add(b + "mlp.fc2.weight", {D, H});
        add(b + "mlp.fc2.bias", {D});
      } else if (v2) {
        add(b + "mlp.w12.weight", {2 * H, D});
        add(b + "mlp.w12.bias", {2 * H});
        add(b + "mlp.w3.weight", {D, H});
        add(b + "mlp.w3.bias", {D});
      } else {
        for (const char* n : {"mlp.w1.", "mlp.w2."}) {
          add(b + n + "weight", {H, D});
          add(b + n + "bias", {H});
        }
        add(b + "mlp.w3.weight", {D, H});
        add(b + "mlp.w3.bias", {D});
      }
    }
    add("norm.weight", {D});
    add("norm.bias", {D});
    return v;
  }
  add("embeddings.cls_token", {1, 1, D});
  add("embeddings.mask_token", v2 ? Shape{1, D} : Shape{1, 1, D});
  if (R) add("embeddings.register_tokens", {1, R, D});
  if (v2) {
    add("embeddings.position_embeddings", {1, 1 + G2, D});
    add("embeddings.patch_embeddings.projection.weight", {D, 3, p, p});
    add("embeddings.patch_embeddings.projection.bias", {D});
  } else {
    add("embeddings.patch_embeddings.weight", {D, 3, p, p});
    add("embeddings.patch_embeddings.bias", {D});
  }
  for (int i = 0; i < a.depth; ++i) {
    const std::string b = hf_block_prefix(a, i);
    for (const char* n : {"norm1.weight", "norm1.bias", "norm2.weight", "norm2.bias", "layer_scale1.lambda1",
                          "layer_scale2.lambda1", "attention.q_proj.bias", "attention.v_proj.bias",
                          "attention.o_proj.bias"}) {
      add(b + n, {D});
    }
    add(b + "attention.k_proj.bias", {D}, /*optional=*/!v2);  // DINOv3 has no K bias (key_bias = false)
    for (const char* n : {"attention.q_proj.weight", "attention.k_proj.weight", "attention.v_proj.weight",
                          "attention.o_proj.weight"}) {
      add(b + n, {D, D});
    }
    const bool plain_v2 = v2 && a.ffn == FfnKind::Mlp;
    if (a.ffn == FfnKind::SwiGLU) {
      add(b + "mlp.gate_proj.weight", {H, D});
      add(b + "mlp.gate_proj.bias", {H});
    }
    add(b + (plain_v2 ? "mlp.fc1.weight" : "mlp.up_proj.weight"), {H, D});
    add(b + (plain_v2 ? "mlp.fc1.bias" : "mlp.up_proj.bias"), {H});
    add(b + (plain_v2 ? "mlp.fc2.weight" : "mlp.down_proj.weight"), {D, H});
    add(b + (plain_v2 ? "mlp.fc2.bias" : "mlp.down_proj.bias"), {D});
  }
  add(v2 ? "layernorm.weight" : "norm.weight", {D});
  add(v2 ? "layernorm.bias" : "norm.bias", {D});
  return v;
}

namespace {

// Checks every key of the spec (missing, shape, dtype) and that the file holds no other key.
void check_against_spec(const TensorMap& m, const std::vector<WeightSpecEntry>& spec, const ArchConfig& arch,
                        CheckpointLayout layout, const std::string& file) {
  std::set<std::string> expected;
  size_t missing = 0;
  std::string first_missing;
  for (const WeightSpecEntry& e : spec) {
    expected.insert(e.name);
    auto it = m.find(e.name);
    if (it == m.end()) {
      if (!e.optional && missing++ == 0) first_missing = e.name;
      continue;
    }
    const Tensor& t = it->second;
    PIXOOD_CHECK(is_floating(t.dtype()), "{}: tensor '{}' has dtype {}, expected a floating-point dtype", file, e.name,
                 dtype_name(t.dtype()));
    PIXOOD_CHECK(t.shape() == e.shape, "{}: tensor '{}' has shape {}, expected {} for {} ({} layout)", file, e.name,
                 shape_str(t.shape()), shape_str(e.shape), arch.name, layout_name(layout));
  }
  PIXOOD_CHECK(missing == 0, "{}: missing key '{}' for {} ({} layout){}", file, first_missing, arch.name,
               layout_name(layout), missing > 1 ? fmt::format(", and {} more", missing - 1) : "");
  for (const auto& [name, t] : m) {
    PIXOOD_CHECK(expected.count(name), "{}: unexpected key '{}' for {} ({} layout, depth {})", file, name, arch.name,
                 layout_name(layout), arch.depth);
  }
}

Tensor f32(const TensorMap& m, const std::string& name, Shape shape) { return m.at(name).as_f32().reshaped(shape); }

Tensor concat_rows(const std::vector<Tensor>& parts) {
  int64_t rows = 0;
  for (const Tensor& p : parts) rows += p.dim(0);
  Shape shape = parts[0].shape();
  shape[0] = rows;
  Tensor out = Tensor::zeros(DType::F32, shape);
  auto* dst = out.mutable_data_as<float>();
  for (const Tensor& p : parts) {
    std::memcpy(dst, p.data(), p.nbytes());
    dst += p.numel();
  }
  return out;
}

}  // namespace

BackboneWeights map_weights(const TensorMap& in, const ArchConfig& arch, CheckpointLayout layout,
                            const std::string& file) {
  const TensorMap normalized = layout == CheckpointLayout::HuggingFace ? normalize_hf_names(in, file) : TensorMap{};
  const TensorMap& m = layout == CheckpointLayout::HuggingFace ? normalized : in;
  check_against_spec(m, weight_spec(arch, layout), arch, layout, file);
  const int64_t D = arch.embed_dim, R = arch.registers;
  const bool v2 = arch.family == Family::DINOv2;
  BackboneWeights w;
  w.arch = arch;
  if (layout == CheckpointLayout::Original) {
    w.patch_w = f32(m, "patch_embed.proj.weight", m.at("patch_embed.proj.weight").shape());
    w.patch_b = f32(m, "patch_embed.proj.bias", {D});
    w.cls_token = f32(m, "cls_token", {D});
    const std::string regs = v2 ? "register_tokens" : "storage_tokens";
    if (R) w.registers = f32(m, regs, {R, D});
    if (v2) w.pos_embed = f32(m, "pos_embed", {m.at("pos_embed").dim(1), D});
    w.norm_w = f32(m, "norm.weight", {D});
    w.norm_b = f32(m, "norm.bias", {D});
    for (int i = 0; i < arch.depth; ++i) {
      const std::string b = fmt::format("blocks.{}.", i);
      BlockWeights k;
      k.norm1_w = f32(m, b + "norm1.weight", {D});
      k.norm1_b = f32(m, b + "norm1.bias", {D});
      k.qkv_w = f32(m, b + "attn.qkv.weight", {3 * D, D});
      k.qkv_b = f32(m, b + "attn.qkv.bias", {3 * D});
      if (!v2) {  // effective bias = bias ⊙ bias_mask; without a stored mask, the K third is masked (its init)
        k.qkv_b = m.at(b + "attn.qkv.bias").to_f32().reshaped({3 * D});  // an owning copy we may change
        float* bias = k.qkv_b.mutable_data_as<float>();
        if (m.count(b + "attn.qkv.bias_mask")) {
          const Tensor mask = f32(m, b + "attn.qkv.bias_mask", {3 * D});
          for (int64_t j = 0; j < 3 * D; ++j) bias[j] *= mask.data_as<float>()[j];
        } else {
          for (int64_t j = D; j < 2 * D; ++j) bias[j] = 0.0f;
        }
      }
      k.proj_w = f32(m, b + "attn.proj.weight", {D, D});
      k.proj_b = f32(m, b + "attn.proj.bias", {D});
      k.ls1 = f32(m, b + "ls1.gamma", {D});
      k.ls2 = f32(m, b + "ls2.gamma", {D});
      k.norm2_w = f32(m, b + "norm2.weight", {D});
      k.norm2_b = f32(m, b + "norm2.bias", {D});
      if (arch.ffn == FfnKind::Mlp) {
        k.fc1_w = m.at(b + "mlp.fc1.weight").as_f32();
        k.fc1_b = m.at(b + "mlp.fc1.bias").as_f32();
        k.fc2_w = m.at(b + "mlp.fc2.weight").as_f32();
        k.fc2_b = m.at(b + "mlp.fc2.bias").as_f32();
      } else if (v2) {
        k.fc1_w = m.at(b + "mlp.w12.weight").as_f32();
        k.fc1_b = m.at(b + "mlp.w12.bias").as_f32();
        k.fc2_w = m.at(b + "mlp.w3.weight").as_f32();
        k.fc2_b = m.at(b + "mlp.w3.bias").as_f32();
      } else {
        k.fc1_w = concat_rows({m.at(b + "mlp.w1.weight").as_f32(), m.at(b + "mlp.w2.weight").as_f32()});
        k.fc1_b = concat_rows({m.at(b + "mlp.w1.bias").as_f32(), m.at(b + "mlp.w2.bias").as_f32()});
        k.fc2_w = m.at(b + "mlp.w3.weight").as_f32();
        k.fc2_b = m.at(b + "mlp.w3.bias").as_f32();
      }
      w.blocks.push_back(std::move(k));
    }
    if (!v2 && m.count("rope_embed.periods")) w.arch.rope_periods = m.at("rope_embed.periods").to_f32_vector();
    return w;
  }
  const std::string patch = v2 ? "embeddings.patch_embeddings.projection." : "embeddings.patch_embeddings.";
  w.patch_w = f32(m, patch + "weight", m.at(patch + "weight").shape());
  w.patch_b = f32(m, patch + "bias", {D});
  w.cls_token = f32(m, "embeddings.cls_token", {D});
  if (R) w.registers = f32(m, "embeddings.register_tokens", {R, D});
  if (v2) {
    const Tensor& pos = m.at("embeddings.position_embeddings");
    w.pos_embed = f32(m, "embeddings.position_embeddings", {pos.dim(1), D});
  }
  w.norm_w = f32(m, v2 ? "layernorm.weight" : "norm.weight", {D});
  w.norm_b = f32(m, v2 ? "layernorm.bias" : "norm.bias", {D});
  for (int i = 0; i < arch.depth; ++i) {
    const std::string b = hf_block_prefix(arch, i);
    const std::string at = b + "attention.";
    BlockWeights k;
    k.norm1_w = f32(m, b + "norm1.weight", {D});
    k.norm1_b = f32(m, b + "norm1.bias", {D});
    k.qkv_w = concat_rows({m.at(at + "q_proj.weight").as_f32(), m.at(at + "k_proj.weight").as_f32(),
                           m.at(at + "v_proj.weight").as_f32()});
    const Tensor k_bias =
        m.count(at + "k_proj.bias") ? m.at(at + "k_proj.bias").as_f32() : Tensor::zeros(DType::F32, {D});
    k.qkv_b = concat_rows({m.at(at + "q_proj.bias").as_f32(), k_bias, m.at(at + "v_proj.bias").as_f32()});
    k.proj_w = f32(m, at + "o_proj.weight", {D, D});
    k.proj_b = f32(m, at + "o_proj.bias", {D});
    k.ls1 = f32(m, b + "layer_scale1.lambda1", {D});
    k.ls2 = f32(m, b + "layer_scale2.lambda1", {D});
    k.norm2_w = f32(m, b + "norm2.weight", {D});
    k.norm2_b = f32(m, b + "norm2.bias", {D});
    const bool plain_v2 = v2 && arch.ffn == FfnKind::Mlp;
    const std::string up = b + (plain_v2 ? "mlp.fc1." : "mlp.up_proj.");
    const std::string down = b + (plain_v2 ? "mlp.fc2." : "mlp.down_proj.");
    if (arch.ffn == FfnKind::SwiGLU) {
      k.fc1_w = concat_rows({m.at(b + "mlp.gate_proj.weight").as_f32(), m.at(up + "weight").as_f32()});
      k.fc1_b = concat_rows({m.at(b + "mlp.gate_proj.bias").as_f32(), m.at(up + "bias").as_f32()});
    } else {
      k.fc1_w = m.at(up + "weight").as_f32();
      k.fc1_b = m.at(up + "bias").as_f32();
    }
    k.fc2_w = m.at(down + "weight").as_f32();
    k.fc2_b = m.at(down + "bias").as_f32();
    w.blocks.push_back(std::move(k));
  }
  return w;
}

}  // namespace pixood
