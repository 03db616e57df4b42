// The upsample stage: per-class score maps on the patch grid → the anomaly map at the original image size,
// anomaly = 1 − max over the chosen classes of the bilinearly upsampled (align_corners=False) scores, plus the
// arg-max class map (nearest). Fused: no full-size per-class plane is stored unless asked for.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "stages/resample.h"

namespace pixood {

class UpsampleStage {
 public:
  // Plans both axes for grid_h×grid_w → out_h×out_w (once per size pair).
  UpsampleStage(int grid_h, int grid_w, int out_h, int out_w);
  int out_h() const { return rows_.out; }
  int out_w() const { return cols_.out; }
  // scores [h·w, C] (patch-major, C classes) → anomaly [out_h, out_w]; per_class (optional, may be empty)
  // [classes.size(), out_h, out_w] holds the upsampled scores of the chosen classes.
  void anomaly(const float* scores, int num_classes, std::span<const int> classes, float* anomaly,
               std::span<float> per_class = {});
  // logits [h·w, C] → class map [out_h, out_w]: arg-max per patch, nearest-neighbour upsampled.
  void class_map(const float* logits, int num_classes, uint8_t* out);

 private:
  ResampleAxis rows_, cols_;
  std::vector<int> nearest_rows_, nearest_cols_;
  std::vector<float> horizontal_;  // [classes, grid_h, out_w]
  std::vector<uint8_t> argmax_;    // [grid_h, grid_w]
};

}  // namespace pixood
