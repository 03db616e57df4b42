// Position-grid resampling for DINOv2 (channels-first bicubic over the G×G grid, per variant).
#include "stages/pos_embed.h"

#include "core/check.h"

namespace pixood {

std::vector<float> interpolate_pos_embed(const Tensor& pos_embed, int grid, int grid_h, int grid_w, PosInterp mode,
                                         double offset) {
  const int64_t D = pos_embed.dim(1);
  PIXOOD_CHECK(pos_embed.dim(0) == 1 + static_cast<int64_t>(grid) * grid, "pos_embed rows {} != 1 + {}²",
               pos_embed.dim(0), grid);
  const float* src = pos_embed.data_as<float>() + D;
  if (grid_h == grid && grid_w == grid) return std::vector<float>(src, src + static_cast<int64_t>(grid) * grid * D);
  fail("position-embedding interpolation is not available in this build");
}

}  // namespace pixood
