// Reference per-class nearest-prototype squared distance: Σ (e − μ)² in double, no expansion.
#include <algorithm>
#include <limits>

#include "backend/ref/ref_kernels.h"

namespace pixood::ref {

void min_sq_distance(const std::vector<Tensor>& classes, int64_t dim, const MinSqDistanceArgs& a) {
  const float* e = a.e;
  const int64_t rows = a.rows, e_stride = a.e_pitch(dim);
  float* out = a.out;
  const int64_t C = static_cast<int64_t>(classes.size());
  for (int64_t p = 0; p < rows; ++p) {
    const float* ep = e + p * e_stride;
    for (int64_t c = 0; c < C; ++c) {
      const float* mu = classes[static_cast<size_t>(c)].data_as<float>();
      double best = std::numeric_limits<double>::infinity();
      for (int64_t k = 0; k < classes[static_cast<size_t>(c)].dim(0); ++k) {
        double acc = 0;
        for (int64_t i = 0; i < dim; ++i) {
          const double diff = static_cast<double>(ep[i]) - mu[k * dim + i];
          acc += diff * diff;
        }
        best = std::min(best, acc);
      }
      out[p * C + c] = static_cast<float>(best);
    }
  }
}

}  // namespace pixood::ref
