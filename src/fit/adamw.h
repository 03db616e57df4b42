// AdamW with PyTorch's semantics (torch.optim.AdamW, single-tensor path): decoupled weight decay, bias-corrected
// moments, eps added to the bias-corrected root, every parameter updated on every step (zero gradients included).
#pragma once
#include <cstdint>
#include <span>
#include <vector>

namespace pixood {

struct AdamWConfig {
  double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
  double weight_decay = 0.01;  // torch's default; the fit passes the original's values
};

class AdamW {
 public:
  // One moment pair per parameter tensor of the given element counts.
  AdamW(AdamWConfig config, std::vector<int64_t> sizes);
  // params[i] and grads[i] hold sizes[i] floats. lr is this step's learning rate (the schedule's value).
  void step(std::span<float* const> params, std::span<const float* const> grads, double lr);
  int64_t steps() const { return step_; }
  const AdamWConfig& config() const { return config_; }

 private:
  AdamWConfig config_;
  std::vector<int64_t> sizes_;
  std::vector<std::vector<float>> m_, v_;
  int64_t step_ = 0;
};

// torch.optim.lr_scheduler.CosineAnnealingLR(T_max = epochs, eta_min = 0) in closed form: the rate of `epoch`.
double cosine_lr(double base_lr, int epoch, int epochs);
// The original's temperature schedule: start + ½(1 − cos(π it / max)) (end − start).
double cosine_ramp(double start, double end, int it, int max_iters);

}  // namespace pixood
