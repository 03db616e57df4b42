// `pixood random-model`: a complete .pixood file with deterministic random weights, for timing and smoke tests.
#include <fmt/format.h>

#include "cli_util.h"
#include "commands.h"
#include "synth/random_files.h"

namespace pixood::cli {

void add_random_model_command(CLI::App& app) {
  auto spec = std::make_shared<RandomModelSpec>();
  auto out = std::make_shared<std::string>();
  auto taps = std::make_shared<std::string>();
  auto* cmd = app.add_subcommand(
      "random-model", "Write a .pixood model with deterministic random weights (timing and smoke tests: it detects nothing)");
  cmd->add_option("--arch", spec->arch, "Backbone architecture (dinov2_vits14, dinov3_vits16, ...)");
  add_number_option(cmd, "--depth", spec->depth, "Blocks (default: the architecture's)", 0);
  add_number_option(cmd, "--embed-dim", spec->embed_dim,
                    "Width D (default: the architecture's; small values make tiny test models)", 1);
  add_number_option(cmd, "--heads", spec->heads, "Attention heads (default: the architecture's)", 1);
  add_number_option(cmd, "--mlp", spec->mlp, "MLP hidden width (default: the architecture's)", 1);
  add_number_option(cmd, "--num-classes,--classes", spec->classes, "Number of classes (--classes: the old spelling)", 2,
                    255);
  add_number_option(cmd, "--prototypes", spec->prototypes_per_class, "Prototypes per class", 1);
  cmd->add_option("--taps", *taps, "Comma-separated tapped blocks (default: the last block of each quarter)");
  add_number_option(cmd, "--size", spec->label, "Resolution label S stored in the model", 1);
  add_number_option(cmd, "--seed", spec->seed, "Random seed");
  cmd->add_option("-o,--out,--output", *out, "Output .pixood file")->required();
  cmd->callback([spec, out, taps] {
    check_output_file(*out, "--out");
    if (!taps->empty()) spec->taps = parse_number_list<int>(*taps, "--taps");
    check_random_model_spec(*spec);
    if (checks_only()) return;
    write_random_model(*spec, *out);
    fmt::print("wrote {} ({} with random weights, {} classes x {} prototypes)\n", *out, spec->arch, spec->classes,
               spec->prototypes_per_class);
  });
}

}  // namespace pixood::cli
