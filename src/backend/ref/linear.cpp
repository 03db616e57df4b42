// Reference Linear layer with epilogues.
#include <cmath>

#include "backend/ref/ref_kernels.h"

namespace pixood::ref {

double gelu_erf(double x) { return 0.5 * x * (1.0 + std::erf(x / std::sqrt(2.0))); }

void linear(const float* weight, const float* bias, int64_t out_features, int64_t in_features, const float* x,
            int64_t rows, float* y, const Epilogue& epilogue) {
  for (int64_t m = 0; m < rows; ++m) {
    for (int64_t n = 0; n < out_features; ++n) {
      double acc = bias ? bias[n] : 0.0;
      const float* w = weight + n * in_features;
      const float* xr = x + m * in_features;
      for (int64_t k = 0; k < in_features; ++k) acc += static_cast<double>(xr[k]) * w[k];
      float& out = y[m * out_features + n];
      switch (epilogue.kind) {
        case Epilogue::Kind::None: out = static_cast<float>(acc); break;
        case Epilogue::Kind::Gelu: out = static_cast<float>(gelu_erf(acc)); break;
        case Epilogue::Kind::ScaledResidual:
          out = static_cast<float>(static_cast<double>(out) + static_cast<double>(epilogue.gamma[n]) * acc);
          break;
      }
    }
  }
}

}  // namespace pixood::ref
