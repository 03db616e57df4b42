// The fit report in Markdown, rendered from its JSON form.
#include <fmt/format.h>

#include "fit/fit_model.h"

namespace pixood {

namespace {

std::string num(const nlohmann::json& v, const char* f = "{:.4f}") {
  if (v.is_null()) return "–";
  if (v.is_number_integer()) return fmt::format("{}", v.get<int64_t>());
  return fmt::format(fmt::runtime(f), v.get<double>());
}

std::string pct(const nlohmann::json& v) { return v.is_null() ? "–" : fmt::format("{:.2f} %", 100 * v.get<double>()); }

}  // namespace

std::string report_markdown(const nlohmann::json& r) {
  std::string s = fmt::format("# pixood fit report\n\nModel `{}` (pixood {}).\n\n", r["model"].get<std::string>(),
                              r["pixood_version"].get<std::string>());
  const auto& b = r["backbone"];
  s += fmt::format("Backbone `{}` ({}, width {}, {} blocks, patch {}), {}; taps {}; label {}.\n\n",
                   b["path"].get<std::string>(), b["arch"].get<std::string>(), b["embed_dim"].get<int>(),
                   b["depth"].get<int>(), b["patch"].get<int>(), b["embedded"].get<bool>() ? "embedded" : "referenced",
                   r["settings"]["taps"].dump(), r["settings"]["label"].get<int>());
  s += fmt::format("Frames: {} training, {} validation. Metrics below are on the **{}** split.\n\n",
                   r["frames"]["train"].get<int64_t>(), r["frames"]["val"].get<int64_t>(),
                   r["evaluation_split"].get<std::string>());
  if (r.contains("warnings") && !r["warnings"].empty()) {
    s += "## Warnings\n\n";
    for (const auto& w : r["warnings"]) s += "- **" + w.get<std::string>() + "**\n";
    s += "\n";
  }
  if (r.contains("eval_class_names"))
    s += fmt::format("Anomaly score: 1 − max over {}.\n\n", r["eval_class_names"].dump());

  if (!r["dropped_classes"].empty())
    s += fmt::format("Left out for lack of training patches (--drop-empty-classes): {}.\n\n", r["dropped_classes"].dump());
  s += "## Classes\n\n| id | class | train patches | eval patches | prototypes (trained → valid) | IoU | N–P accuracy |\n"
       "|---:|---|---:|---:|---:|---:|---:|\n";
  for (const auto& c : r["classes"]) {
    s += fmt::format("| {} | {} | {} | {} | {} → {} | {} | {} |\n", c["id"].get<int>(), c["name"].get<std::string>(),
                     c["train_patches"].get<int64_t>(), c["eval_patches"].get<int64_t>(),
                     c["valid_prototypes_after_training"].get<int>(), c["valid_prototypes"].get<int>(), pct(c["iou"]),
                     pct(c["np_accuracy"]));
  }
  const auto& d = r["decoder"];
  s += fmt::format("\n## Decoder\n\nmIoU **{}** over {} pixels. {}.\n\nLoss per epoch:", pct(d["miou"]),
                   d["pixels"].get<int64_t>(), d["miou_definition"].get<std::string>());
  for (const auto& l : d["epoch_loss"]) s += fmt::format(" {}", num(l));
  const auto& p = r["prototypes"];
  s += fmt::format("\n\n## Prototypes\n\n{} over {} batch(es) per epoch, {} centre(s) re-seeded.", p["type"].get<std::string>(),
                   p["batches"].get<int64_t>(), p["resets"].get<int64_t>());
  if (!p["fallbacks"].empty()) s += fmt::format(" Classes that kept one centre for lack of a valid one: {}.", p["fallbacks"].dump());
  s += "\n\nLoss per epoch:";
  for (const auto& l : p["epoch_loss"]) s += fmt::format(" {}", num(l));
  const auto& n = r["neyman_pearson"];
  s += fmt::format("\n\n## Neyman–Pearson model\n\nMean per-class accuracy **{}**: {}.\n\nFitted on {} training patches; "
                   "OOD covariance {}; table points per class {}.\n",
                   pct(n["mean_accuracy"]), n["accuracy_definition"].get<std::string>(),
                   n["training_patches"].get<int64_t>(), n["ood_cov"].dump(), n["table_points"].dump());
  s += fmt::format("\n## Threshold\n\n{} — {}.\n", num(r["threshold"]["value"]),
                   r["threshold"]["source"].get<std::string>());
  const auto& c = r["cache"];
  s += fmt::format("\n## Feature cache\n\n`{}`: training frames {} extracted, {} reused; validation {} extracted, {} reused.\n",
                   c["folder"].get<std::string>(), c["train"]["computed"].get<int64_t>(),
                   c["train"]["reused"].get<int64_t>(), c["val"]["computed"].get<int64_t>(),
                   c["val"]["reused"].get<int64_t>());
  s += "\n## Timings\n\n| stage | seconds |\n|---|---:|\n";
  for (const auto& [k, v] : r["timings_s"].items()) s += fmt::format("| {} | {:.2f} |\n", k, v.get<double>());
  return s;
}

}  // namespace pixood
