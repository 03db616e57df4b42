// AdamW and the cosine schedules.
#include "fit/adamw.h"

#include <cmath>
#include <numbers>

#include "core/check.h"

namespace pixood {

AdamW::AdamW(AdamWConfig config, std::vector<int64_t> sizes) : config_(config), sizes_(std::move(sizes)) {
  for (int64_t n : sizes_) {
    PIXOOD_CHECK(n >= 0, "AdamW: negative parameter size {}", n);
    m_.emplace_back(static_cast<size_t>(n), 0.0f);
    v_.emplace_back(static_cast<size_t>(n), 0.0f);
  }
}

void AdamW::step(std::span<float* const> params, std::span<const float* const> grads, double lr) {
  PIXOOD_CHECK(params.size() == sizes_.size() && grads.size() == sizes_.size(),
               "AdamW: {} parameters and {} gradients for {} tensors", params.size(), grads.size(), sizes_.size());
  ++step_;
  const double t = static_cast<double>(step_);
  const double bc1 = 1.0 - std::pow(config_.beta1, t);
  const double bc2 = 1.0 - std::pow(config_.beta2, t);
  const auto decay = static_cast<float>(1.0 - lr * config_.weight_decay);
  const auto w1 = static_cast<float>(1.0 - config_.beta1);
  const auto b2 = static_cast<float>(config_.beta2), w2 = static_cast<float>(1.0 - config_.beta2);
  const auto step_size = static_cast<float>(lr / bc1);
  const auto bc2_sqrt = static_cast<float>(std::sqrt(bc2));
  const auto eps = static_cast<float>(config_.eps);
  for (size_t i = 0; i < sizes_.size(); ++i) {
    float* p = params[i];
    const float* g = grads[i];
    float* m = m_[i].data();
    float* v = v_[i].data();
    const int64_t n = sizes_[i];
#pragma omp parallel for schedule(static) if (n > 65536)
    for (int64_t k = 0; k < n; ++k) {
      p[k] *= decay;
      m[k] += w1 * (g[k] - m[k]);
      v[k] = v[k] * b2 + w2 * g[k] * g[k];
      const float denom = std::sqrt(v[k]) / bc2_sqrt + eps;
      p[k] -= step_size * (m[k] / denom);
    }
  }
}

double cosine_lr(double base_lr, int epoch, int epochs) {
  PIXOOD_CHECK(epochs > 0, "cosine schedule: epochs must be positive");
  return base_lr * (1.0 + std::cos(std::numbers::pi * epoch / epochs)) / 2.0;
}

double cosine_ramp(double start, double end, int it, int max_iters) {
  PIXOOD_CHECK(max_iters > 0, "cosine ramp: max_iters must be positive");
  const double coeff = 0.5 * (1.0 - std::cos(std::numbers::pi * it / max_iters));
  return start + coeff * (end - start);
}

}  // namespace pixood
