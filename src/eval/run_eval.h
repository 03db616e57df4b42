// `pixood eval` as a library call: runs (models × sizes × scorings, or score folders) over a benchmark's frames,
// the pixel and segment passes with resumable state, worst-frame overlays, the report folder.
#pragma once
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "eval/datasets.h"
#include "eval/pixel_metrics.h"
#include "eval/segment_metrics.h"
#include "pixood/options.h"

namespace pixood::eval {

// done of total in `phase` (e.g. "eval demo-lut"), `note` the current frame.
using EvalProgress = std::function<void(const std::string& phase, int64_t done, int64_t total, const std::string& note)>;

// Typed: the CLI and the Python module parse their text forms (lists through pixood::split_list). Errors name
// these fields ("sizes: 0 is not a positive resolution label"); the CLI checks its flags before calling.
struct EvalOptions {
  std::string dataset;  // a registered dataset's name (eval/dataset_protocol.h: dataset_names())
  std::string root, subset, out = "eval-out";
  std::string roi, mask_suffix, laf_root;  // the dataset options (DatasetInputs say which dataset reads which)
  std::optional<MaskMap> mask_map;         // unset = the dataset's default
  std::vector<std::string> protocols;      // of the dataset; empty = its default (the first)
  std::vector<std::string> models, scores, names;
  std::vector<int> sizes;                     // resolution labels to sweep; empty = the model's
  std::vector<Scoring> scorings = {Scoring::Lut};  // variants to sweep (model runs)
  ClassSelection classes;
  BackendKind backend = BackendKind::Cpu;
  Precision precision = Precision::FP32;
  std::vector<Compat> compat = {Compat::Exact};  // the first fills the headline table
  std::optional<Track> track;                    // segment size filters; unset = the dataset's default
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
