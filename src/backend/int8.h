// The int8 quantization arithmetic of Precision::INT8, shared by the host backends: `ref` runs it in plain loops
// (the oracle), `cpu` vectorises the per-token step and must match it bit for bit (docs/int8.md).
//
// Weights W [N, K]: per output channel n, symmetric: s_n = max_k |W[n, k]| / Q_w, q = round(W / s_n) clamped to
// [−Q_w, Q_w] (round half to even). Q_w is 127, or 64 where the CPU's int8 products go through 16-bit pair sums
// that saturate with 8-bit weights (AVX2 / AVX-512 without VNNI: backend/cpu/int8_path.h).
// Activations x [M, K]: per row (token), symmetric, computed on the fly: a = max_k |x[m, k]|, q = round(x · (127 / a))
// clamped to [−127, 127], s_m = a / 127; a row (or weight channel) with a < 1e-30 has s = 0 and q = 0 (127 / a
// would overflow near the bottom of the float range); a row holding a NaN or an infinity has s_m = NaN, so its
// outputs are NaN as in fp32.
// Products: acc[m, n] = Σ_k q_x[m, k] · q_w[n, k] in int32 (exact); y = acc · s_m · s_n + b_n, then the epilogue.
#pragma once
#include <cstdint>
#include <vector>

namespace pixood {

constexpr int kInt8ActivationMax = 127;
constexpr float kInt8TinyRow = 1e-30f;

struct Int8Weights {
  int64_t out_features = 0, in_features = 0;
  int max_q = 127;              // Q_w
  std::vector<int8_t> q;        // [N, K] row-major
  std::vector<float> scale;     // [N]: s_n (0 for an all-zero channel)
};

// w [N, K] f32 → its quantized form. Throws naming the channel when a weight is not finite.
Int8Weights quantize_weights(const float* w, int64_t out_features, int64_t in_features, int max_q);

// One activation row x [K] → q [K], returns s_m (the reference the cpu kernel is tested against).
float quantize_row_reference(const float* x, int64_t k, int8_t* q);

}  // namespace pixood
