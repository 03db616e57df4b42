// The CLI's application: every subcommand on one CLI::App, and the run that maps failures to exit codes
// (0 done, 1 an error in the work or its input, 2 a bad command line; docs/errors.md).
#pragma once
#include <CLI/CLI.hpp>

namespace pixood::cli {

// Adds every subcommand to `app` (argc/argv: the command line, recorded by bench).
void add_commands(CLI::App& app, int argc, char** argv);
// Parses and runs; prints "error: ..." on failure and returns the exit code.
int run_app(int argc, char** argv);

}  // namespace pixood::cli
