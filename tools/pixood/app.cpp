// The subcommand table and the error → exit code mapping.
#include "app.h"

#include <fmt/format.h>

#include <cstdio>
#include <exception>
#include <new>
#include <string_view>

#include "commands.h"
#include "pixood/error.h"
#include "pixood/runtime.h"
#include "pixood/version.h"

namespace pixood::cli {

void add_commands(CLI::App& app, int argc, char** argv) {
  app.set_version_flag("--version", pixood::version());
  app.require_subcommand(1);
  add_features_command(app);
  add_detect_command(app);
  add_random_model_command(app);
  add_random_backbone_command(app);
  add_synth_command(app);
  add_eval_command(app);
  add_fit_command(app);
  add_bench_command(app, argc, argv);
  add_export_command(app);
  add_verify_command(app);
}

namespace {

// "pixood frobnicate" would otherwise only say that a subcommand is required.
std::string unknown_command(const CLI::App& app, int argc, char** argv) {
  if (argc < 2) return {};
  const std::string_view first = argv[1];
  if (first.empty() || first[0] == '-') return {};
  std::string names;
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
    if (sub->get_name() == first) return {};
    names += (names.empty() ? "" : ", ") + sub->get_name();
  }
  return fmt::format("unknown command '{}' (commands: {}; see pixood --help)", first, names);
}

}  // namespace

int run_app(int argc, char** argv) {
  CLI::App app{"pixood: pixel-level anomaly segmentation (PixOOD) on DINOv2/DINOv3 backbones"};
  add_commands(app, argc, argv);
  const std::string unknown = unknown_command(app, argc, argv);
  if (!unknown.empty()) {
    fmt::print(stderr, "error: {}\n", unknown);
    return 2;
  }
  try {
    check_environment();  // a bad PIXOOD_* value fails every command, not only those that read it
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    fmt::print(stderr, "error: {}\nRun with --help for more information.\n", e.what());
    return 2;
  } catch (const pixood::Error& e) {
    fmt::print(stderr, "error: {}\n", e.what());
    return 1;
  } catch (const std::bad_alloc&) {
    fmt::print(stderr, "error: out of memory (the input or --size needs more memory than this machine can give)\n");
    return 1;
  } catch (const std::exception& e) {
    fmt::print(stderr, "error: {}\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace pixood::cli
