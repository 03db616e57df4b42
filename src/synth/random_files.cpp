// Random backbones and models written in the real file formats.
#include "synth/random_files.h"

#include <fmt/format.h>

#include "core/check.h"
#include "io/safetensors.h"
#include "model/backbone_loader.h"
#include "pixood/numbers.h"
#include "model/random_weights.h"

namespace pixood {

namespace {

ArchConfig spec_arch(const RandomBackboneSpec& a) {
  PIXOOD_CHECK(a.layout == "original" || a.layout == "hf", "random backbone: layout '{}' is neither original nor hf",
               a.layout);
  check_in_range(static_cast<double>(a.layer_scale), "random backbone: option layer_scale", 0, 1000);
  check_in_range(static_cast<double>(a.pos_scale), "random backbone: option pos_scale", 0, 1000);
  return random_arch(a.arch, {.depth = a.depth, .embed_dim = a.embed_dim, .heads = a.heads, .mlp = a.mlp},
                     "random backbone");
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

}  // namespace pixood
