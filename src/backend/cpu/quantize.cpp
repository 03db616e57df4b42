// The vector halves of the int8 linear layers (backend/int8.h): per-token quantization of the activations,
// bit-exact with quantize_row_reference on every Highway target, and the dequantizing epilogue
// y = acc · s_m · s_n + b_n, then exact-erf GELU or the LayerScale residual. Serial: the caller's row blocks run in
// parallel.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "backend/cpu/quantize.cpp"
#include <hwy/foreach_target.h>  // must precede highway.h
#include <hwy/highway.h>

#include "backend/cpu/fast_exp-inl.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "backend/cpu/cpu_kernels.h"
#include "backend/int8.h"

HWY_BEFORE_NAMESPACE();
namespace pixood::cpu {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

void QuantizeRows(const float* x, int64_t rows, int64_t k, int8_t* q, float* scales) {
  const hn::ScalableTag<float> df;
  const hn::RebindToSigned<decltype(df)> di;
  const hn::Rebind<int8_t, decltype(df)> d8;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(df));
  const float fq = static_cast<float>(kInt8ActivationMax);
  for (int64_t m = 0; m < rows; ++m) {
    const float* xr = x + m * k;
    int8_t* qr = q + m * k;
    auto vmax = hn::Zero(df);
    auto bad = hn::Zero(df);  // x · 0 is NaN exactly for NaN and ±Inf
    int64_t i = 0;
    for (; i + nl <= k; i += nl) {
      const auto v = hn::LoadU(df, xr + i);
      vmax = hn::Max(vmax, hn::Abs(v));
      bad = hn::MulAdd(v, hn::Zero(df), bad);
    }
    float amax = hn::GetLane(hn::MaxOfLanes(df, vmax));
    bool finite = !std::isnan(hn::GetLane(hn::SumOfLanes(df, bad)));
    for (; i < k; ++i) {
      finite = finite && std::isfinite(xr[i]);
      amax = std::max(amax, std::abs(xr[i]));
    }
    if (!finite || amax < kInt8TinyRow) {
      std::fill(qr, qr + k, int8_t{0});
      scales[m] = finite ? 0.0f : std::numeric_limits<float>::quiet_NaN();
      continue;
    }
    const float inv = fq / amax;
    const auto vinv = hn::Set(df, inv), hi = hn::Set(df, fq), lo = hn::Set(df, -fq);
    i = 0;
    for (; i + nl <= k; i += nl) {
      const auto r = hn::Min(hn::Max(hn::Round(hn::Mul(hn::LoadU(df, xr + i), vinv)), lo), hi);
      hn::StoreU(hn::DemoteTo(d8, hn::ConvertTo(di, r)), d8, qr + i);
    }
    for (; i < k; ++i) qr[i] = static_cast<int8_t>(std::clamp(std::nearbyint(xr[i] * inv), -fq, fq));
    scales[m] = amax / fq;
  }
}

// 0.5·v·(1 + erf(v/√2)) with erfc(z) = t·P(t)·e^(−z²), t = 1/(1 + p·z) (Abramowitz & Stegun 7.1.26, |error of
// erf| ≤ 1.5e-7): for v < 0 the factor is erfc(|v|/√2) itself, so the tail keeps its relative accuracy.
template <class DF>
HWY_INLINE hn::Vec<DF> GeluErf(DF df, hn::Vec<DF> v) {
  const auto z = hn::Mul(hn::Abs(v), hn::Set(df, 0.70710678118654752f));
  const auto t = hn::Div(hn::Set(df, 1.0f), hn::MulAdd(z, hn::Set(df, 0.3275911f), hn::Set(df, 1.0f)));
  auto p = hn::Set(df, 1.061405429f);
  p = hn::MulAdd(p, t, hn::Set(df, -1.453152027f));
  p = hn::MulAdd(p, t, hn::Set(df, 1.421413741f));
  p = hn::MulAdd(p, t, hn::Set(df, -0.284496736f));
  p = hn::MulAdd(p, t, hn::Set(df, 0.254829592f));
  const auto erfc = hn::Mul(hn::Mul(p, t), ExpNonPositive(df, hn::Neg(hn::Mul(z, z))));
  const auto factor = hn::IfThenElse(hn::Lt(v, hn::Zero(df)), erfc, hn::Sub(hn::Set(df, 2.0f), erfc));
  return hn::Mul(hn::Mul(hn::Set(df, 0.5f), v), factor);
}

void DequantizeRows(const int32_t* acc, int64_t rows, int64_t n, const float* row_scales, const float* col_scales,
                    const float* bias, int kind, const float* gamma, float* y) {
  const hn::ScalableTag<float> df;
  const hn::RebindToSigned<decltype(df)> di;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(df));
  const auto e = static_cast<Epilogue::Kind>(kind);
  for (int64_t m = 0; m < rows; ++m) {
    const int32_t* a = acc + m * n;
    float* out = y + m * n;
    const float s = row_scales[m];
    const auto vs = hn::Set(df, s);
    int64_t j = 0;
    for (; j + nl <= n; j += nl) {
      const auto scale = hn::Mul(vs, hn::LoadU(df, col_scales + j));
      const auto b = bias ? hn::LoadU(df, bias + j) : hn::Zero(df);
      const auto v = hn::MulAdd(hn::ConvertTo(df, hn::LoadU(di, a + j)), scale, b);
      if (e == Epilogue::Kind::Gelu) {
        hn::StoreU(GeluErf(df, v), df, out + j);
      } else if (e == Epilogue::Kind::ScaledResidual) {
        hn::StoreU(hn::MulAdd(hn::LoadU(df, gamma + j), v, hn::LoadU(df, out + j)), df, out + j);
      } else {
        hn::StoreU(v, df, out + j);
      }
    }
    for (; j < n; ++j) {
      const float v = static_cast<float>(a[j]) * (s * col_scales[j]) + (bias ? bias[j] : 0.0f);
      if (e == Epilogue::Kind::Gelu) {
        out[j] = 0.5f * v * (1.0f + std::erf(v * 0.70710678118654752f));
      } else if (e == Epilogue::Kind::ScaledResidual) {
        out[j] += gamma[j] * v;
      } else {
        out[j] = v;
      }
    }
  }
}

}  // namespace HWY_NAMESPACE
}  // namespace pixood::cpu
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pixood::cpu {
HWY_EXPORT(QuantizeRows);
HWY_EXPORT(DequantizeRows);

void quantize_rows(const float* x, int64_t rows, int64_t k, int8_t* q, float* scales) {
  HWY_DYNAMIC_DISPATCH(QuantizeRows)(x, rows, k, q, scales);
}

void dequantize_rows(const int32_t* acc, int64_t rows, int64_t n, const float* row_scales, const float* col_scales,
                     const float* bias, const Epilogue& epilogue, float* y) {
  HWY_DYNAMIC_DISPATCH(DequantizeRows)(acc, rows, n, row_scales, col_scales, bias, static_cast<int>(epilogue.kind),
                                       epilogue.gamma, y);
}

}  // namespace pixood::cpu
#endif
