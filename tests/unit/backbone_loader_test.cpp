// Backbone loading beyond the golden fixtures: both Hugging Face name generations, half-precision files, larger
// widths (ViT-B / ViT-L) at reduced depth, and the architecture checks.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "core/half.h"
#include "core/warn.h"
#include "io/safetensors.h"
#include "model/backbone_loader.h"
#include "model/random_weights.h"
#include "pixood/backbone.h"
#include "pixood/error.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;

std::vector<float> features_of(const std::string& path, int h, int w, const BackboneOptions& opt = {}) {
  Backbone bb = Backbone::load(path, opt);
  std::vector<float> x(static_cast<size_t>(3 * h * w));
  for (size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>((i * 7919) % 211) / 105.0f - 1.0f;
  std::vector<float> out;
  const std::vector<int> taps = {0, bb.info().depth - 1};
  bb.extract(x.data(), h, w, taps, out);
  return out;
}

// transformers 5 names modules q_proj / o_proj / model.layer.i in memory; files written that way must load the same.
TEST(BackboneLoader, BothHuggingFaceNameGenerationsAgree) {
  for (const char* family : {"dinov2", "dinov3"}) {
    const std::string src = test::fixture(std::string("backbones/") + family + "/model.safetensors").string();
    const SafetensorsFile f = read_safetensors(src);
    TensorMap renamed;
    for (const auto& [name, t] : f.tensors) {
      std::string n = name;
      for (auto [from, to] : {std::pair{"attention.attention.query", "attention.q_proj"},
                              {"attention.attention.key", "attention.k_proj"},
                              {"attention.attention.value", "attention.v_proj"},
                              {"attention.output.dense", "attention.o_proj"}}) {
        const size_t p = n.find(from);
        if (p != std::string::npos) n.replace(p, std::strlen(from), to);
      }
      if (n.rfind("layer.", 0) == 0) n = "model." + n;
      renamed.emplace(n, t);
    }
    ASSERT_NE(renamed.size(), 0u);
    test::TempDir tmp;
    const auto dst = tmp / "model.safetensors";
    write_safetensors(dst.string(), renamed);
    std::filesystem::copy_file(test::fixture(std::string("backbones/") + family + "/config.json"), tmp / "config.json");
    const int p = std::string(family) == "dinov2" ? 14 : 16;
    EXPECT_EQ(features_of(dst.string(), 2 * p, 3 * p), features_of(src, 2 * p, 3 * p)) << family;
  }
}

// A half-precision checkpoint loads (converted to fp32 at load) and gives the features of its rounded weights.
TEST(BackboneLoader, HalfPrecisionCheckpointLoads) {
  const std::string src = test::fixture("backbones/dinov2/model.safetensors").string();
  const SafetensorsFile f = read_safetensors(src);
  test::TempDir tmp;
  for (DType dt : {DType::F16, DType::BF16}) {
    TensorMap half, rounded;
    for (const auto& [name, t] : f.tensors) {
      const Tensor f32 = t.to_f32();
      Tensor h = Tensor::zeros(dt, t.shape());
      Tensor r = Tensor::zeros(DType::F32, t.shape());
      for (int64_t i = 0; i < t.numel(); ++i) {
        const float v = f32.data_as<float>()[i];
        const uint16_t bits = dt == DType::F16 ? f32_to_f16(v) : f32_to_bf16(v);
        h.mutable_data_as<uint16_t>()[i] = bits;
        r.mutable_data_as<float>()[i] = dt == DType::F16 ? f16_to_f32(bits) : bf16_to_f32(bits);
      }
      half.emplace(name, h);
      rounded.emplace(name, r);
    }
    write_safetensors((tmp / "half.safetensors").string(), half);
    write_safetensors((tmp / "rounded.safetensors").string(), rounded);
    std::filesystem::copy_file(test::fixture("backbones/dinov2/config.json"), tmp / "config.json",
                               std::filesystem::copy_options::overwrite_existing);
    EXPECT_EQ(features_of((tmp / "half.safetensors").string(), 28, 42),
              features_of((tmp / "rounded.safetensors").string(), 28, 42));
  }
}

// Original-layout weights rewritten in the Hugging Face layout (q/k/v split, renamed), as the converters do.
TensorMap to_hf(const TensorMap& o, const ArchConfig& a) {
  TensorMap m;
  const bool v2 = a.family == Family::DINOv2;
  const int64_t D = a.embed_dim;
  m["embeddings.cls_token"] = o.at("cls_token");
  m["embeddings.mask_token"] = v2 ? o.at("mask_token") : o.at("mask_token").reshaped({1, 1, D});
  if (a.registers) m["embeddings.register_tokens"] = o.at(v2 ? "register_tokens" : "storage_tokens");
  const std::string patch = v2 ? "embeddings.patch_embeddings.projection." : "embeddings.patch_embeddings.";
  m[patch + "weight"] = o.at("patch_embed.proj.weight");
  m[patch + "bias"] = o.at("patch_embed.proj.bias");
  if (v2) m["embeddings.position_embeddings"] = o.at("pos_embed");
  m[v2 ? "layernorm.weight" : "norm.weight"] = o.at("norm.weight");
  m[v2 ? "layernorm.bias" : "norm.bias"] = o.at("norm.bias");
  for (int i = 0; i < a.depth; ++i) {
    const std::string b = fmt::format("blocks.{}.", i);
    const std::string h = v2 ? fmt::format("encoder.layer.{}.", i) : fmt::format("layer.{}.", i);
    const std::string at = h + (v2 ? "attention.attention." : "attention.");
    const Tensor& qkv_w = o.at(b + "attn.qkv.weight");
    const Tensor& qkv_b = o.at(b + "attn.qkv.bias");
    const char* names[3] = {v2 ? "query" : "q_proj", v2 ? "key" : "k_proj", v2 ? "value" : "v_proj"};
    for (int s = 0; s < 3; ++s) {
      m[at + names[s] + ".weight"] = qkv_w.slice_rows(s * D, (s + 1) * D);
      if (v2 || s != 1) m[at + names[s] + ".bias"] = qkv_b.slice_rows(s * D, (s + 1) * D);
    }
    m[h + (v2 ? "attention.output.dense.weight" : "attention.o_proj.weight")] = o.at(b + "attn.proj.weight");
    m[h + (v2 ? "attention.output.dense.bias" : "attention.o_proj.bias")] = o.at(b + "attn.proj.bias");
    for (const char* n : {"norm1.weight", "norm1.bias", "norm2.weight", "norm2.bias"}) m[h + n] = o.at(b + n);
    m[h + "layer_scale1.lambda1"] = o.at(b + "ls1.gamma");
    m[h + "layer_scale2.lambda1"] = o.at(b + "ls2.gamma");
    const std::string up = v2 ? "mlp.fc1." : "mlp.up_proj.", down = v2 ? "mlp.fc2." : "mlp.down_proj.";
    m[h + up + "weight"] = o.at(b + "mlp.fc1.weight");
    m[h + up + "bias"] = o.at(b + "mlp.fc1.bias");
    m[h + down + "weight"] = o.at(b + "mlp.fc2.weight");
    m[h + down + "bias"] = o.at(b + "mlp.fc2.bias");
  }
  return m;
}

// ViT-B/14 and ViT-L/16 widths at depth 1: sizes from the file, heads from the named architecture of that width,
// and both layouts give the same features on the ref backend (DINOv3's K bias: masked in the original, absent in HF).
TEST(BackboneLoader, LargerVariantsAtReducedDepth) {
  for (const char* name : {"dinov2_vitb14", "dinov3_vitl16"}) {
    ArchConfig a = find_arch(name);
    a.depth = 1;
    const TensorMap original = make_random_checkpoint(a, CheckpointLayout::Original, 11);
    test::TempDir tmp;
    const std::string po = (tmp / "original.safetensors").string(), ph = (tmp / "hf.safetensors").string();
    write_safetensors(po, original);
    write_safetensors(ph, to_hf(original, a));
    const LoadedBackbone lo = load_backbone(po), lh = load_backbone(ph);
    EXPECT_EQ(lo.weights.arch.heads, find_arch(name).heads) << name;
    EXPECT_EQ(lh.weights.arch.heads, find_arch(name).heads) << name;
    EXPECT_EQ(lo.weights.arch.depth, 1);
    EXPECT_THAT(lo.weights.arch.name, HasSubstr("custom"));
    BackboneOptions opt;
    opt.backend = BackendKind::Ref;
    opt.pos_interp = PosInterp::Size;  // the layouts' default DINOv2 variants differ; compare like with like
    const int p = a.patch;
    const auto fo = features_of(po, 2 * p, 3 * p, opt), fh = features_of(ph, 2 * p, 3 * p, opt);
    const test::Diff d = test::compare(fh, fo);
    EXPECT_LE(d.max_abs, 1e-5 * d.ref_max_abs) << name;
    // Naming the full-depth architecture makes the missing blocks an error naming the first one.
    BackboneLoadOptions named;
    named.arch = name;
    try {
      load_backbone(po, named);
      ADD_FAILURE() << "expected a missing-key error";
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), HasSubstr("missing key 'blocks.1."));
    }
  }
}

