// f32 → bf16 (round to nearest even, NaN kept quiet) on the CPU, vectorised with Highway; bit-exact with
// core/half.h's scalar f32_to_bf16 and with PyTorch's .to(torch.bfloat16).
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "backend/cpu/convert.cpp"
#include <hwy/foreach_target.h>  // must precede highway.h
#include <hwy/highway.h>

#include "backend/cpu/onednn_context.h"
#include "core/half.h"

HWY_BEFORE_NAMESPACE();
namespace pixood::cpu {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

void ToBf16(const float* x, uint16_t* out, int64_t n) {
  const hn::ScalableTag<float> df;
  const hn::RebindToUnsigned<decltype(df)> du;
  const hn::RebindToSigned<decltype(df)> di;
  const hn::Rebind<uint16_t, decltype(df)> d16;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(df));
  const int64_t vec_end = n / nl * nl;
#pragma omp parallel for schedule(static) if (n > 1 << 16)
  for (int64_t i = 0; i < vec_end; i += nl) {
    const auto v = hn::LoadU(df, x + i);
    auto bits = hn::BitCast(du, v);
    const auto lsb = hn::And(hn::ShiftRight<16>(bits), hn::Set(du, 1u));
    auto rounded = hn::ShiftRight<16>(hn::Add(bits, hn::Add(lsb, hn::Set(du, 0x7fffu))));
    const auto quiet_nan = hn::Or(hn::ShiftRight<16>(bits), hn::Set(du, 0x40u));
    rounded = hn::IfThenElse(hn::RebindMask(du, hn::IsNaN(v)), quiet_nan, rounded);
    hn::StoreU(hn::DemoteTo(d16, hn::BitCast(di, rounded)), d16, out + i);
  }
  for (int64_t i = vec_end; i < n; ++i) out[i] = f32_to_bf16(x[i]);
}

}  // namespace HWY_NAMESPACE
}  // namespace pixood::cpu
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pixood::cpu {
HWY_EXPORT(ToBf16);

void to_bf16(const float* x, uint16_t* out, int64_t n) { HWY_DYNAMIC_DISPATCH(ToBf16)(x, out, n); }

}  // namespace pixood::cpu
#endif
