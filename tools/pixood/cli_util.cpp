// CLI helpers.
#include "cli_util.h"

#include <fmt/format.h>

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string_view>

#include "pixood/runtime.h"

namespace pixood::cli {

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


std::string cli_words(std::string message) {
  // The library's words for an option: "option NAME", NAME the options struct's field (--NAME, '_' → '-', unless
  // renamed here), and SessionOptions' frame budget, which the CLI takes in MiB.
  static const std::map<std::string, std::string, std::less<>> kRenamed = {{"label", "--size"}};
  constexpr std::string_view kBudget = "SessionOptions::plans.max_frame_bytes", kOption = "option ";
  for (size_t at = message.find(kBudget); at != std::string::npos; at = message.find(kBudget, at))
    message.replace(at, kBudget.size(), "--max-frame-mib");
  const auto name_char = [](char c) { return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_'; };
  for (size_t at = message.find(kOption); at != std::string::npos; at = message.find(kOption, at)) {
    const size_t begin = at + kOption.size();
    size_t end = begin;
    while (end < message.size() && name_char(message[end])) ++end;
    if (end == begin || !(message[begin] >= 'a' && message[begin] <= 'z')) {
      at = begin;
      continue;
    }
    const std::string option = message.substr(begin, end - begin);
    const auto renamed = kRenamed.find(option);
    std::string flag = renamed != kRenamed.end() ? renamed->second : "--" + option;
    if (renamed == kRenamed.end()) std::replace(flag.begin(), flag.end(), '_', '-');
    message.replace(at, end - at, flag);
    at += flag.size();
  }
  return message;
}

CLI::Option* add_backend_option(CLI::App* cmd, BackendKind& target, const std::string& help) {
  // Every usable registered backend by name: the shipped ones and plugins ($PIXOOD_BACKEND_PLUGINS) alike.
  std::vector<BackendKind> usable;
  for (const std::string& n : available_backend_names()) usable.push_back(BackendKind::named(n));
  CLI::Option* o = add_enum_option(cmd, "--backend", target, usable, help);
  // A backend pixood knows but this build or machine lacks (cuda without a GPU) is an error in the work (exit 1) with
  // the library's reason, not a usage error.
  o->each([](const std::string& text) {
    BackendKind k{};
    try {
      k = parse_backend(text);
    } catch (const Error&) {
      return;  // not a backend name at all: add_enum_option's check says so (exit 2)
    }
    if (!backend_available(k)) backend_precisions(k);  // throws: "backend 'cuda' is not available (why) ..."
  });
  return o;
}

CLI::Option* add_precision_option(CLI::App* cmd, Precision& target, const std::string& help) {
  return add_enum_option(cmd, "--precision", target, all_precisions(), help);
}

CLI::Option* add_attention_option(CLI::App* cmd, AttentionKernel& target) {
  return add_enum_option(cmd, "--attention", target, all_attention_kernels(),
                         "GPU attention in fp16/bf16: pixood's own fused kernel, or cuDNN's fused SDPA (cuda backend, "
                         "DINOv2 models)");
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
          "Classes of 1 - max: road (the classes road and sidewalk: train ids 0,1), all, or a comma-separated list of "
          "ids / names, in which road and all may appear too (default: the model's)");
}

namespace {

void check_writable_folder(const std::filesystem::path& dir, const std::string& path, const std::string& option) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) fail("{} '{}': '{}' is not a folder", option, path, dir.string());
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    fail("{} '{}': cannot write in folder '{}': {}", option, path, dir.string(), std::strerror(errno));
}

}  // namespace

CLI::Option* add_threads_option(CLI::App* cmd, int& target, const std::string& help) {
  return add_number_option(cmd, "--threads", target, help, 0, max_threads());
}

void check_output_file(const std::string& path, const std::string& option) {
  namespace fs = std::filesystem;
  if (path.empty()) fail("{}: empty path", option);
  std::error_code ec;
  if (fs::is_directory(path, ec)) fail("{} '{}' is a folder; give a file name", option, path);
  const fs::path parent = fs::path(path).parent_path();
  const fs::path dir = parent.empty() ? fs::path(".") : parent;
  if (!fs::exists(dir, ec)) fail("{} '{}': folder '{}' does not exist", option, path, dir.string());
  check_writable_folder(dir, path, option);
}

void check_output_folder(const std::string& path, const std::string& option) {
  namespace fs = std::filesystem;
  if (path.empty()) fail("{}: empty path", option);
  std::error_code ec;
  fs::path p = fs::absolute(path, ec).lexically_normal();
  if (fs::exists(p, ec)) {
    if (!fs::is_directory(p, ec)) fail("{} '{}' exists and is not a folder", option, path);
    check_writable_folder(p, path, option);
    return;
  }
  while (!p.empty() && !fs::exists(p, ec) && p != p.root_path()) p = p.parent_path();
  check_writable_folder(p, path, option);
}

void check_not_an_input(const std::string& output, const std::string& input, const std::string& option) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::exists(output, ec) && fs::exists(input, ec) && fs::equivalent(output, input, ec) && !ec)
    fail("{} '{}' is the input '{}': it would be overwritten; write it elsewhere", option, output, input);
}

bool& checks_only() {
  static bool value = false;
  return value;
}

std::string StageSeries::summary() const {
  auto med = [&](double StageTimes::*field) {
    std::vector<double> v;
    for (const StageTimes& t : times_) v.push_back(t.*field);
    return median(v);
  };
  std::string text = fmt::format("median ms over {} frame(s): ", times_.size());
  for (const StageTimeField& f : kStageTimeFields) text += fmt::format("{} {:.2f} | ", f.name, med(f.ms));
  return text + fmt::format("total {:.2f}", med(&StageTimes::total_ms));
}

}  // namespace pixood::cli