TEST(BackboneLoader, NamedArchitecturesResolve) {
  EXPECT_EQ(find_arch("dinov2_vitg14").ffn, FfnKind::SwiGLU);
  EXPECT_EQ(find_arch("dinov2_vits14_reg").registers, 4);
  EXPECT_EQ(find_arch("dinov3_vits16").ln_eps, 1e-5f);
  EXPECT_EQ(find_arch("dinov3_vit7b16").head_dim(), 128);
  try {
    find_arch("vit_huge");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("dinov2_vits14"));  // the message lists the known names
  }
}

// Custom widths in the torch-hub layout (issue 24): the head count comes from what the file states, never a silent
// guess. pixood's writer records it; DINOv3's RoPE periods give the head width; otherwise --heads or an error.
ArchConfig custom(const char* base, int width, int heads) {
  ArchConfig a = find_arch(base);
  a.embed_dim = width, a.heads = heads, a.depth = 1, a.ffn_hidden = 64;
  if (a.family == Family::DINOv3) a.rope_periods = default_rope_periods(a.rope_base, a.head_dim());
  return a;
}

TEST(BackboneHeads, PixoodsWriterRecordsWhatItsReaderNeeds) {
  test::TempDir tmp;
  for (const char* base : {"dinov2_vits14", "dinov3_vits16"}) {
    const std::string path = (tmp / (std::string(base) + ".safetensors")).string();
    write_random_checkpoint(path, custom(base, 96, 2), CheckpointLayout::Original, 5);
    EXPECT_EQ(load_backbone(path).weights.arch.heads, 2) << base;  // was 1 (D % 64 != 0) for DINOv2, refused for v3
  }
}

