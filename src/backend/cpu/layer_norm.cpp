// LayerNorm on the CPU: one pass for the moments (float, as PyTorch's CPU kernel), one to normalise; vectorised
// with Highway, blocks of rows in parallel (core/thread_pool.h).
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "backend/cpu/layer_norm.cpp"
#include <hwy/foreach_target.h>  // must precede highway.h
#include <hwy/highway.h>

#include <cmath>

#include "backend/cpu/cpu_kernels.h"
#include "core/thread_pool.h"

HWY_BEFORE_NAMESPACE();
namespace pixood::cpu {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

void LayerNormRows(const float* x, int64_t rows, int64_t dim, const float* w, const float* b, float eps, float* y,
                   int64_t y_stride) {
  const hn::ScalableTag<float> d;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(d));
  parallel_blocks(rows, block_size_for(rows, 16), [&](int64_t lo, int64_t hi) HWY_ATTR {
    for (int64_t m = lo; m < hi; ++m) {
      const float* xr = x + m * dim;
      float* yr = y + m * y_stride;
      auto sum = hn::Zero(d);
      int64_t i = 0;
      for (; i + nl <= dim; i += nl) sum = hn::Add(sum, hn::LoadU(d, xr + i));
      float s = hn::GetLane(hn::SumOfLanes(d, sum));
      for (; i < dim; ++i) s += xr[i];
      const float mean = s / static_cast<float>(dim);
      // Centred second pass: exact enough in float and immune to the cancellation of E[x²] − E[x]².
      const auto vmean = hn::Set(d, mean);
      auto sq = hn::Zero(d);
      i = 0;
      for (; i + nl <= dim; i += nl) {
        const auto c = hn::Sub(hn::LoadU(d, xr + i), vmean);
        sq = hn::MulAdd(c, c, sq);
      }
      float v = hn::GetLane(hn::SumOfLanes(d, sq));
      for (; i < dim; ++i) v += (xr[i] - mean) * (xr[i] - mean);
      const float inv = 1.0f / std::sqrt(v / static_cast<float>(dim) + eps);
      const auto vinv = hn::Set(d, inv);
      i = 0;
      for (; i + nl <= dim; i += nl) {
        const auto c = hn::Mul(hn::Sub(hn::LoadU(d, xr + i), vmean), vinv);
        hn::StoreU(hn::MulAdd(c, hn::LoadU(d, w + i), hn::LoadU(d, b + i)), d, yr + i);
      }
      for (; i < dim; ++i) yr[i] = (xr[i] - mean) * inv * w[i] + b[i];
    }
  });
}

}  // namespace HWY_NAMESPACE
}  // namespace pixood::cpu
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pixood::cpu {
HWY_EXPORT(LayerNormRows);

void layer_norm(const LayerNormArgs& a) {
  HWY_DYNAMIC_DISPATCH(LayerNormRows)(a.x, a.rows, a.dim, a.weight, a.bias, a.eps, a.y, a.y_pitch());
}

}  // namespace pixood::cpu
#endif
