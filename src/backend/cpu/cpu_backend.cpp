// The CPU backend: oneDNN for GEMMs, Highway kernels for the rest, host memory, a oneDNN stream and the
// per-shape primitives in each plan's context.
#include "backend/checks.h"
#include "backend/cpu/cpu_context.h"
#include "backend/cpu/cpu_kernels.h"
#include "backend/cpu/int8_path.h"
#include "backend/descriptor.h"
#include "backend/host_backend.h"
#include "backend/scoring.h"
#include "core/check.h"
#include "model/np_params.h"

namespace pixood::cpu {

namespace {

class CpuScorer : public PreparedScorer {
 public:
  explicit CpuScorer(const NpParams& model) : scorer(model) {}
  NpScorer scorer;
};

CpuContext& cpu_context(ExecContext& ctx) { return backend_cast<CpuContext>(ctx, "cpu", "a context"); }

class CpuBackend : public HostBackend {
 public:
  using Backend::supports;
  // Every kernel computes fp32, bf16 and (where the CPU has an int8 path) int8.
  bool supports(Kernel, Precision p) const override {
    return p == Precision::FP32 || p == Precision::BF16 || (p == Precision::INT8 && int8_path() != Int8Path::None);
  }

 protected:
  std::unique_ptr<ExecContext> make_context() override { return std::make_unique<CpuContext>(); }
  std::unique_ptr<PreparedLinear> make_linear(const Tensor& weight, const Tensor& bias, Precision p) override {
    check_precision(p);
    if (p == Precision::INT8) return cpu::prepare_linear_int8(weight, bias);
    return cpu::prepare_linear(weight, bias, p);
  }
  std::unique_ptr<PreparedPrototypes> make_prototypes(const std::vector<Tensor>& classes, Precision p) override {
    check_precision(p);
    // INT8 computes the prototype distances in bf16 (docs/int8.md).
    if (p == Precision::INT8) {
      auto pp = cpu::prepare_prototypes(classes, Precision::BF16);
      pp->precision = Precision::INT8;
      return pp;
    }
    return cpu::prepare_prototypes(classes, p);
  }
  std::unique_ptr<PreparedScorer> make_scorer(const NpParams& model) override {
    auto s = std::make_unique<CpuScorer>(model);
    s->classes = s->scorer.classes();
    s->has_lut = s->scorer.has_lut();
    return s;
  }

 public:
  void linear(ExecContext& ctx, const PreparedLinear& layer, const float* x, int64_t rows, float* y,
              const Epilogue& e) override {
    if (layer.precision == Precision::INT8) return cpu::linear_int8(cpu_context(ctx), layer, x, rows, y, e);
    cpu::linear(cpu_context(ctx), layer, x, rows, y, e);
  }
  void layer_norm(ExecContext&, const LayerNormArgs& a) override { cpu::layer_norm(a); }
  void attention(ExecContext& ctx, const float* qkv, const AttentionShape& s, float* out) override {
    // INT8 runs attention's two products in bf16 (docs/int8.md).
    if (s.precision == Precision::BF16 || s.precision == Precision::INT8)
      return cpu::attention_bf16(cpu_context(ctx), qkv, s, out);
    cpu::attention(qkv, s, out);
  }
  void swiglu(ExecContext&, const float* x12, int64_t rows, int64_t hidden, float* out) override {
    cpu::swiglu(x12, rows, hidden, out);
  }
  void min_sq_distance(ExecContext& ctx, const PreparedPrototypes& pp, const MinSqDistanceArgs& a) override {
    if (pp.precision == Precision::BF16 || pp.precision == Precision::INT8)
      return cpu::min_sq_distance_bf16(cpu_context(ctx), pp, a);
    cpu::min_sq_distance(pp, a);
  }
  void np_score(ExecContext&, const PreparedScorer& scorer, const NpScoreArgs& a) override {
    const NpScorer& s = backend_cast<const CpuScorer>(scorer, "cpu", "a scorer").scorer;
    s.score(a.variant, a.logits, a.sims, a.patches, a.scores);
  }
  void upsample_anomaly(ExecContext&, const UpsampleTables& t, const UpsampleAnomalyArgs& a) override {
    cpu::upsample_anomaly(t, a);
  }
  void class_map(ExecContext&, const UpsampleTables& t, const ClassMapArgs& a) override { cpu::class_map(t, a); }

 private:
  void check_precision(Precision p) const { require_precision(*this, p); }
};

}  // namespace

std::unique_ptr<Backend> make_backend() { return std::make_unique<CpuBackend>(); }

}  // namespace pixood::cpu

// The descriptor (built in: src/CMakeLists.txt lists it). Its precisions depend on the CPU (int8): asked of it.
extern "C" const PixoodBackendTable* pixood_backend_cpu(void) {
  using namespace pixood;
  static const PixoodBackendTable table{
      sizeof(PixoodBackendTable), PIXOOD_BACKEND_ABI, "cpu", PIXOOD_VERSION, 0,
      nullptr,  // always usable
      [](char* buf, size_t size) { return copy_c_string("oneDNN GEMMs and Highway kernels", buf, size); },
      [](char* error, size_t size) { return make_backend_c([] { return cpu::make_backend(); }, error, size); },
      [](void* b) { delete static_cast<Backend*>(b); }, nullptr, nullptr};
  return &table;
}
