// Position-grid resampling for DINOv2: the G×G grid as [D, G, G] planes through PyTorch-exact bicubic.
#include "stages/pos_embed.h"

#include "backend/resample.h"
#include "core/check.h"

namespace pixood {

std::vector<float> interpolate_pos_embed(const Tensor& pos_embed, int grid, int grid_h, int grid_w, PosInterp mode,
                                         double offset) {
  const int64_t D = pos_embed.dim(1), G2 = static_cast<int64_t>(grid) * grid;
  PIXOOD_CHECK(pos_embed.dim(0) == 1 + G2, "pos_embed has {} rows, expected 1 + {}²", pos_embed.dim(0), grid);
  const float* src = pos_embed.data_as<float>() + D;  // row 0 is the cls position
  if (grid_h == grid && grid_w == grid) return std::vector<float>(src, src + G2 * D);
  std::vector<float> planes(static_cast<size_t>(G2 * D));  // [D, G, G]
  for (int64_t p = 0; p < G2; ++p)
    for (int64_t d = 0; d < D; ++d) planes[static_cast<size_t>(d * G2 + p)] = src[p * D + d];
  const PlanarDims dims{static_cast<int>(D), grid, grid};
  std::vector<float> out;
  switch (mode) {
    case PosInterp::ScaleOffset: {
      // torch-hub: scale_factor = ((gh + 0.1) / G, (gw + 0.1) / G), computed in double as Python does.
      const double sh = (grid_h + offset) / static_cast<double>(grid);
      const double sw = (grid_w + offset) / static_cast<double>(grid);
      PIXOOD_CHECK(scaled_size(grid, sh) == grid_h && scaled_size(grid, sw) == grid_w,
                   "position grid {}x{} cannot be reached with scale offset {}", grid_w, grid_h, offset);
      out = resize_by_scale(ResampleMode::Bicubic, planes, dims, sh, sw);
      break;
    }
    case PosInterp::Size: out = resize_bicubic(planes, dims, grid_h, grid_w); break;
    case PosInterp::SizeAntialias: out = resize_bicubic_aa(planes, dims, grid_h, grid_w); break;
  }
  const int64_t P = static_cast<int64_t>(grid_h) * grid_w;
  std::vector<float> result(static_cast<size_t>(P * D));  // back to [P, D]
  for (int64_t d = 0; d < D; ++d)
    for (int64_t p = 0; p < P; ++p) result[static_cast<size_t>(p * D + d)] = out[static_cast<size_t>(d * P + p)];
  return result;
}

}  // namespace pixood
