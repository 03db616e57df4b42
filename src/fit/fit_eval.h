// The fitted head on cached features, as the Detector computes it (decoder stage, prototype distances, similarity,
// N–P scores), and the fit's evaluation: decoder mIoU, N–P per-class accuracy, the anomaly-score quantile.
#pragma once
#include <cstdint>
#include <map>
#include <memory>
#include <vector>

#include "backend/backend.h"
#include "backend/scoring.h"
#include "fit/fit_types.h"
#include "model/np_params.h"
#include "stages/decoder.h"
#include "stages/prototypes.h"

namespace pixood {

class FittedHead {
 public:
  // taps · dim = the decoder's input width; the prototypes see the last tap. A host-memory backend (fit runs on
  // the CPU's arrays).
  FittedHead(const std::vector<DecoderLayer>& decoder, const std::vector<Tensor>& prototypes, int64_t taps,
             int64_t dim, double sim_slope, std::shared_ptr<Backend> backend);
  ~FittedHead();
  int classes() const { return classes_; }
  Backend& backend() { return *backend_; }
  // features [P, taps · dim] → logits and sims [P, C].
  void run(const float* features, int64_t patches, std::vector<float>& logits, std::vector<float>& sims);
  // scores [h·w, C] → anomaly [H, W] = 1 − max over `classes`, upsampled as the Detector does.
  void upsample(const float* scores, int grid_h, int grid_w, int height, int width, const std::vector<int>& classes,
                std::vector<float>& anomaly);

 private:
  struct Plan;
  std::shared_ptr<Backend> backend_;
  std::unique_ptr<ExecContext> ctx_;
  PreparedDecoder decoder_;
  PreparedPrototypeStage prototypes_;
  std::map<int64_t, std::unique_ptr<Plan>> plans_;  // per row count (frames of one size share one)
  std::vector<float> horizontal_;
  int64_t taps_, dim_;
  int classes_;
};

// A quantile of values in [0, 1] from a 2^20-bin histogram (each bin's values spread evenly across it), with
// NumPy's linear rule in rank: within 2^-20 of np.quantile.
class UnitHistogram {
 public:
  UnitHistogram();
  void add(float v);
  int64_t count() const { return count_; }
  double quantile(double q) const;

 private:
  double value_at_rank(int64_t rank) const;
  std::vector<int64_t> bins_;
  int64_t count_ = 0;
};

struct FitEvaluation {
  // Decoder, pixel level at the network input size (labels nearest-resized there), arg-max of the upsampled
  // logits: IoU_c = TP / (TP + FP + FN); NaN where class c is neither labelled nor predicted.
  std::vector<double> iou;
  double miou = 0;  // mean over the classes with a defined IoU
  int64_t pixels = 0;
  // N–P, patch level: for the patches of (majority) class c, the fraction whose arg-max_c' F_c' (baseline
  // scoring) is c; NaN for a class without patches. Mean over the classes with patches.
  std::vector<int64_t> np_patches, np_correct;
  std::vector<double> np_accuracy;
  double np_mean_accuracy = 0;
  // 1 − max_{c ∈ eval classes} F_c (LUT scoring, bilinearly upsampled to the network size, as the Detector) at
  // the pixels labelled with an eval class.
  UnitHistogram anomaly;
};

// Runs the head over `frames` cached frames with their patch labels (patch grid, 255 = ignore).
FitEvaluation evaluate_fit(size_t frames, const TrainFrameSource& source,
                           const std::vector<std::vector<uint8_t>>& frame_patch_labels, FittedHead& head,
                           const NpScorer& scorer, const std::vector<int>& eval_classes,
                           const FitProgress& progress = {});

}  // namespace pixood
