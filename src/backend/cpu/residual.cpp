// The LayerScale residual y += γ ⊙ t on the CPU (Highway), for linear layers whose GEMM cannot fuse it: oneDNN 2.6
// on AVX2 has no matmul with the binary-mul + sum post-ops and would fall back to its reference kernel.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "backend/cpu/residual.cpp"
#include <hwy/foreach_target.h>  // must precede highway.h
#include <hwy/highway.h>

#include "backend/cpu/cpu_kernels.h"

HWY_BEFORE_NAMESPACE();
namespace pixood::cpu {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

void AddScaledRows(const float* t, const float* gamma, int64_t rows, int64_t n, float* y) {
  const hn::ScalableTag<float> d;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(d));
#pragma omp parallel for schedule(static)
  for (int64_t r = 0; r < rows; ++r) {
    const float* tr = t + r * n;
    float* yr = y + r * n;
    int64_t j = 0;
    for (; j + nl <= n; j += nl) {
      hn::StoreU(hn::MulAdd(hn::LoadU(d, gamma + j), hn::LoadU(d, tr + j), hn::LoadU(d, yr + j)), d, yr + j);
    }
    for (; j < n; ++j) yr[j] += gamma[j] * tr[j];
  }
}

}  // namespace HWY_NAMESPACE
}  // namespace pixood::cpu
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pixood::cpu {
HWY_EXPORT(AddScaledRows);

void add_scaled_rows(const float* t, const float* gamma, int64_t rows, int64_t n, float* y) {
  HWY_DYNAMIC_DISPATCH(AddScaledRows)(t, gamma, rows, n, y);
}

}  // namespace pixood::cpu
#endif
