// Reference SwiGLU gate.
#include <cmath>

#include "backend/ref/ref_kernels.h"

namespace pixood::ref {

void swiglu(const float* x12, int64_t rows, int64_t hidden, float* out) {
  for (int64_t m = 0; m < rows; ++m) {
    for (int64_t i = 0; i < hidden; ++i) {
      const double a = x12[m * 2 * hidden + i], b = x12[m * 2 * hidden + hidden + i];
      out[m * hidden + i] = static_cast<float>(a / (1.0 + std::exp(-a)) * b);
    }
  }
}

}  // namespace pixood::ref
