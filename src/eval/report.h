// Evaluation reports: report.json, a Markdown table laid out like the paper's Tables 1-2, per-frame CSV, PR/ROC PNGs.
#pragma once
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "eval/datasets.h"
#include "eval/eval_state.h"
#include "eval/pixel_metrics.h"
#include "eval/segment_metrics.h"
#include "pixood/image.h"

namespace pixood::eval {

// One score source: a model at one size and scoring variant, or a folder of saved maps.
struct RunInfo {
  std::string id;       // unique and file-name safe, e.g. "demo-s1792-lut"
  std::string name;     // the row label: the model's or the score folder's name
  std::string source;   // "model" | "scores"
  std::string path;     // the model file or the score folder
  int size = 0;         // model runs: the resolution label S used
  std::string scoring;  // model runs: lut | exact | baseline
  nlohmann::json details = nlohmann::json::object();  // e.g. the model's classes and backbone
};

struct Curve {
  std::vector<double> x, y;
};
// Exact pooled curves over the float16 histograms (one point per distinct score, highest first), decimated.
// PR: (recall, precision); ROC: (FPR, TPR) from (0, 0). Empty without positives (PR) or without both classes (ROC).
Curve pr_curve(const PixelAccumulator& acc, size_t max_points = 2000);
Curve roc_curve(const PixelAccumulator& acc, size_t max_points = 2000);

struct WorstFrame {
  size_t row = 0;       // index into the protocol's rows
  std::string overlay;  // file written, relative to the report folder ("" if none)
};

struct ProtocolResult {
  std::string protocol;
  int64_t frames = 0;
  PixelCounts counts;                 // pooled over the frames
  std::vector<PixelMetrics> metrics;  // one per Report::compat, in that order
  Curve pr, roc;
  std::optional<SegmentMetrics> segments;
  SegmentConfig segment_config;
  std::string track;  // "anomaly" | "obstacle" when segments were computed
  std::vector<FrameRow> rows;
  std::vector<WorstFrame> worst;
};

struct RunResult {
  RunInfo run;
  std::vector<ProtocolResult> protocols;
};

struct Report {
  nlohmann::json settings = nlohmann::json::object();  // the command line and every option that shaped the numbers
  nlohmann::json dataset = nlohmann::json::object();   // EvalDataset::describe()
  std::vector<Compat> compat;                           // the first one fills the headline table
  std::vector<RunResult> runs;
  double seconds = 0;
};

// The results of protocol k of a finished run (metrics for every compat, curves, rows; segments if computed).
ProtocolResult protocol_result(const RunState& state, size_t k, std::span<const Compat> compat,
                               const std::string& track = {});

// Frames ranked worst first: per-frame AP ascending, then FPR95 descending; frames without an AP (no positive
// pixel) after all others, ranked by FPR95 descending when defined. At most n.
std::vector<size_t> worst_frames(std::span<const FrameRow> rows, size_t n);

// The AP of a constant score (every pixel tied): the positive rate, the floor a useful method must clear.
double constant_score_ap(const PixelMetrics& m);

// Removes overlay pictures under report_dir/overlays/<run>/<protocol>/ that `result` no longer lists (a rerun
// with a smaller --worst, or frames whose rank changed), so the folder holds exactly the report's pictures.
void remove_stale_overlays(const std::string& report_dir, const RunResult& result);

nlohmann::json report_json(const Report& report);
std::string report_markdown(const Report& report);
std::string frames_csv(const Report& report);
// PR and ROC plots of one protocol, one curve per run.
RawImage pr_plot(const Report& report, const std::string& protocol);
RawImage roc_plot(const Report& report, const std::string& protocol);
// Writes report.json, report.md, frames.csv, pr_<protocol>.png and roc_<protocol>.png into `dir`.
void write_report(const std::string& dir, const Report& report);

// Pixels within `thickness` (a square) of a positive (1) pixel that are not positive themselves: the outline drawn
// around each ground-truth object, outside it, so that small objects keep both their pixels and a visible mark.
std::vector<uint8_t> outline_ring(const GroundTruth& gt, int thickness);
// A worst-frame picture: left, the image darkened, evaluated pixels scoring above `threshold` painted (red to
// yellow), void pixels dark gray and never painted; right, the anomaly map in the score colour map; on both a
// green ring of max(2, width / 512) px around each GT object; below, colour bars and the legend. `image` may be
// empty (a gray background).
RawImage frame_overlay(const Image& image, std::span<const float> scores, const GroundTruth& gt, float threshold);

}  // namespace pixood::eval
