// Finiteness of tensor values: a NaN or Inf weight is refused at load, not found in a map of NaNs later.
#pragma once
#include <cstdint>
#include <optional>
#include <string>

#include "core/tensor.h"

namespace pixood {

// The index of the first NaN or ±Inf element of a floating tensor (F64, F32, F16, BF16); nullopt when all are
// finite or the dtype is not floating.
std::optional<int64_t> first_non_finite(const Tensor& t);
// Throws "<file>: tensor '<name>' holds NaN/Inf (element i of shape [..])" when one is not finite.
void check_finite(const Tensor& t, const std::string& name, const std::string& file);

}  // namespace pixood
