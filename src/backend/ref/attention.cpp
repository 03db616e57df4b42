// Reference multi-head attention with optional 2-D RoPE (rotate-half layout, prefix tokens unrotated).
#include <algorithm>
#include <cmath>
#include <vector>

#include "backend/ref/ref_kernels.h"

namespace pixood::ref {

namespace {

// Rotate-half RoPE of one head vector: dims (m, m + d/2) rotate by angle m.
void rotate(const float* v, const float* cos, const float* sin, int d, double* out) {
  const int half = d / 2;
  for (int m = 0; m < half; ++m) {
    out[m] = static_cast<double>(v[m]) * cos[m] - static_cast<double>(v[m + half]) * sin[m];
    out[m + half] = static_cast<double>(v[m + half]) * cos[m + half] + static_cast<double>(v[m]) * sin[m + half];
  }
}

}  // namespace

void attention(const float* qkv, const AttentionShape& s, float* out) {
  const int64_t N = s.tokens;
  const int H = s.heads, d = s.head_dim;
  const int64_t D = static_cast<int64_t>(H) * d, stride = 3 * D;
  const double scale = 1.0 / std::sqrt(static_cast<double>(d));
  std::vector<double> q(static_cast<size_t>(N * d)), k(static_cast<size_t>(N * d)), scores(static_cast<size_t>(N));
  for (int h = 0; h < H; ++h) {
    for (int64_t t = 0; t < N; ++t) {
      const float* qt = qkv + t * stride + h * d;
      const float* kt = qkv + t * stride + D + h * d;
      if (s.rope_cos && t >= s.prefix) {
        const float* c = s.rope_cos + (t - s.prefix) * d;
        const float* sn = s.rope_sin + (t - s.prefix) * d;
        rotate(qt, c, sn, d, &q[static_cast<size_t>(t * d)]);
        rotate(kt, c, sn, d, &k[static_cast<size_t>(t * d)]);
      } else {
        for (int j = 0; j < d; ++j) {
          q[static_cast<size_t>(t * d + j)] = qt[j];
          k[static_cast<size_t>(t * d + j)] = kt[j];
        }
      }
    }
    for (int64_t i = 0; i < N; ++i) {
      double mx = -INFINITY;
      for (int64_t j = 0; j < N; ++j) {
        double acc = 0;
        for (int c = 0; c < d; ++c) acc += q[static_cast<size_t>(i * d + c)] * k[static_cast<size_t>(j * d + c)];
        scores[static_cast<size_t>(j)] = acc * scale;
        mx = std::max(mx, acc * scale);
      }
      double sum = 0;
      for (int64_t j = 0; j < N; ++j) {
        scores[static_cast<size_t>(j)] = std::exp(scores[static_cast<size_t>(j)] - mx);
        sum += scores[static_cast<size_t>(j)];
      }
      for (int c = 0; c < d; ++c) {
        double acc = 0;
        for (int64_t j = 0; j < N; ++j) acc += scores[static_cast<size_t>(j)] * qkv[j * stride + 2 * D + h * d + c];
        out[i * D + h * d + c] = static_cast<float>(acc / sum);
      }
    }
  }
}

}  // namespace pixood::ref
