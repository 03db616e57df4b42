// SwiGLU gate on the CPU (Highway): out = silu(gate) ⊙ up.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "backend/cpu/activation.cpp"
#include <hwy/foreach_target.h>  // must precede highway.h
#include <hwy/highway.h>
#include <hwy/contrib/math/math-inl.h>

#include <cmath>

#include "backend/cpu/cpu_kernels.h"
#include "core/thread_pool.h"

HWY_BEFORE_NAMESPACE();
namespace pixood::cpu {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

void SwigluRows(const float* x12, int64_t rows, int64_t hidden, float* out) {
  const hn::ScalableTag<float> d;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(d));
  parallel_blocks(rows, block_size_for(rows, 8), [&](int64_t lo, int64_t hi) HWY_ATTR {
    for (int64_t m = lo; m < hi; ++m) {
      const float* gate = x12 + m * 2 * hidden;
      const float* up = gate + hidden;
      float* o = out + m * hidden;
      int64_t i = 0;
      const auto one = hn::Set(d, 1.0f);
      for (; i + nl <= hidden; i += nl) {
        const auto g = hn::LoadU(d, gate + i);
        const auto sig = hn::Div(one, hn::Add(one, hn::Exp(d, hn::Neg(g))));
        hn::StoreU(hn::Mul(hn::Mul(g, sig), hn::LoadU(d, up + i)), d, o + i);
      }
      for (; i < hidden; ++i) o[i] = gate[i] / (1.0f + std::exp(-gate[i])) * up[i];
    }
  });
}

}  // namespace HWY_NAMESPACE
}  // namespace pixood::cpu
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pixood::cpu {
HWY_EXPORT(SwigluRows);

void swiglu(const float* x12, int64_t rows, int64_t hidden, float* out) {
  HWY_DYNAMIC_DISPATCH(SwigluRows)(x12, rows, hidden, out);
}

}  // namespace pixood::cpu
#endif
