// `pixood random-backbone`: a DINOv2/DINOv3-layout checkpoint (safetensors) with deterministic random weights —
// the demo's backbone, since no pretrained weights can be shipped.
#include <fmt/format.h>

#include "cli_util.h"
#include "commands.h"
#include "core/check.h"
#include "io/safetensors.h"
#include "model/random_weights.h"

namespace pixood::cli {

namespace {

struct RandomBackboneArgs {
  std::string arch = "dinov2_vits14", layout = "original", out;
  int embed_dim = 0, depth = 0, heads = 0, mlp = 0;
  float layer_scale = 0, pos_scale = 1;
  uint64_t seed = 1;
};

void run_random_backbone(const RandomBackboneArgs& a) {
  ArchConfig arch = find_arch(a.arch);
  if (a.embed_dim > 0) arch.embed_dim = a.embed_dim;
  if (a.heads > 0) arch.heads = a.heads;
  if (a.depth > 0) arch.depth = a.depth;
  if (a.mlp > 0) arch.ffn_hidden = a.mlp;
  PIXOOD_CHECK(arch.embed_dim % arch.heads == 0, "--embed-dim {} is not divisible into {} heads", arch.embed_dim,
               arch.heads);
  if (arch.family == Family::DINOv3) arch.rope_periods = default_rope_periods(arch.rope_base, arch.head_dim());
  const CheckpointLayout layout = a.layout == "hf" ? CheckpointLayout::HuggingFace : CheckpointLayout::Original;
  TensorMap ckpt = make_random_checkpoint(arch, layout, a.seed, a.layer_scale);
  for (auto& [name, t] : ckpt) {
    if (name != "pos_embed" && name != "embeddings.position_embeddings") continue;
    float* v = t.mutable_data_as<float>();
    for (int64_t i = 0; i < t.numel(); ++i) v[i] *= a.pos_scale;
  }
  write_safetensors(a.out, ckpt,
                    {{"pixood_random_backbone", fmt::format("{} D={} depth={} heads={} seed={}", a.arch, arch.embed_dim,
                                                            arch.depth, arch.heads, a.seed)}});
  fmt::print("wrote {} ({} layout: {}, D={}, depth {}, {} heads, patch {}; random weights)\n", a.out, a.layout, a.arch,
             arch.embed_dim, arch.depth, arch.heads, arch.patch);
}

}  // namespace

void add_random_backbone_command(CLI::App& app) {
  auto a = std::make_shared<RandomBackboneArgs>();
  auto* cmd = app.add_subcommand("random-backbone",
                                 "Write a backbone checkpoint (safetensors) with deterministic random weights (the demo's backbone)");
  cmd->add_option("--arch", a->arch, "Base architecture (its family, patch size and registers)");
  cmd->add_option("--embed-dim", a->embed_dim, "Width D (default: the architecture's)")->check(positive());
  cmd->add_option("--depth", a->depth, "Blocks")->check(positive());
  cmd->add_option("--heads", a->heads, "Attention heads")->check(positive());
  cmd->add_option("--mlp", a->mlp, "MLP hidden width")->check(positive());
  cmd->add_option("--layer-scale", a->layer_scale, "LayerScale value for every block (default: random in [0.5, 1.5])")
      ->check(positive());
  cmd->add_option("--pos-scale", a->pos_scale, "Scale of the DINOv2 position embeddings (0 = none)")
      ->check(non_negative());
  cmd->add_option("--layout", a->layout, "Key layout")->check(CLI::IsMember({"original", "hf"}));
  cmd->add_option("--seed", a->seed, "Random seed");
  cmd->add_option("--out", a->out, "Output .safetensors")->required();
  cmd->callback([a] {
    check_output_file(a->out, "--out");
    (void)find_arch(a->arch);
    if (checks_only()) return;
    run_random_backbone(*a);
  });
}

}  // namespace pixood::cli
