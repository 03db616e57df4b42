// e^x for x ≤ 0, the softmax numerators after the row maximum is subtracted, per Highway target: included inside
// HWY_NAMESPACE by the kernels that need it (attention.cpp).
//
// e^x = 2^n · e^r with n = round(x / ln 2) (a magic-number round that leaves n + 127 in the low bits, so 2^n is
// one shift), r = x − n·ln 2 in two FMAs (ln 2 split as in Cody–Waite, |r| ≤ ln 2 / 2), and e^r by the degree-5
// polynomial of Cephes' expf (r + r²·p(r) + 1). About 14 vector operations against Highway's Exp's 20, no
// int↔float conversions. Accuracy (tests/backend, against double exp over [−87, 0]): relative error ≤ 2e-7
// (measured 8.3e-8, under 1 ulp). x < −87 (e^x below 1.7e-38) gives 0 instead of a tiny normal or subnormal value; positive x is not
// supported (the softmax never passes one: x = s − max s).
#if defined(PIXOOD_CPU_FAST_EXP_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef PIXOOD_CPU_FAST_EXP_INL_H_
#undef PIXOOD_CPU_FAST_EXP_INL_H_
#else
#define PIXOOD_CPU_FAST_EXP_INL_H_
#endif

#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
namespace pixood::cpu {
namespace HWY_NAMESPACE {

template <class DF>
HWY_INLINE hwy::HWY_NAMESPACE::Vec<DF> ExpNonPositive(DF df, hwy::HWY_NAMESPACE::Vec<DF> x) {
  namespace hn = hwy::HWY_NAMESPACE;
  const hn::RebindToUnsigned<DF> du;
  // 1.5·2^23 + 127: adding it rounds x/ln2 to an integer n (to nearest) and leaves n + 127 in the low mantissa bits.
  const auto magic = hn::Set(df, 12583039.0f);
  const auto t = hn::MulAdd(x, hn::Set(df, 1.44269504088896341f), magic);
  const auto n = hn::Sub(t, magic);
  auto r = hn::MulAdd(n, hn::Set(df, -0.693359375f), x);
  r = hn::MulAdd(n, hn::Set(df, 2.12194440e-4f), r);
  auto p = hn::Set(df, 1.9875691500e-4f);
  p = hn::MulAdd(p, r, hn::Set(df, 1.3981999507e-3f));
  p = hn::MulAdd(p, r, hn::Set(df, 8.3334519073e-3f));
  p = hn::MulAdd(p, r, hn::Set(df, 4.1665795894e-2f));
  p = hn::MulAdd(p, r, hn::Set(df, 1.6666665459e-1f));
  p = hn::MulAdd(p, r, hn::Set(df, 5.0000001201e-1f));
  const auto er = hn::Add(hn::MulAdd(p, hn::Mul(r, r), r), hn::Set(df, 1.0f));
  const auto pow2n = hn::BitCast(df, hn::ShiftLeft<23>(hn::BitCast(du, t)));
  return hn::IfThenZeroElse(hn::Lt(x, hn::Set(df, -87.0f)), hn::Mul(er, pow2n));
}

}  // namespace HWY_NAMESPACE
}  // namespace pixood::cpu
HWY_AFTER_NAMESPACE();

#endif  // PIXOOD_CPU_FAST_EXP_INL_H_
