// `pixood eval` internals shared by the runner and the passes: runs, the evaluation's shared state, the passes,
// signal handling.
#pragma once
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "eval/datasets.h"
#include "eval/eval_state.h"
#include "eval/pixel_metrics.h"
#include "eval/report.h"
#include "eval/score_maps.h"
#include "eval/run_eval.h"
#include "pixood/detector.h"

namespace pixood::eval {

struct Run {
  RunInfo info;
  std::string model;              // model runs
  std::optional<ScoreMaps> maps;  // score runs: the folder; model runs with segments: the cached maps
  std::filesystem::path state_dir;
  // Runs whose scores the float16 histograms cannot tell apart (run_eval.cpp, needs_rescale): every score v is
  // evaluated as (v - lo) / (hi - lo), which keeps the order and puts the valid pixels in [0, 1].
  std::optional<std::pair<double, double>> rescale;
  std::vector<std::string> stamps;  // per frame of EvalRun::frame_ids: what its numbers come from (frame_stamp)
};

// Everything shared by the runs of one evaluation.
struct EvalRun {
  const EvalOptions& args;
  EvalDataset dataset;
  std::vector<std::string> protocols;
  std::vector<Compat> compat;
  bool smiyc_bins = false;
  Track track = Track::Anomaly;
  int workers = 1;
  int64_t frames_left = -1;  // --max-frames budget; -1 = unlimited
  std::vector<std::string> frame_ids;  // of the frames this process evaluates: first, first + 1, ...
  size_t first = 0;                    // a shard's first frame (EvalOptions::shard_begin), else 0
  bool shard = false;
};

// Thrown when --max-frames is used up: the state is saved, the command ends without a report.
struct StopRequested {
  size_t frames;
};

// SIGINT / SIGTERM only raise a flag while the command runs: the passes checkpoint and stop cleanly.
class SignalGuard {
 public:
  SignalGuard();
  ~SignalGuard();

 private:
  void (*old_int_)(int) = nullptr;
  void (*old_term_)(int) = nullptr;
};

// Scores as the run evaluates them: with the run's rescale applied (in place).
void apply_rescale(const Run& run, std::vector<float>& scores);
// A saved map (score runs, or a model run's cached maps, which hold rescaled scores) as the run evaluates it.
std::vector<float> read_map(const Run& run, const EvalFrame& frame, int width, int height);
// A file-name safe form of a run or frame id ("/" becomes "__").
std::string safe_name(const std::string& s);
Detector open_detector(const EvalRun& s, const Run& run);
// The pixel pass over the frames not in `state` yet; with `cache_maps` it also stores float16 maps for the
// segment pass. Checkpoints as it goes; throws StopRequested or an Error (interrupted) when asked to stop.
void pixel_pass(EvalRun& s, Run& run, RunState& state, Detector* det, bool cache_maps);
void segment_pass(EvalRun& s, Run& run, RunState& state);
// Overlays of the worst frames of each protocol (skipping files already there), recorded in `result`.
void overlays(EvalRun& s, Run& run, RunResult& result, Detector* det, const std::filesystem::path& out);

}  // namespace pixood::eval
