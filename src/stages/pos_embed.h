// DINOv2's learned position grid resampled to an input's patch grid, exactly as PyTorch's bicubic interpolate
// does in each of the three reference variants (docs/vit.md#dinov2-position-grid).
#pragma once
#include <vector>

#include "core/tensor.h"
#include "model/arch.h"

namespace pixood {

// pos_embed [1 + G·G, D] → patch position embeddings [gh·gw, D] (row-major grid). The stored grid is used as is
// when gh = gw = G (the references' square-input shortcut).
std::vector<float> interpolate_pos_embed(const Tensor& pos_embed, int grid, int grid_h, int grid_w, PosInterp mode,
                                         double offset);

}  // namespace pixood
