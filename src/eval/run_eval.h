// `pixood eval` as a library call: runs (models × sizes × scorings, or score folders) over a benchmark's frames,
// the pixel and segment passes with resumable state, worst-frame overlays, the report folder.
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "pixood/options.h"

namespace pixood::eval {

// done of total in `phase` (e.g. "eval demo-lut"), `note` the current frame.
using EvalProgress = std::function<void(const std::string& phase, int64_t done, int64_t total, const std::string& note)>;

struct EvalOptions {
  std::string dataset, root, subset, roi, mask_map, mask_suffix, laf_root, out = "eval-out";
  std::string protocol;  // comma-separated; "" = the dataset's default
  std::vector<std::string> models, scores, names;
  std::string sizes;             // comma-separated resolution labels; "" = the model's
  std::string scoring = "lut";   // comma-separated variants to sweep
  ClassSelection classes;
  BackendKind backend = BackendKind::Cpu;
  Precision precision = Precision::FP32;
  std::string compat = "exact", track;
  bool segments = false, keep_maps = false;
  int worst = 5, threads = 0;
  int64_t max_frames = -1;  // stop after this many frames (checkpointed), to test resuming; -1 = all
  // One shard of a distributed evaluation (python -m pixood.ray eval; eval/shards.h): only the frames
  // [shard_begin, shard_end) of the dataset's order, their pixel pass (and, with segments, the cached maps) saved
  // under out/state/, no overlays and no report. merge_shards() joins the shards' states into the state folder of
  // the whole run, which run_eval then finishes (segment pass, overlays, report) as a resumed run. -1: not a shard.
  int64_t shard_begin = -1, shard_end = -1;
  EvalProgress progress;                          // progress bars
  std::function<void(const std::string&)> log;    // resume / restart notes
};

struct EvalRow {
  std::string run, protocol, compat;
  double ap = 0, fpr95 = 0, auroc = 0;  // fractions
  double constant_ap = 0;               // a constant score's AP: the positive rate
};

struct EvalSummary {
  bool stopped = false;       // max_frames used up: state saved, no report
  bool shard = false;         // a shard's pixel pass done (EvalOptions::shard_begin): state saved, no report
  size_t stopped_after = 0;   // frames done when stopped
  size_t frames = 0, runs = 0;
  std::string subset, report, state;  // report.md and the state folder
  std::vector<EvalRow> rows;          // headline metrics (the first compat)
};

// Throws pixood::Error for bad options or data (naming the file, frame or option), and when interrupted by
// SIGINT / SIGTERM (state saved: rerunning the same options resumes).
EvalSummary run_eval(const EvalOptions& options);

}  // namespace pixood::eval
