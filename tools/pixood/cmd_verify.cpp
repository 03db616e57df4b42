// `pixood verify`: checks a .pixood file step by step and prints each check (inspect/verify_model.h does the work).
#include <fmt/format.h>

#include <cstdio>
#include <memory>

#include "cli_util.h"
#include "commands.h"
#include "inspect/verify_model.h"

namespace pixood::cli {

namespace {

void run_verify(const inspect::VerifyOptions& a) {
  const bool digests = inspect::verify_model(a, [](const inspect::VerifyStep& s) {
    if (s.status.empty()) {
      fmt::print("{:<9} {}\n", s.name, s.detail);
    } else if (s.detail.empty()) {
      fmt::print("{:<9} {}\n", s.name, s.status);
    } else {
      fmt::print("{:<9} {}  {}\n", s.name, s.status, s.detail);
    }
    std::fflush(stdout);
  });
  fmt::print("{}\n", digests ? "verified" : "valid, but without digests");
}

}  // namespace

void add_verify_command(CLI::App& app) {
  auto a = std::make_shared<inspect::VerifyOptions>();
  auto* cmd = app.add_subcommand("verify", "Check a .pixood model: its digests, every value, its backbone file's size and "
                                           "digest, and that it opens (prints each check)");
  auto* model = cmd->add_option("model", a->model, "Model file (.pixood)")->check(CLI::ExistingFile);
  // -m / --model as every other command takes it; either form, not both.
  cmd->add_option("-m,--model", a->model, "Model file (.pixood), as the positional MODEL")
      ->check(CLI::ExistingFile)
      ->excludes(model);
  cmd->add_flag("--skip-backbone-digest", a->skip_backbone_digest,
                "Check only the size of a referenced backbone file, not its SHA-256 (for very large files; the "
                "output says so). Same as PIXOOD_BACKBONE_DIGEST=skip");
  cmd->add_option("--rewrite", a->rewrite, "Also write the model to this file with fresh digests (after every check "
                                           "passed; for files written before pixood recorded digests)");
  cmd->callback([a] {
    if (a->model.empty()) throw CLI::RequiredError("MODEL (or -m,--model)");
    if (!a->rewrite.empty()) check_output_file(a->rewrite, "--rewrite");
    if (checks_only()) return;
    run_verify(*a);
  });
}

}  // namespace pixood::cli
