// `pixood fit` as a library call: features (cached on disk) → decoder → prototypes → Neyman–Pearson model →
// threshold → a .pixood model and a report beside it. Procedure and defaults: docs/fit.md.
#pragma once
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "data/training_dataset.h"
#include "fit/decoder_fit.h"
#include "fit/prototype_fit.h"
#include "pixood/options.h"
#include "stages/preprocess.h"

namespace pixood {

struct FitOptions {
  std::string backbone;   // checkpoint (.pth or .safetensors, either layout)
  std::string out;        // the model file to write
  std::string cache_dir;  // "" = <out>.cache
  std::vector<int> taps;  // empty = the last block of each quarter
  int label = 1792;       // resolution label S of training (the original's INPUT.IMG_SIZE); stored in the model
  Rounding rounding = Rounding::Paper;
  std::string eval_classes;  // "" = default_eval_classes(); "road" = {0, 1}; "all"; a list of ids or names
  DecoderTrainOptions decoder;
  PrototypeFitOptions prototypes;
  int np_grid = 2000;             // calibration grid of the N–P tables (the original's)
  double table_max_error = 1e-5;  // compaction bound of the stored tables
  double threshold_quantile = 0.95;
  uint64_t seed = 42;  // the original's SYSTEM.RNG_SEED; drives every random choice of the fit
  int threads = 0;     // OpenMP threads; 0 = leave as is
  bool embed_backbone = false;
  // Leave classes with fewer than min_class_patches training patches out of the model (their pixels become
  // ignored, the other classes' train ids close up) instead of failing on the first one, as the original does.
  bool drop_empty_classes = false;
  // Checked before any training: a class's N–P model is a 2-D Gaussian, whose covariance is singular with fewer
  // than 3 patches (2 points always lie on a line), so 3 is the least that can work.
  int min_class_patches = 3;
  BackendKind backend = BackendKind::Cpu;
  nlohmann::json dataset = nlohmann::json::object();  // what the caller says about the data (goes to provenance)
  // Progress of a stage ("features train", "decoder", ...), and one-line messages.
  std::function<void(const std::string& stage, int64_t done, int64_t total, const std::string& note)> progress;
  std::function<void(const std::string& message)> log;
};

// Bounds of the counts (beyond them a fit takes years; the original's are 30 and 100 epochs, batch 4).
inline constexpr int kMaxFitEpochs = 100000;
inline constexpr int kMaxFitBatch = 1024;
// Every count, size and rate of `options` within its bounds (the messages name the CLI option); fit_model
// checks first, the CLI before any work.
void check_fit_options(const FitOptions& options);

struct FitSummary {
  std::string model_path, report_json, report_md;
  nlohmann::json report;
};

// Fits on `train`, evaluates on `val` when given (else metrics on `train`, threshold 0.5), writes the model and
// the report (<out stem>.report.json / .report.md). Deterministic for a seed and a thread count. Errors name the
// class without training patches, the frame with inconsistent sizes, the folder that cannot be written.
FitSummary fit_model(const TrainingDataset& train, const TrainingDataset* val, const FitOptions& options);

// RailSem19's track classes: the surface a train drives on, where an obstacle matters.
inline constexpr const char* kTrackClassNames[] = {"rail-track", "trackbed", "rail-raised", "rail-embedded",
                                                   "tram-track"};
// The default classes of 1 − max for a training set's class names: the track classes when any is present
// (RailSem19), road + sidewalk when those are train ids 0 and 1 (Cityscapes, the original's default), else train
// ids 0 and 1 with `warning` set (such a default may well be wrong).
std::vector<int> default_eval_classes(const std::vector<std::string>& names, std::string* warning = nullptr);

// The report's Markdown rendering.
std::string report_markdown(const nlohmann::json& report);

}  // namespace pixood
