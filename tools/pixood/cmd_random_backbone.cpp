// `pixood random-backbone`: a DINOv2/DINOv3-layout checkpoint (safetensors) with deterministic random weights —
// the demo's backbone, since no pretrained weights can be shipped.
#include <fmt/format.h>

#include "cli_util.h"
#include "commands.h"
#include "run/random_files.h"

namespace pixood::cli {

namespace {

void run_random_backbone(const run::RandomBackboneSpec& a, const std::string& out) {
  const run::RandomBackboneInfo i = run::write_random_backbone(a, out);
  fmt::print("wrote {} ({} layout: {}, D={}, depth {}, {} heads, patch {}; random weights)\n", out, a.layout, a.arch,
             i.embed_dim, i.depth, i.heads, i.patch);
}

}  // namespace

void add_random_backbone_command(CLI::App& app) {
  auto a = std::make_shared<run::RandomBackboneSpec>();
  auto out = std::make_shared<std::string>();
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
  cmd->add_option("-o,--out,--output", *out, "Output .safetensors")->required();
  cmd->callback([a, out] {
    check_output_file(*out, "--out");
    run::check_random_backbone_spec(*a);
    if (checks_only()) return;
    run_random_backbone(*a, *out);
  });
}

}  // namespace pixood::cli
