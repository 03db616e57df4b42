// DINOv3's 2-D rotary position embedding tables for a patch grid (docs/vit.md#dinov3-rope).
#pragma once
#include <vector>

namespace pixood {

struct RopeTables {
  int grid_h = 0, grid_w = 0, head_dim = 0;
  std::vector<float> cos, sin;  // [P, head_dim], P = grid_h·grid_w, row-major patches
};

// Patch centres in (−1, 1) per axis ("separate" normalisation); angle j < d/4 from y, d/4 ≤ j < d/2 from x,
// duplicated to d (rotate-half layout). `periods` holds d/4 values.
RopeTables make_rope_tables(int grid_h, int grid_w, int head_dim, const std::vector<float>& periods);

}  // namespace pixood