TEST(BackboneHeads, Dinov3PeriodsGiveTheHeadWidth) {
  test::TempDir tmp;
  const std::string path = (tmp / "v3.safetensors").string();
  write_safetensors(path, make_random_checkpoint(custom("dinov3_vits16", 96, 2), CheckpointLayout::Original, 5));
  EXPECT_EQ(load_backbone(path).weights.arch.heads, 2);  // 12 periods: head width 48
  BackboneLoadOptions o;
  o.heads = 4;
  test::expect_error([&] { load_backbone(path, o); },
                     "4 heads (from option heads) give a head width of 24, but rope_embed.periods has 12 values, a head "
                     "width of 48 (2 heads)");
}

TEST(BackboneHeads, AnUnstatedHeadCountIsRefusedOrSaidAloud) {
  test::TempDir tmp;
  const std::string path = (tmp / "v2.safetensors").string();
  write_safetensors(path, make_random_checkpoint(custom("dinov2_vits14", 96, 2), CheckpointLayout::Original, 5));
  test::expect_error([&] { load_backbone(path); },
                     "cannot tell the attention heads of this width-96 dinov2 checkpoint (no named architecture has "
                     "that width, and no config.json beside it or metadata in it says): pass option heads N");
  BackboneLoadOptions o;
  o.heads = 2;
  EXPECT_EQ(load_backbone(path, o).weights.arch.heads, 2);
  // A named width at a custom depth: the named architecture's heads, with a warning.
  std::vector<std::string> warnings;
  const WarningSink previous = set_warning_sink([&](const std::string& m) { warnings.push_back(m); });
  const std::string s = (tmp / "s.safetensors").string();
  ArchConfig a = find_arch("dinov2_vits14");
  a.depth = 1;
  write_safetensors(s, make_random_checkpoint(a, CheckpointLayout::Original, 5));
  EXPECT_EQ(load_backbone(s).weights.arch.heads, 6);
  set_warning_sink(previous);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_THAT(warnings[0], HasSubstr("the file does not say how many attention heads it has; using 6, as dinov2_vits14"));
  // config.json states it: no warning, and its value wins.
  std::ofstream(tmp / "config.json") << R"({"num_attention_heads": 2})";
  EXPECT_EQ(load_backbone(path).weights.arch.heads, 2);
  std::ofstream(tmp / "config.json") << R"({"num_attention_heads": 2.5})";
  test::expect_error([&] { load_backbone(path); }, "key 'num_attention_heads' holds 2.5, not an integer");
}

