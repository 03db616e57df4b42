// f32 → bf16 rounding of one vector (round to nearest even, NaN kept quiet), per Highway target: included by
// the kernels that write or round to bf16 (convert.cpp, attention.cpp) inside their HWY_NAMESPACE.
#if defined(PIXOOD_CPU_BF16_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef PIXOOD_CPU_BF16_INL_H_
#undef PIXOOD_CPU_BF16_INL_H_
#else
#define PIXOOD_CPU_BF16_INL_H_
#endif

#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
namespace pixood::cpu {
namespace HWY_NAMESPACE {

// The bf16 bits of the lanes of v (round to nearest even, NaN kept quiet), in the low half of each lane.
template <class DF>
HWY_INLINE hwy::HWY_NAMESPACE::Vec<hwy::HWY_NAMESPACE::RebindToUnsigned<DF>> Bf16Bits(DF df,
                                                                                     hwy::HWY_NAMESPACE::Vec<DF> v) {
  namespace hn = hwy::HWY_NAMESPACE;
  const hn::RebindToUnsigned<DF> du;
  const auto bits = hn::BitCast(du, v);
  const auto lsb = hn::And(hn::ShiftRight<16>(bits), hn::Set(du, 1u));
  const auto rounded = hn::ShiftRight<16>(hn::Add(bits, hn::Add(lsb, hn::Set(du, 0x7fffu))));
  const auto quiet_nan = hn::Or(hn::ShiftRight<16>(bits), hn::Set(du, 0x40u));
  return hn::IfThenElse(hn::RebindMask(du, hn::IsNaN(v)), quiet_nan, rounded);
}

// Stores the bf16 bits of the lanes of v at out (Lanes(df) values).
template <class DF>
HWY_INLINE void StoreBf16(DF df, hwy::HWY_NAMESPACE::Vec<DF> v, uint16_t* HWY_RESTRICT out) {
  namespace hn = hwy::HWY_NAMESPACE;
  const hn::RebindToSigned<DF> di;
  const hn::Rebind<uint16_t, DF> d16;
  hn::StoreU(hn::DemoteTo(d16, hn::BitCast(di, Bf16Bits(df, v))), d16, out);
}

// v rounded to the nearest bf16, kept as f32 (the low 16 bits zero): the operands of the bf16 paths that run on
// fp32 kernels. Products of two such values are exact in f32.
template <class DF>
HWY_INLINE hwy::HWY_NAMESPACE::Vec<DF> RoundToBf16(DF df, hwy::HWY_NAMESPACE::Vec<DF> v) {
  namespace hn = hwy::HWY_NAMESPACE;
  return hn::BitCast(df, hn::ShiftLeft<16>(Bf16Bits(df, v)));
}

}  // namespace HWY_NAMESPACE
}  // namespace pixood::cpu
HWY_AFTER_NAMESPACE();

#endif  // PIXOOD_CPU_BF16_INL_H_
