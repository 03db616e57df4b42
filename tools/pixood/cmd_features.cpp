// `pixood features`: backbone patch features of one image, written as [L, h, w, D] float32 .npy.
#include "commands.h"
#include "pixood/error.h"

namespace pixood::cli {

void add_features_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("features", "Extract normalised patch features of tapped backbone blocks");
  cmd->callback([] { throw Error("features: not wired yet"); });
}

}  // namespace pixood::cli
