// libFuzzer target: the CLI's option parsing and early checks. The input is an argument vector (NUL-separated);
// every command runs in checks-only mode (cli::checks_only), so it parses, validates its options and paths and
// returns before any work: nothing is read or written. Only CLI11 parse errors and pixood::Error may escape.
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "app.h"
#include "cli_util.h"
#include "pixood/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size > 4096) return 0;
  pixood::cli::checks_only() = true;
  std::vector<std::string> args{"pixood"};
  std::string cur;
  for (size_t i = 0; i < size; ++i) {
    if (data[i] == 0) {
      args.push_back(cur);
      cur.clear();
    } else {
      cur.push_back(static_cast<char>(data[i]));
    }
  }
  if (!cur.empty()) args.push_back(cur);
  if (args.size() > 64) return 0;
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  CLI::App app{"pixood"};
  pixood::cli::add_commands(app, static_cast<int>(args.size()), argv.data());
  try {
    app.parse(static_cast<int>(args.size()), argv.data());
  } catch (const CLI::ParseError&) {
  } catch (const pixood::Error&) {
  }
  return 0;
}
