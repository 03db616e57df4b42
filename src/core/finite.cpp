// Finiteness by exponent bits: the same test for every float width, no conversion.
#include "core/finite.h"

#include <cmath>
#include <cstring>

#include "core/check.h"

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

}  // namespace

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
