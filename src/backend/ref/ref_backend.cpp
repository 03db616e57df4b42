// The reference backend: keeps weights as given and calls the plain kernels.
#include "backend/checks.h"
#include "backend/descriptor.h"
#include "backend/host_backend.h"
#include "backend/ref/ref_kernels.h"
#include "backend/scoring.h"
#include "core/check.h"
#include "model/np_params.h"

namespace pixood::ref {

namespace {

class RefLinear : public PreparedLinear {
 public:
  Tensor weight, bias;
  Int8Weights int8;  // Precision::INT8
};

class RefPrototypes : public PreparedPrototypes {
 public:
  std::vector<Tensor> classes;
};

class RefScorer : public PreparedScorer {
 public:
  NpParams model;
};

class RefBackend : public HostBackend {
 public:
  using Backend::supports;
  // INT8: the int8 linear layers (the oracle of the cpu kernels); attention and prototypes stay exact. Every
  // kernel computes both.
  bool supports(Kernel, Precision p) const override { return p == Precision::FP32 || p == Precision::INT8; }

 protected:
  std::unique_ptr<PreparedLinear> make_linear(const Tensor& weight, const Tensor& bias, Precision p) override {
    check_precision(p);
    PIXOOD_CHECK(weight.rank() == 2, "linear weight must be [out, in], got {}", shape_str(weight.shape()));
    auto l = std::make_unique<RefLinear>();
    l->precision = p;
    l->weight = weight.to_f32();
    if (!bias.empty()) l->bias = bias.to_f32();
    l->out_features = weight.dim(0);
    l->in_features = weight.dim(1);
    if (p == Precision::INT8) {
      l->int8 = quantize_weights(l->weight.data_as<float>(), l->out_features, l->in_features, 127);
      l->weight = Tensor();
    }
    l->bytes = l->weight.nbytes() + l->bias.nbytes() + l->int8.q.size() + l->int8.scale.size() * sizeof(float);
    return l;
  }
  std::unique_ptr<PreparedPrototypes> make_prototypes(const std::vector<Tensor>& classes, Precision p) override {
    check_precision(p);
    auto r = std::make_unique<RefPrototypes>();
    r->precision = p;
    for (const Tensor& t : classes) {
      PIXOOD_CHECK(t.rank() == 2 && t.dim(0) >= 1, "prototypes must be [K, D] with K >= 1, got {}", shape_str(t.shape()));
      r->classes.push_back(t.to_f32());
      r->counts.push_back(t.dim(0));
      r->dim = t.dim(1);
      r->bytes += r->classes.back().nbytes();
    }
    return r;
  }
  std::unique_ptr<PreparedScorer> make_scorer(const NpParams& model) override {
    check_np_model(model);
    auto s = std::make_unique<RefScorer>();
    s->model = model;
    s->classes = static_cast<int>(model.classes.size());
    s->has_lut = !model.lut.values.empty();
    return s;
  }

 public:
  void linear(ExecContext&, const PreparedLinear& layer, const float* x, int64_t rows, float* y,
              const Epilogue& e) override {
    const auto& l = backend_cast<const RefLinear>(layer, "ref", "a linear layer");
    const float* bias = l.bias.empty() ? nullptr : l.bias.data_as<float>();
    if (l.precision == Precision::INT8) return ref::linear_int8(l.int8, bias, x, rows, y, e);
    ref::linear(l.weight.data_as<float>(), bias, l.out_features, l.in_features, x, rows, y, e);
  }
  void layer_norm(ExecContext&, const LayerNormArgs& a) override { ref::layer_norm(a); }
  void attention(ExecContext&, const float* qkv, const AttentionShape& s, float* out) override {
    ref::attention(qkv, s, out);
  }
  void swiglu(ExecContext&, const float* x12, int64_t rows, int64_t hidden, float* out) override {
    ref::swiglu(x12, rows, hidden, out);
  }
  void min_sq_distance(ExecContext&, const PreparedPrototypes& pp, const MinSqDistanceArgs& a) override {
    const auto& r = backend_cast<const RefPrototypes>(pp, "ref", "prototypes");
    ref::min_sq_distance(r.classes, r.dim, a);
  }
  void np_score(ExecContext&, const PreparedScorer& scorer, const NpScoreArgs& a) override {
    score_reference(backend_cast<const RefScorer>(scorer, "ref", "a scorer").model, a.variant, a.logits, a.sims,
                    a.patches, a.scores);
  }
  void upsample_anomaly(ExecContext&, const UpsampleTables& t, const UpsampleAnomalyArgs& a) override {
    ref::upsample_anomaly(t, a);
  }
  void class_map(ExecContext&, const UpsampleTables& t, const ClassMapArgs& a) override { ref::class_map(t, a); }

 private:
  void check_precision(Precision p) const { require_precision(*this, p); }
};

}  // namespace

std::unique_ptr<Backend> make_backend() { return std::make_unique<RefBackend>(); }

}  // namespace pixood::ref

// The descriptor (built in: src/CMakeLists.txt lists it).
extern "C" const PixoodBackendTable* pixood_backend_ref(void) {
  using namespace pixood;
  static const PixoodBackendTable table{
      sizeof(PixoodBackendTable), PIXOOD_BACKEND_ABI, "ref", PIXOOD_VERSION,
      precision_bits({Precision::FP32, Precision::INT8}),
      nullptr,  // always usable
      [](char* buf, size_t size) { return copy_c_string("plain loops, double accumulation (the oracle)", buf, size); },
      [](char* error, size_t size) { return make_backend_c([] { return ref::make_backend(); }, error, size); },
      [](void* b) { delete static_cast<Backend*>(b); }, nullptr, nullptr};
  return &table;
}
