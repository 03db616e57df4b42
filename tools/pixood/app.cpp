// The subcommand table and the error → exit code mapping.
#include "app.h"

#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <new>
#include <string_view>
#include <vector>

#include "cli_util.h"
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

size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diag = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

// The closest of `names` to `word`: the only one it is a prefix of, else the nearest within a few edits.
std::string closest(std::string_view word, const std::vector<std::string>& names) {
  std::vector<std::string> prefixed;
  for (const std::string& n : names)
    if (word.size() >= 3 && n.rfind(word, 0) == 0) prefixed.push_back(n);
  if (prefixed.size() == 1) return prefixed[0];
  std::string best;
  size_t best_d = std::max<size_t>(2, word.size() / 3) + 1;
  for (const std::string& n : names) {
    const size_t d = edit_distance(word, n);
    if (d < best_d) best_d = d, best = n;
  }
  return best;
}

std::vector<const CLI::App*> all_commands(const CLI::App& app) {
  return app.get_subcommands([](const CLI::App*) { return true; });
}

// "pixood frobnicate" would otherwise only say that a subcommand is required.
std::string unknown_command(const CLI::App& app, int argc, char** argv) {
  if (argc < 2) return {};
  const std::string_view first = argv[1];
  if (first.empty() || first[0] == '-') return {};
  std::string names;
  std::vector<std::string> list;
  for (const CLI::App* sub : all_commands(app)) {
    if (sub->get_name() == first) return {};
    names += (names.empty() ? "" : ", ") + sub->get_name();
    list.push_back(sub->get_name());
  }
  const std::string near = closest(first, list);
  return fmt::format("unknown command '{}'{} (commands: {}; see pixood --help)", first,
                     near.empty() ? "" : fmt::format("; did you mean '{}'?", near), names);
}

bool is_number(std::string_view s) {
  char* end = nullptr;
  const std::string t(s);
  std::strtod(t.c_str(), &end);
  return !t.empty() && end == t.c_str() + t.size();
}

// After a parse error: the first option of the command line its command does not have, with the closest option
// it has ("--outptu" → "--out"; CLI11 alone says "arguments were not expected" or that another option is missing).
std::string unknown_option(const CLI::App& app, int argc, char** argv) {
  if (argc < 3) return {};
  const CLI::App* cmd = nullptr;
  for (const CLI::App* sub : all_commands(app))
    if (sub->get_name() == argv[1]) cmd = sub;
  if (!cmd) return {};
  std::vector<std::string> names = {"--help", "-h"};
  for (const CLI::Option* o : cmd->get_options()) {
    for (const std::string& l : o->get_lnames()) names.push_back("--" + l);
    for (const std::string& sn : o->get_snames()) names.push_back("-" + sn);
  }
  for (int i = 2; i < argc; ++i) {
    std::string_view t = argv[i];
    if (t == "--") break;
    if (t.size() < 2 || t[0] != '-' || is_number(t)) continue;
    t = t.substr(0, t.find('='));
    if (std::find(names.begin(), names.end(), t) != names.end()) continue;
    const std::string near = closest(t, names);
    return fmt::format("pixood {}: unknown option '{}'{}", cmd->get_name(), t,
                       near.empty() ? std::string("") : fmt::format("; did you mean '{}'?", near));
  }
  return {};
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
    const std::string unknown_opt = unknown_option(app, argc, argv);
    fmt::print(stderr, "error: {}\nRun with --help for more information.\n", unknown_opt.empty() ? e.what() : unknown_opt);
    return 2;
  } catch (const pixood::Error& e) {
    fmt::print(stderr, "error: {}\n", cli_words(e.what()));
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
