// The CPU backend: oneDNN for GEMMs, Highway kernels for the rest.
#include "backend/cpu/cpu_kernels.h"
#include "core/check.h"

namespace pixood::cpu {

namespace {

class CpuBackend : public Backend {
 public:
  std::string_view name() const override { return "cpu"; }
  // bf16 runs on every x86-64: oneDNN bf16 matmuls where it has them (AVX-512 BF16 / AMX), elsewhere the fp32
  // kernels on bf16-rounded operands (the same math at about fp32 speed; onednn_context.h, Bf16Path).
  bool supports(Precision) const override { return true; }
  std::unique_ptr<PreparedLinear> prepare_linear(const Tensor& weight, const Tensor& bias, Precision p) override {
    return cpu::prepare_linear(weight, bias, p);
  }
  void linear(const PreparedLinear& layer, const float* x, int64_t rows, float* y, const Epilogue& e) override {
    cpu::linear(layer, x, rows, y, e);
  }
  void layer_norm(const float* x, int64_t rows, int64_t dim, const float* w, const float* b, float eps, float* y,
                  int64_t y_stride) override {
    cpu::layer_norm(x, rows, dim, w, b, eps, y, y_stride);
  }
  void attention(const float* qkv, const AttentionShape& s, float* out) override { cpu::attention(qkv, s, out); }
  void swiglu(const float* x12, int64_t rows, int64_t hidden, float* out) override {
    cpu::swiglu(x12, rows, hidden, out);
  }
  std::unique_ptr<PreparedPrototypes> prepare_prototypes(const std::vector<Tensor>& classes, Precision p) override {
    return cpu::prepare_prototypes(classes, p);
  }
  void min_sq_distance(const PreparedPrototypes& pp, const float* e, int64_t rows, int64_t e_stride,
                       float* out) override {
    cpu::min_sq_distance(pp, e, rows, e_stride, out);
  }
};

}  // namespace

std::unique_ptr<Backend> make_backend() { return std::make_unique<CpuBackend>(); }

}  // namespace pixood::cpu
