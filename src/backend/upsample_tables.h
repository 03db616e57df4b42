// The upsample stage: per-class score maps on the head's grid → the anomaly map at the original image size,
// anomaly = 1 − max over the chosen classes of the bilinearly upsampled (align_corners=False) scores, plus the
// arg-max class map (nearest). The tables are planned once per (grid, image) size pair; the arithmetic is the
// backend's upsample_anomaly / class_map (the CPU kernel is fused: no full-size per-class plane unless asked).
#pragma once
#include <vector>

#include "backend/resample.h"

namespace pixood {

struct UpsampleTables {
  ResampleAxis rows, cols;                      // bilinear, grid → image, PyTorch's taps
  std::vector<int> nearest_rows, nearest_cols;  // PyTorch legacy nearest: min(floor(dst · in/out), in − 1)
  int grid_h() const { return rows.in; }
  int grid_w() const { return cols.in; }
  int out_h() const { return rows.out; }
  int out_w() const { return cols.out; }
};

UpsampleTables make_upsample_tables(int grid_h, int grid_w, int out_h, int out_w);

}  // namespace pixood
