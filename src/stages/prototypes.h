// The prototype stage (the original's "KNN module"): per class, the distance of each patch's last-tap feature to
// its nearest valid prototype, d_c = min_k ‖e − μ_ck‖, and the similarity sim_c = 1 / (1 + slope · d_c). With an
// eval_scale_factor f > 1 the features and the logits are first bilinearly upsampled by f (align_corners=False),
// so the head runs on an f·h × f·w grid.
#pragma once
#include <map>
#include <memory>
#include <vector>

#include "backend/backend.h"
#include "stages/resample.h"

namespace pixood {

class PrototypeStage {
 public:
  PrototypeStage(const std::vector<Tensor>& prototypes, double sim_slope, int scale_factor, Backend& backend,
                 Precision precision);
  ~PrototypeStage();
  PrototypeStage(const PrototypeStage&) = delete;
  PrototypeStage& operator=(const PrototypeStage&) = delete;
  int classes() const { return classes_; }

  struct Output {
    int grid_h = 0, grid_w = 0;       // the head's grid
    const float* logits = nullptr;    // [grid_h·grid_w, C]: the input logits, or their upsampled copy
    const float* sims = nullptr;      // [grid_h·grid_w, C]
  };
  // e: last-tap features, row p at e + p·e_stride ([h·w, D]); logits [h·w, C]. Buffers are kept per grid size.
  // Valid until the next call.
  Output forward(const float* e, int64_t e_stride, const float* logits, int grid_h, int grid_w);

 private:
  struct GridCache;
  Backend& backend_;
  std::unique_ptr<PreparedPrototypes> prepared_;
  int64_t dim_ = 0;
  int classes_ = 0;
  float slope_ = 0.5f;
  int scale_ = 1;
  std::map<std::pair<int, int>, std::unique_ptr<GridCache>> caches_;
};

}  // namespace pixood
