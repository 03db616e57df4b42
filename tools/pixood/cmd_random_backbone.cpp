// `pixood random-backbone`: a DINOv2/DINOv3-layout checkpoint (safetensors) with deterministic random weights —
// the demo's backbone, since no pretrained weights can be shipped.
#include <fmt/format.h>

#include "cli_util.h"
#include "commands.h"
#include "synth/random_files.h"

namespace pixood::cli {

namespace {

void run_random_backbone(const RandomBackboneSpec& a, const std::string& out) {
  const RandomBackboneInfo i = write_random_backbone(a, out);
  fmt::print("wrote {} ({} layout: {}, D={}, depth {}, {} heads, patch {}; random weights)\n", out, a.layout, a.arch,
             i.embed_dim, i.depth, i.heads, i.patch);
}

}  // namespace

void add_random_backbone_command(CLI::App& app) {
  auto a = std::make_shared<RandomBackboneSpec>();
  auto out = std::make_shared<std::string>();
  auto* cmd = app.add_subcommand("random-backbone",
                                 "Write a backbone checkpoint (safetensors) with deterministic random weights (the demo's backbone)");
  cmd->add_option("--arch", a->arch, "Base architecture (its family, patch size and registers)");
  add_number_option(cmd, "--embed-dim", a->embed_dim, "Width D (default: the architecture's)", 1);
  add_number_option(cmd, "--depth", a->depth, "Blocks", 1);
  add_number_option(cmd, "--heads", a->heads, "Attention heads", 1);
  add_number_option(cmd, "--mlp", a->mlp, "MLP hidden width", 1);
  add_number_option(cmd, "--layer-scale", a->layer_scale,
                    "LayerScale value for every block (default: random in [0.5, 1.5])", 1e-6f, 1000.0f);
  add_number_option(cmd, "--pos-scale", a->pos_scale, "Scale of the DINOv2 position embeddings (0 = none)", 0.0f,
                    1000.0f);
  cmd->add_option("--layout", a->layout, "Key layout")->check(CLI::IsMember({"original", "hf"}));
  add_number_option(cmd, "--seed", a->seed, "Random seed");
  cmd->add_option("-o,--out,--output", *out, "Output .safetensors")->required();
  cmd->callback([a, out] {
    check_output_file(*out, "--out");
    check_random_backbone_spec(*a);
    if (checks_only()) return;
    run_random_backbone(*a, *out);
  });
}

}  // namespace pixood::cli
