// The CLI's subcommands: each adds itself to the app and runs from its callback.
#pragma once
#include <CLI/CLI.hpp>

namespace pixood::cli {

void add_features_command(CLI::App& app);
void add_detect_command(CLI::App& app);
void add_random_model_command(CLI::App& app);
void add_random_backbone_command(CLI::App& app);
void add_synth_command(CLI::App& app);
void add_eval_command(CLI::App& app);
void add_fit_command(CLI::App& app);
void add_export_command(CLI::App& app);
// argc/argv: the command line, recorded in the report.
void add_bench_command(CLI::App& app, int argc, char** argv);
void add_verify_command(CLI::App& app);

}  // namespace pixood::cli
