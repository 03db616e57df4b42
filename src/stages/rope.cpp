// RoPE sin/cos tables, computed in float32 like the reference (coords, angles and cos/sin in fp32).
#include "stages/rope.h"

#include <cmath>
#include <numbers>

#include "core/check.h"

namespace pixood {

RopeTables make_rope_tables(int grid_h, int grid_w, int head_dim, const std::vector<float>& periods) {
  PIXOOD_CHECK(head_dim % 4 == 0 && static_cast<int>(periods.size()) == head_dim / 4,
               "RoPE needs head_dim / 4 = {} periods, got {}", head_dim / 4, periods.size());
  RopeTables t;
  t.grid_h = grid_h;
  t.grid_w = grid_w;
  t.head_dim = head_dim;
  const size_t P = static_cast<size_t>(grid_h) * grid_w, q = static_cast<size_t>(head_dim / 4);
  t.cos.resize(P * head_dim);
  t.sin.resize(P * head_dim);
  const float two_pi = static_cast<float>(2.0 * std::numbers::pi);
  for (int r = 0; r < grid_h; ++r) {
    const float y = 2.0f * ((static_cast<float>(r) + 0.5f) / static_cast<float>(grid_h)) - 1.0f;
    for (int c = 0; c < grid_w; ++c) {
      const float x = 2.0f * ((static_cast<float>(c) + 0.5f) / static_cast<float>(grid_w)) - 1.0f;
      const size_t p = static_cast<size_t>(r) * grid_w + c;
      float* cs = &t.cos[p * head_dim];
      float* sn = &t.sin[p * head_dim];
      for (size_t j = 0; j < q; ++j) {
        const float ay = two_pi * y / periods[j];
        const float ax = two_pi * x / periods[j];
        for (size_t rep : {size_t{0}, static_cast<size_t>(head_dim / 2)}) {
          cs[rep + j] = std::cos(ay);
          sn[rep + j] = std::sin(ay);
          cs[rep + q + j] = std::cos(ax);
          sn[rep + q + j] = std::sin(ax);
        }
      }
    }
  }
  return t;
}

}  // namespace pixood
