// CLI helpers.
#include "cli_util.h"

#include <fmt/format.h>

#include <algorithm>
#include <map>

#include "pixood/runtime.h"

namespace pixood::cli {

std::vector<int> parse_int_list(const std::string& text, const std::string& option) {
  std::vector<int> out;
  size_t pos = 0;
  while (pos <= text.size()) {
    const size_t comma = text.find(',', pos);
    const std::string item = text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    size_t used = 0;
    int v = 0;
    try {
      v = std::stoi(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (item.empty() || used != item.size()) fail("{}: '{}' is not a comma-separated list of integers", option, text);
    out.push_back(v);
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return out;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::string join_ints(const std::vector<int>& values) {
  std::string s;
  for (int v : values) {
    if (!s.empty()) s += ',';
    s += std::to_string(v);
  }
  return s;
}

namespace {

template <class E>
CLI::Option* add_enum_option(CLI::App* cmd, const std::string& flag, E& target, const std::vector<E>& values,
                             const std::string& help) {
  std::map<std::string, E> names;
  std::string list;
  for (E v : values) {
    names.emplace(std::string(name(v)), v);
    list += (list.empty() ? "" : ", ") + std::string(name(v));
  }
  return cmd->add_option(flag, target, fmt::format("{}: {} (default {})", help, list, name(target)))
      ->transform(CLI::CheckedTransformer(names));
}

}  // namespace

CLI::Option* add_backend_option(CLI::App* cmd, BackendKind& target, const std::string& help) {
  return add_enum_option(cmd, "--backend", target, available_backends(), help);
}

CLI::Option* add_precision_option(CLI::App* cmd, Precision& target, const std::string& help) {
  return add_enum_option(cmd, "--precision", target, all_precisions(), help);
}

CLI::Option* add_scoring_option(CLI::App* cmd, Scoring& target) {
  return add_enum_option(cmd, "--scoring", target, all_scorings(), "N-P scoring variant");
}

CLI::Option* add_classes_option(CLI::App* cmd, ClassSelection& target, const std::string& flag) {
  return cmd
      ->add_option_function<std::string>(
          flag,
          [&target, flag](const std::string& text) {
            try {
              target = ClassSelection::parse(text);
            } catch (const Error& e) {
              throw CLI::ValidationError(flag, e.what());
            }
          },
          "Classes of 1 - max: road (train ids 0,1), all, or a comma-separated list of ids/names (default: the model's)");
}

std::string StageSeries::summary() const {
  auto med = [&](double StageTimes::*field) {
    std::vector<double> v;
    for (const StageTimes& t : times_) v.push_back(t.*field);
    return median(v);
  };
  return fmt::format(
      "median ms over {} frame(s): preprocess {:.2f} | backbone {:.2f} | decoder {:.2f} | prototypes {:.2f} | "
      "scoring {:.2f} | upsample {:.2f} | total {:.2f}",
      times_.size(), med(&StageTimes::preprocess_ms), med(&StageTimes::backbone_ms), med(&StageTimes::decoder_ms),
      med(&StageTimes::prototypes_ms), med(&StageTimes::scoring_ms), med(&StageTimes::upsample_ms),
      med(&StageTimes::total_ms));
}

}  // namespace pixood::cli
