// Finiteness by exponent bits: the same test for every float width, no conversion.
#include "core/finite.h"

#include <cmath>
#include <cstring>

#include "core/check.h"
#include "core/half.h"

namespace pixood {

namespace {

// All exponent bits set means Inf or NaN, in every IEEE format.
template <class U>
std::optional<int64_t> scan(const Tensor& t, U exponent_mask) {
  const auto* p = static_cast<const unsigned char*>(t.data());
  const int64_t n = t.numel();
  for (int64_t i = 0; i < n; ++i) {
    U v;
    std::memcpy(&v, p + static_cast<size_t>(i) * sizeof(U), sizeof(U));
    if ((v & exponent_mask) == exponent_mask) return i;
  }
  return std::nullopt;
}

// |v| > bound (or NaN/Inf) on the bits: for IEEE formats, the magnitude bits order as the magnitudes do.
template <class U, class F>
std::optional<int64_t> scan_above(const Tensor& t, U magnitude_mask, F bound) {
  U limit;
  std::memcpy(&limit, &bound, sizeof(U));
  const auto* p = static_cast<const unsigned char*>(t.data());
  const int64_t n = t.numel();
  for (int64_t i = 0; i < n; ++i) {
    U v;
    std::memcpy(&v, p + static_cast<size_t>(i) * sizeof(U), sizeof(U));
    if ((v & magnitude_mask) > limit) return i;
  }
  return std::nullopt;
}

template <class F>
std::optional<int64_t> scan_half(const Tensor& t, F to_float, double bound) {
  const auto* p = static_cast<const uint16_t*>(t.data());
  for (int64_t i = 0; i < t.numel(); ++i) {
    const float v = to_float(p[i]);
    if (!(std::fabs(v) <= bound)) return i;
  }
  return std::nullopt;
}

}  // namespace

std::optional<int64_t> first_outside(const Tensor& t, double bound) {
  if (t.numel() == 0 || t.data() == nullptr) return std::nullopt;
  switch (t.dtype()) {
    case DType::F64: return scan_above<uint64_t>(t, 0x7fffffffffffffffULL, bound);
    case DType::F32: return scan_above<uint32_t>(t, 0x7fffffffU, static_cast<float>(bound));
    case DType::F16: return scan_half(t, f16_to_f32, bound);
    case DType::BF16: return scan_half(t, bf16_to_f32, bound);
    default: return std::nullopt;
  }
}

double element_value(const Tensor& t, int64_t i) {
  const auto* p = static_cast<const unsigned char*>(t.data()) + static_cast<size_t>(i) * dtype_size(t.dtype());
  double d = 0;
  float f = 0;
  uint16_t h = 0;
  switch (t.dtype()) {
    case DType::F64: std::memcpy(&d, p, sizeof d); return d;
    case DType::F32: std::memcpy(&f, p, sizeof f); return f;
    case DType::F16: std::memcpy(&h, p, sizeof h); return f16_to_f32(h);
    case DType::BF16: std::memcpy(&h, p, sizeof h); return bf16_to_f32(h);
    default: return 0;
  }
}

void check_weight_values(const Tensor& t, const std::string& name, const std::string& file) {
  // One pass: the first element that is NaN, Inf or too large (a NaN before it would have been found first).
  const std::optional<int64_t> i = first_outside(t, kMaxWeightMagnitude);
  if (!i) return;
  const double v = element_value(t, *i);
  PIXOOD_CHECK(std::isfinite(v), "{}: tensor '{}' holds NaN or Inf (element {} of {} {}); weights must be finite", file,
               name, *i, dtype_name(t.dtype()), shape_str(t.shape()));
  fail("{}: tensor '{}' holds {:g} (element {} of {} {}): beyond ±{:g}, a weight this large overflows float32 in the "
       "forward pass (a corrupt or mis-scaled file)",
       file, name, v, *i, dtype_name(t.dtype()), shape_str(t.shape()), kMaxWeightMagnitude);
}

std::optional<int64_t> first_non_finite(const Tensor& t) {
  if (t.numel() == 0 || t.data() == nullptr) return std::nullopt;
  switch (t.dtype()) {
    case DType::F64: return scan<uint64_t>(t, 0x7ff0000000000000ULL);
    case DType::F32: return scan<uint32_t>(t, 0x7f800000U);
    case DType::F16: return scan<uint16_t>(t, static_cast<uint16_t>(0x7c00));
    case DType::BF16: return scan<uint16_t>(t, static_cast<uint16_t>(0x7f80));
    default: return std::nullopt;
  }
}

void check_finite(const Tensor& t, const std::string& name, const std::string& file) {
  const std::optional<int64_t> i = first_non_finite(t);
  PIXOOD_CHECK(!i.has_value(), "{}: tensor '{}' holds NaN or Inf (element {} of {} {}); weights must be finite", file,
               name, i.value_or(0), dtype_name(t.dtype()), shape_str(t.shape()));
}

}  // namespace pixood
