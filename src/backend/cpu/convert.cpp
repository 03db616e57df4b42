// f32 → bf16 (round to nearest even, NaN kept quiet) on the CPU, vectorised with Highway; bit-exact with
// core/half.h's scalar f32_to_bf16 and with PyTorch's .to(torch.bfloat16). round_to_bf16 keeps the rounded
// values as f32 (the bf16 paths that run on fp32 kernels).
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "backend/cpu/convert.cpp"
#include <hwy/foreach_target.h>  // must precede highway.h
#include <hwy/highway.h>

#include "backend/cpu/bf16-inl.h"

#include <algorithm>

#include "backend/cpu/onednn_context.h"
#include "core/thread_pool.h"
#include "core/half.h"

HWY_BEFORE_NAMESPACE();
namespace pixood::cpu {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

void ToBf16Range(const float* x, uint16_t* out, int64_t n) {
  const hn::ScalableTag<float> df;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(df));
  const int64_t vec_end = n / nl * nl;
  for (int64_t i = 0; i < vec_end; i += nl) StoreBf16(df, hn::LoadU(df, x + i), out + i);
  for (int64_t i = vec_end; i < n; ++i) out[i] = f32_to_bf16(x[i]);
}

void RoundBf16Range(const float* x, float* out, int64_t n) {
  const hn::ScalableTag<float> df;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(df));
  const int64_t vec_end = n / nl * nl;
  for (int64_t i = 0; i < vec_end; i += nl) hn::StoreU(RoundToBf16(df, hn::LoadU(df, x + i)), df, out + i);
  for (int64_t i = vec_end; i < n; ++i) out[i] = bf16_to_f32(f32_to_bf16(x[i]));
}

}  // namespace HWY_NAMESPACE
}  // namespace pixood::cpu
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pixood::cpu {
HWY_EXPORT(ToBf16Range);
HWY_EXPORT(RoundBf16Range);

namespace {

// Runs range(x + i, out + i, len) over n values: serially for small arrays and inside a pool task (the attention
// kernel's per-row and per-tile conversions), else in chunks over the pool.
template <class Out, class Range>
void over_chunks(const float* x, Out* out, int64_t n, Range range) {
  constexpr int64_t kChunk = 1 << 15;
  if (n <= 2 * kChunk || in_pool_task()) return range(x, out, n);
  parallel_blocks(n, kChunk, [&](int64_t lo, int64_t hi) { range(x + lo, out + lo, hi - lo); });
}

}  // namespace

void to_bf16(const float* x, uint16_t* out, int64_t n) {
  over_chunks(x, out, n, [](const float* a, uint16_t* b, int64_t m) { HWY_DYNAMIC_DISPATCH(ToBf16Range)(a, b, m); });
}

void round_to_bf16(const float* x, float* out, int64_t n) {
  over_chunks(x, out, n, [](const float* a, float* b, int64_t m) { HWY_DYNAMIC_DISPATCH(RoundBf16Range)(a, b, m); });
}

}  // namespace pixood::cpu
#endif
