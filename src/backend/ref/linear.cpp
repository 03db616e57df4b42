// Reference Linear layer with epilogues.
#include <cmath>
#include <limits>
#include <vector>

#include "core/check.h"

#include "backend/ref/ref_kernels.h"

namespace pixood::ref {

double gelu_erf(double x) { return 0.5 * x * (1.0 + std::erf(x / std::sqrt(2.0))); }

namespace {

void apply(const Epilogue& e, int64_t n, double value, float& out) {
  switch (e.kind) {
    case Epilogue::Kind::None: out = static_cast<float>(value); break;
    case Epilogue::Kind::Gelu: out = static_cast<float>(gelu_erf(value)); break;
    case Epilogue::Kind::ScaledResidual:
      out = static_cast<float>(static_cast<double>(out) + static_cast<double>(e.gamma[n]) * value);
      break;
  }
}

}  // namespace

void linear(const float* weight, const float* bias, int64_t out_features, int64_t in_features, const float* x,
            int64_t rows, float* y, const Epilogue& epilogue) {
  for (int64_t m = 0; m < rows; ++m) {
    for (int64_t n = 0; n < out_features; ++n) {
      double acc = bias ? bias[n] : 0.0;
      const float* w = weight + n * in_features;
      const float* xr = x + m * in_features;
      for (int64_t k = 0; k < in_features; ++k) acc += static_cast<double>(xr[k]) * w[k];
      apply(epilogue, n, acc, y[m * out_features + n]);
    }
  }
}

void linear_int8(const Int8Weights& w, const float* bias, const float* x, int64_t rows, float* y,
                 const Epilogue& epilogue, int32_t* acc_out) {
  const int64_t K = w.in_features, N = w.out_features;
  std::vector<int8_t> q(static_cast<size_t>(K));
  for (int64_t m = 0; m < rows; ++m) {
    const double s_m = quantize_row_reference(x + m * K, K, q.data());
    for (int64_t n = 0; n < N; ++n) {
      const int8_t* qw = w.q.data() + n * K;
      int64_t acc = 0;
      for (int64_t k = 0; k < K; ++k) acc += int64_t{q[static_cast<size_t>(k)]} * qw[k];
      PIXOOD_CHECK(acc >= std::numeric_limits<int32_t>::min() && acc <= std::numeric_limits<int32_t>::max(),
                   "int8 linear: a product of {} terms overflows int32", K);
      if (acc_out) acc_out[m * N + n] = static_cast<int32_t>(acc);
      const double value = static_cast<double>(acc) * s_m * w.scale[static_cast<size_t>(n)] + (bias ? bias[n] : 0.0);
      apply(epilogue, n, value, y[m * N + n]);
    }
  }
}

}  // namespace pixood::ref
