// Upsample tables: the bilinear taps of backend/resample.cpp and PyTorch's nearest indices.
#include "backend/upsample_tables.h"

#include <algorithm>
#include <cmath>

namespace pixood {

namespace {

// PyTorch nearest (legacy "nearest"): src = min(floor(dst · in/out), in − 1), scale in float.
std::vector<int> nearest_index(int in, int out) {
  std::vector<int> idx(static_cast<size_t>(out));
  const float scale = static_cast<float>(in) / static_cast<float>(out);
  for (int o = 0; o < out; ++o) idx[static_cast<size_t>(o)] = std::min(static_cast<int>(std::floor(o * scale)), in - 1);
  return idx;
}

}  // namespace

UpsampleTables make_upsample_tables(int grid_h, int grid_w, int out_h, int out_w) {
  UpsampleTables t;
  t.rows = plan_resample_axis(ResampleMode::Bilinear, grid_h, out_h);
  t.cols = plan_resample_axis(ResampleMode::Bilinear, grid_w, out_w);
  t.nearest_rows = nearest_index(grid_h, out_h);
  t.nearest_cols = nearest_index(grid_w, out_w);
  return t;
}

}  // namespace pixood
