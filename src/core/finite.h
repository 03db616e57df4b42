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

// The largest weight magnitude pixood accepts. Trained ViT and head weights stay within a few hundred (an fp16
// checkpoint cannot exceed 65504); a finite 3e38 passes a NaN check but overflows the first matrix product, giving
// maps of NaN. 1e6 leaves room for any real model.
inline constexpr double kMaxWeightMagnitude = 1e6;
// The index of the first element that is NaN, ±Inf or beyond ±bound (floating dtypes; nullopt otherwise).
std::optional<int64_t> first_outside(const Tensor& t, double bound);
// Finite and within ±kMaxWeightMagnitude, else "<file>: tensor '<name>' holds NaN or Inf (element i ...)" or
// "... holds <v> (element i of ...): beyond ±1e6, ...".
void check_weight_values(const Tensor& t, const std::string& name, const std::string& file);
// Element i of a floating tensor as a double (for messages).
double element_value(const Tensor& t, int64_t i);

}  // namespace pixood
