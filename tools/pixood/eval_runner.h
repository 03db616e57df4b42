// `pixood eval` behind its options: runs (models × sizes × scorings, or score folders), passes, resume, report.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace pixood::cli {

struct EvalArgs {
  std::string dataset, root, subset, roi, mask_map, mask_suffix, laf_root, out = "eval-out";
  std::string protocol;  // comma-separated; "" = the dataset's default
  std::vector<std::string> models, scores, names;
  std::string sizes, scoring = "lut", classes, backend = "cpu", precision = "fp32";
  std::string compat = "exact", track;
  bool segments = false, keep_maps = false;
  int worst = 5, threads = 0;
  int64_t max_frames = -1;  // hidden: stop after this many frames (checkpointed), to test resuming
  // Options given explicitly that only make sense with --model.
  std::vector<std::string> model_only_given;
};

void run_eval(const EvalArgs& args);

}  // namespace pixood::cli
