// The backbone's prepared-weight and plan types: the patch grid rule, plan sizes, the tap check.
#include "backend/backbone_model.h"

#include <algorithm>

#include "core/check.h"

namespace pixood {

PatchGrid PreparedBackbone::grid_for(int height, int width) const {
  const int p = arch.patch;
  PIXOOD_CHECK(height >= p && width >= p, "input {}x{} (W x H) is smaller than one {}x{} patch", width, height, p, p);
  // The original DINOv2 asserts divisibility; DINOv3's patch conv floors the remainder away.
  PIXOOD_CHECK(arch.family == Family::DINOv3 || (height % p == 0 && width % p == 0),
               "input {}x{} (W x H): DINOv2 needs both sides to be multiples of the patch size {}", width, height, p);
  return PatchGrid{height / p, width / p};
}

size_t BackbonePlan::bytes() const {
  size_t b = 0;
  for (const Buffer* x : {&patches, &pos_patch, &rope_cos, &rope_sin, &this->x, &h, &qkv, &attn, &ffn, &ffn_gated})
    b += x->bytes();
  return b;
}

int last_tap_block(const ArchConfig& a, std::span<const int> taps) {
  PIXOOD_CHECK(!taps.empty(), "no taps requested");
  int last = -1;
  for (int t : taps) {
    PIXOOD_CHECK(t >= 0 && t < a.depth, "tap {} is out of range: {} has blocks 0..{}", t, a.name, a.depth - 1);
    last = std::max(last, t);
  }
  return last;
}

}  // namespace pixood
