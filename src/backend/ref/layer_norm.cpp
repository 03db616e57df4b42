// Reference LayerNorm (biased variance, as torch.nn.LayerNorm).
#include <cmath>

#include "backend/ref/ref_kernels.h"

namespace pixood::ref {

void layer_norm(const LayerNormArgs& a) {
  const float *x = a.x, *weight = a.weight, *bias = a.bias;
  const int64_t rows = a.rows, dim = a.dim, y_stride = a.y_pitch();
  const float eps = a.eps;
  float* y = a.y;
  for (int64_t m = 0; m < rows; ++m) {
    const float* xr = x + m * dim;
    double mean = 0;
    for (int64_t i = 0; i < dim; ++i) mean += xr[i];
    mean /= static_cast<double>(dim);
    double var = 0;
    for (int64_t i = 0; i < dim; ++i) var += (xr[i] - mean) * (xr[i] - mean);
    var /= static_cast<double>(dim);
    const double inv = 1.0 / std::sqrt(var + static_cast<double>(eps));
    float* yr = y + m * y_stride;
    for (int64_t i = 0; i < dim; ++i) {
      yr[i] = static_cast<float>((xr[i] - mean) * inv * weight[i] + bias[i]);
    }
  }
}

}  // namespace pixood::ref