// Architecture checks at load, for every backend: a 0x0 patch kernel reached oneDNN (SIGFPE); a rank-0 cls_token
// gave a raw vector::_M_range_check; a dimension of 2^40 with another of 0 holds no bytes.
TEST(BackboneArch, ImpossibleShapesAreRefusedAtLoad) {
  const ArchConfig a = custom("dinov2_vits14", 32, 2);
  const TensorMap good = make_random_checkpoint(a, CheckpointLayout::Original, 5);
  const auto refused = [&](const std::function<void(TensorMap&)>& edit, const std::string& needle) {
    TensorMap t = good;
    edit(t);
    BackboneLoadOptions o;
    o.heads = 2;
    test::expect_error([&] { load_backbone_tensors(t, "bb", "safetensors", o); }, needle);
  };
  refused([](TensorMap& t) { t["patch_embed.proj.weight"] = Tensor::zeros(DType::F32, {32, 3, 0, 0}); },
          "bb: patch size 0 is outside 1..64");
  refused([](TensorMap& t) { t["cls_token"] = Tensor::zeros(DType::F32, {}); },
          "bb: 'cls_token' has shape [], expected [1, 1, D]");
  refused([](TensorMap& t) { t["cls_token"] = Tensor::zeros(DType::F32, {0, 1, int64_t{1} << 40}); },
          "bb: 'cls_token' has shape [0, 1, 1099511627776]: its width D 1099511627776 is outside 0..16384");
  refused([](TensorMap& t) { t["patch_embed.proj.weight"] = Tensor::zeros(DType::F32, {32, 3, 14}); },
          "'patch_embed.proj.weight' has shape [32, 3, 14], expected [D, 3, p, p]");
  refused([](TensorMap& t) { t["pos_embed"] = Tensor::zeros(DType::F32, {1, 0, 32}); }, "'pos_embed' has shape [1, 0, 32]");
  refused([](TensorMap& t) { t["blocks.0.mlp.fc1.weight"] = Tensor::zeros(DType::F32, {}); },
          "'blocks.0.mlp.fc1.weight' has shape [], expected [hidden, D]");
  refused([](TensorMap& t) { t["norm.weight"].mutable_data_as<float>()[0] = 3e38f; },
          "tensor 'norm.weight' holds 3e+38 (element 0 of F32 [32]): beyond ±1e+06");
  BackboneLoadOptions three;
  three.heads = 3;
  test::expect_error([&] { load_backbone_tensors(good, "bb", "safetensors", three); },
                     "bb: width 32 is not divisible into 3 heads (from option heads)");
}

TEST(BackboneArch, ValidateArchBoundsEverySize) {
  ArchConfig ok = find_arch("dinov3_vits16");
  EXPECT_NO_THROW(validate_arch(ok, "a"));
  const auto refused = [&](const std::function<void(ArchConfig&)>& edit, const std::string& needle) {
    ArchConfig a = ok;
    edit(a);
    test::expect_error([&] { validate_arch(a, "a"); }, needle);
  };
  refused([](ArchConfig& a) { a.patch = 0; }, "a: patch size 0 is outside 1..64");
  refused([](ArchConfig& a) { a.depth = 100000; }, "a: depth (blocks) 100000 is outside 1..128");
  refused([](ArchConfig& a) { a.heads = 5; }, "a: width 384 is not divisible into 5 heads");
  refused([](ArchConfig& a) { a.heads = 128; }, "head width (D / heads = 384 / 128) divisible by 4, got 3");
  refused([](ArchConfig& a) { a.rope_periods.pop_back(); }, "15 RoPE periods for a head width of 64");
  refused([](ArchConfig& a) { a.rope_periods[3] = -1; }, "RoPE period 3 is -1");
  refused([](ArchConfig& a) { a.ln_eps = -1; }, "LayerNorm eps -1 is outside (0, 0.1]");
  refused([](ArchConfig& a) { a.rope_base = -5; }, "RoPE base -5 is outside (0, 1e9]");
}

}  // namespace
}  // namespace pixood
