// Refusals every caller of a backend shares, one message each: a precision it does not compute in, the LUT
// variant on a model without a LUT.
#pragma once
#include <string_view>

#include "backend/backend.h"

namespace pixood {

// Throws "the <backend> backend does not compute in <p> on this machine (it has: fp32, ...)" unless
// backend.supports(precision).
void require_precision(const Backend& backend, Precision precision);

// Throws "<what>: the model has no LUT for scoring 'lut' (use exact or baseline)" for variant Lut without one.
void require_lut(bool has_lut, Scoring variant, std::string_view what);

}  // namespace pixood
