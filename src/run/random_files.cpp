// Random backbones and models written in the real file formats.
#include "run/random_files.h"

#include <fmt/format.h>

#include "core/check.h"
#include "io/safetensors.h"
#include "model/backbone_loader.h"
#include "pixood/numbers.h"
#include "model/random_weights.h"

namespace pixood::run {

namespace {

ArchConfig spec_arch(const RandomBackboneSpec& a) {
  ArchConfig arch = find_arch(a.arch);
  if (a.embed_dim > 0) arch.embed_dim = a.embed_dim;
  if (a.heads > 0) arch.heads = a.heads;
  if (a.depth > 0) arch.depth = a.depth;
  if (a.mlp > 0) arch.ffn_hidden = a.mlp;
  PIXOOD_CHECK(a.layout == "original" || a.layout == "hf", "random backbone: layout '{}' is neither original nor hf",
               a.layout);
  check_in_range(a.embed_dim, "random backbone: --embed-dim", 0, kMaxEmbedDim);
  check_in_range(a.depth, "random backbone: --depth", 0, kMaxDepth);
  check_in_range(a.heads, "random backbone: --heads", 0, kMaxEmbedDim);
  check_in_range(a.mlp, "random backbone: --mlp", 0, kMaxFfnHidden);
  check_in_range(static_cast<double>(a.layer_scale), "random backbone: --layer-scale", 0, 1000);
  check_in_range(static_cast<double>(a.pos_scale), "random backbone: --pos-scale", 0, 1000);
  PIXOOD_CHECK(arch.heads > 0 && arch.embed_dim % arch.heads == 0,
               "random backbone: --embed-dim {} is not divisible into {} heads", arch.embed_dim, arch.heads);
  if (arch.family == Family::DINOv3) arch.rope_periods = default_rope_periods(arch.rope_base, arch.head_dim());
  validate_arch(arch, "random backbone");
  check_random_checkpoint_size(arch, "random backbone");
  return arch;
}

}  // namespace

void check_random_backbone_spec(const RandomBackboneSpec& spec) { (void)spec_arch(spec); }

RandomBackboneInfo write_random_backbone(const RandomBackboneSpec& a, const std::string& out) {
  const ArchConfig arch = spec_arch(a);
  const CheckpointLayout layout = a.layout == "hf" ? CheckpointLayout::HuggingFace : CheckpointLayout::Original;
  TensorMap ckpt = make_random_checkpoint(arch, layout, a.seed, a.layer_scale);
  for (auto& [name, t] : ckpt) {
    if (name != "pos_embed" && name != "embeddings.position_embeddings") continue;
    float* v = t.mutable_data_as<float>();
    for (int64_t i = 0; i < t.numel(); ++i) v[i] *= a.pos_scale;
  }
  // The head count is recorded: a reader cannot tell it from the tensors of a custom width.
  write_safetensors(out, ckpt,
                    {{"pixood_random_backbone", fmt::format("{} D={} depth={} heads={} seed={}", a.arch, arch.embed_dim,
                                                            arch.depth, arch.heads, a.seed)},
                     {kBackboneMetadataKey, backbone_metadata(arch)}});
  return {arch.embed_dim, arch.depth, arch.heads, arch.patch};
}

void write_random_model(const RandomModelSpec& spec, const std::string& out) { write_model(out, make_random_model(spec)); }

}  // namespace pixood::run
