// pixood: the command-line program. Thin: parse options, call the library, print results.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <exception>

#include "commands.h"
#include "pixood/error.h"
#include "pixood/version.h"

int main(int argc, char** argv) {
  CLI::App app{"pixood: pixel-level anomaly segmentation (PixOOD) on DINOv2/DINOv3 backbones"};
  app.set_version_flag("--version", pixood::version());
  app.require_subcommand(1);
  pixood::cli::add_features_command(app);
  pixood::cli::add_detect_command(app);
  pixood::cli::add_random_model_command(app);
  pixood::cli::add_random_backbone_command(app);
  pixood::cli::add_synth_command(app);
  pixood::cli::add_eval_command(app);
  pixood::cli::add_fit_command(app);
  pixood::cli::add_export_command(app);
  pixood::cli::add_bench_command(app, argc, argv);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const pixood::Error& e) {
    fmt::print(stderr, "error: {}\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    fmt::print(stderr, "error: {}\n", e.what());
    return 1;
  }
  return 0;
}
