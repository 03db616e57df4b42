// The int8 quantization arithmetic (int8.h) in plain loops.
#include "backend/int8.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/check.h"

namespace pixood {

namespace {

// round half to even (the default rounding mode), as the vector kernels' Round.
int8_t quantize(float v, float max_q) { return static_cast<int8_t>(std::clamp(std::nearbyint(v), -max_q, max_q)); }

}  // namespace

Int8Weights quantize_weights(const float* w, int64_t out_features, int64_t in_features, int max_q) {
  PIXOOD_CHECK(max_q >= 1 && max_q <= 127, "int8 weights: Q_w = {} (1..127)", max_q);
  Int8Weights r;
  r.out_features = out_features;
  r.in_features = in_features;
  r.max_q = max_q;
  r.q.resize(static_cast<size_t>(out_features * in_features));
  r.scale.resize(static_cast<size_t>(out_features));
  const auto fq = static_cast<float>(max_q);
  for (int64_t n = 0; n < out_features; ++n) {
    const float* row = w + n * in_features;
    float amax = 0;
    for (int64_t k = 0; k < in_features; ++k) {
      PIXOOD_CHECK(std::isfinite(row[k]), "int8 weights: output channel {} holds {} at input {}", n, row[k], k);
      amax = std::max(amax, std::abs(row[k]));
    }
    int8_t* q = r.q.data() + n * in_features;
    if (amax < kInt8TinyRow) {
      r.scale[static_cast<size_t>(n)] = 0;
      std::fill(q, q + in_features, int8_t{0});
      continue;
    }
    const float s = amax / fq;
    r.scale[static_cast<size_t>(n)] = s;
    for (int64_t k = 0; k < in_features; ++k) q[k] = quantize(row[k] / s, fq);
  }
  return r;
}

float quantize_row_reference(const float* x, int64_t k, int8_t* q) {
  float amax = 0;
  bool finite = true;
  for (int64_t i = 0; i < k; ++i) {
    finite = finite && std::isfinite(x[i]);
    amax = std::max(amax, std::abs(x[i]));
  }
  if (!finite || amax < kInt8TinyRow) {
    std::fill(q, q + k, int8_t{0});
    return finite ? 0.0f : std::numeric_limits<float>::quiet_NaN();
  }
  const auto fq = static_cast<float>(kInt8ActivationMax);
  const float inv = fq / amax;
  for (int64_t i = 0; i < k; ++i) q[i] = quantize(x[i] * inv, fq);
  return amax / fq;
}

}  // namespace pixood
