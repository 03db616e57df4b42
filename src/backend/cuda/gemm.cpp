// cuBLASLt GEMMs: y = x·Wᵀ (+ b) in the row-major convention of the stages, as the column-major product
// Yᵀ[N, M] = op_T(W[K, N]) · Xᵀ[K, M]. fp32 accumulation in every precision (CUBLAS_COMPUTE_32F: no TF32 for fp32).
// One plan (descriptors + the heuristic's algorithm) per (layer, rows, output type, γ, pointer alignments), kept in
// the context, so that every later frame (and the captured graph) calls cublasLtMatmul with fixed arguments.
#include "backend/cuda/gemm.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <tuple>
#include <vector>

#include "core/check.h"
#include "core/half.h"

namespace pixood::cuda {

namespace {

cudaDataType_t cuda_type(DType t) {
  switch (t) {
    case DType::F32: return CUDA_R_32F;
    case DType::F16: return CUDA_R_16F;
    case DType::BF16: return CUDA_R_16BF;
  }
  return CUDA_R_32F;
}

uint32_t alignment(const void* p) {
  uint32_t a = 256;
  while (a > 1 && reinterpret_cast<uintptr_t>(p) % a != 0) a /= 2;
  return a;
}

// Host fp32 values in type t, as bytes.
std::vector<uint16_t> to_half_bits(const float* v, size_t n, DType t) {
  std::vector<uint16_t> out(n);
  for (size_t i = 0; i < n; ++i) out[i] = t == DType::F16 ? f32_to_f16(v[i]) : f32_to_bf16(v[i]);
  return out;
}

constexpr int kPaddedOutSlot = 40;   // context scratch: an output written at a padded pitch
constexpr int kUnfusedSlot = 41;     // context scratch: the unfused residual's GEMM output

int64_t round_up(int64_t v, int64_t m) { return (v + m - 1) / m * m; }

// Rows of n elements of type t are 16-byte aligned at this pitch.
int64_t aligned_pitch(int64_t n, DType t) { return round_up(n, 16 / static_cast<int64_t>(dtype_bytes(t))); }

// Per row r of W (fp16 values, [rows, pitch]): the relative error of fp16(γ_r · w) against γ_r · w. The fold is
// kept when every row's is within twice fp16's own rounding (2^-10).
bool fold_keeps_precision(const std::vector<uint16_t>& w, const std::vector<float>& gamma, int64_t cols,
                          int64_t pitch) {
  for (size_t r = 0; r < gamma.size(); ++r) {
    double err = 0, ref = 0;
    for (int64_t k = 0; k < cols; ++k) {
      const uint16_t bits = w[r * static_cast<size_t>(pitch) + static_cast<size_t>(k)];
      const double exact = static_cast<double>(gamma[r]) * f16_to_f32(bits);
      const double folded = f16_to_f32(f32_to_f16(static_cast<float>(exact)));
      err += (folded - exact) * (folded - exact);
      ref += exact * exact;
    }
    if (ref > 0 && err > ref * std::ldexp(1.0, -20)) return false;  // ‖error‖ > 2^-10 ‖γ·w‖
  }
  return true;
}

DeviceMemory upload_as(const std::vector<float>& v, DType t) {
  if (t == DType::F32) return upload_table(v.data(), v.size() * sizeof(float));
  const std::vector<uint16_t> h = to_half_bits(v.data(), v.size(), t);
  return upload_table(h.data(), h.size() * sizeof(uint16_t));
}

struct GemmKey {
  const CudaLinear* layer;
  int64_t rows;
  int dt;
  const float* gamma;
  uint32_t align_a, align_d;
  bool operator<(const GemmKey& o) const {
    return std::tie(layer, rows, dt, gamma, align_a, align_d) <
           std::tie(o.layer, o.rows, o.dt, o.gamma, o.align_a, o.align_d);
  }
};

struct GemmPlan {
  cublasLtMatmulDesc_t op = nullptr;
  cublasLtMatrixLayout_t la = nullptr, lb = nullptr, lc = nullptr;
  cublasLtMatmulAlgo_t algo{};
  GemmPlan() = default;
  GemmPlan(const GemmPlan&) = delete;
  GemmPlan& operator=(const GemmPlan&) = delete;
  ~GemmPlan() {
    if (la) cublasLtMatrixLayoutDestroy(la);
    if (lb) cublasLtMatrixLayoutDestroy(lb);
    if (lc) cublasLtMatrixLayoutDestroy(lc);
    if (op) cublasLtMatmulDescDestroy(op);
  }
};

struct GemmCache {
  std::map<GemmKey, std::unique_ptr<GemmPlan>> plans;
};

constexpr int kGemmTag = 0;

template <class V>
void set_desc(cublasLtMatmulDesc_t op, cublasLtMatmulDescAttributes_t attr, const V& value) {
  PIXOOD_CUBLAS_CHECK(cublasLtMatmulDescSetAttribute(op, attr, &value, sizeof(value)));
}

std::unique_ptr<GemmPlan> make_plan(CudaContext& ctx, const CudaLinear& l, const GemmKey& k, const void* bias,
                                    DType bias_type) {
  auto p = std::make_unique<GemmPlan>();
  const int64_t N = l.out_features, K = l.in_features, M = k.rows, lda = l.a_pitch;
  const int64_t ldc = aligned_pitch(N, static_cast<DType>(k.dt));
  PIXOOD_CUBLAS_CHECK(cublasLtMatmulDescCreate(&p->op, CUBLAS_COMPUTE_32F, CUDA_R_32F));
  set_desc(p->op, CUBLASLT_MATMUL_DESC_TRANSA, CUBLAS_OP_T);
  set_desc(p->op, CUBLASLT_MATMUL_DESC_TRANSB, CUBLAS_OP_N);
  if (bias) {
    set_desc(p->op, CUBLASLT_MATMUL_DESC_EPILOGUE, CUBLASLT_EPILOGUE_BIAS);
    set_desc(p->op, CUBLASLT_MATMUL_DESC_BIAS_POINTER, bias);
    set_desc(p->op, CUBLASLT_MATMUL_DESC_BIAS_DATA_TYPE, static_cast<int32_t>(cuda_type(bias_type)));
  }
  const DType dt = static_cast<DType>(k.dt);
  PIXOOD_CUBLAS_CHECK(cublasLtMatrixLayoutCreate(&p->la, cuda_type(l.wt), static_cast<uint64_t>(K),
                                                 static_cast<uint64_t>(N), lda));
  PIXOOD_CUBLAS_CHECK(cublasLtMatrixLayoutCreate(&p->lb, cuda_type(l.wt), static_cast<uint64_t>(K),
                                                 static_cast<uint64_t>(M), lda));
  PIXOOD_CUBLAS_CHECK(cublasLtMatrixLayoutCreate(&p->lc, cuda_type(dt), static_cast<uint64_t>(N),
                                                 static_cast<uint64_t>(M), ldc));
  cublasLtMatmulPreference_t pref = nullptr;
  PIXOOD_CUBLAS_CHECK(cublasLtMatmulPreferenceCreate(&pref));
  const uint64_t ws = ctx.workspace_bytes();
  const uint32_t align_w = 256;  // cudaMalloc'd weights
  cublasLtMatmulPreferenceSetAttribute(pref, CUBLASLT_MATMUL_PREF_MAX_WORKSPACE_BYTES, &ws, sizeof(ws));
  cublasLtMatmulPreferenceSetAttribute(pref, CUBLASLT_MATMUL_PREF_MIN_ALIGNMENT_A_BYTES, &align_w, sizeof(align_w));
  cublasLtMatmulPreferenceSetAttribute(pref, CUBLASLT_MATMUL_PREF_MIN_ALIGNMENT_B_BYTES, &k.align_a, sizeof(k.align_a));
  cublasLtMatmulPreferenceSetAttribute(pref, CUBLASLT_MATMUL_PREF_MIN_ALIGNMENT_C_BYTES, &k.align_d, sizeof(k.align_d));
  cublasLtMatmulPreferenceSetAttribute(pref, CUBLASLT_MATMUL_PREF_MIN_ALIGNMENT_D_BYTES, &k.align_d, sizeof(k.align_d));
  cublasLtMatmulHeuristicResult_t result{};
  int found = 0;
  const cublasStatus_t st =
      cublasLtMatmulAlgoGetHeuristic(ctx.lt(), p->op, p->la, p->lb, p->lc, p->lc, pref, 1, &result, &found);
  cublasLtMatmulPreferenceDestroy(pref);
  PIXOOD_CHECK(st == CUBLAS_STATUS_SUCCESS && found > 0,
               "cuBLASLt has no algorithm for a [{} x {}] · [{} x {}]ᵀ GEMM (types {}/{}, bias {}, status {})", M, K,
               N, K, static_cast<int>(l.wt), static_cast<int>(dt), bias != nullptr, static_cast<int>(st));
  p->algo = result.algo;
  return p;
}

}  // namespace

DType dtype_of(Precision p) {
  switch (p) {
    case Precision::FP32: return DType::F32;
    case Precision::FP16: return DType::F16;
    case Precision::BF16: return DType::BF16;
    case Precision::INT8: break;  // not offered (CudaBackend::supports)
  }
  return DType::F32;
}

std::unique_ptr<CudaLinear> prepare_linear(const Tensor& weight, const Tensor& bias, Precision precision) {
  PIXOOD_CHECK(weight.rank() == 2, "linear weight must be [out, in], got {}", shape_str(weight.shape()));
  PIXOOD_CHECK(bias.empty() || bias.numel() == weight.dim(0), "linear bias has {} values for {} outputs", bias.numel(),
               weight.dim(0));
  auto l = std::make_unique<CudaLinear>();
  l->out_features = weight.dim(0);
  l->in_features = weight.dim(1);
  l->precision = precision;
  l->wt = dtype_of(precision);
  l->a_pitch = activation_pitch(l->in_features, l->wt);
  std::vector<float> w = weight.to_f32_vector();
  if (l->a_pitch != l->in_features) {  // rows padded with zeros to 16 bytes
    std::vector<float> padded(static_cast<size_t>(l->out_features * l->a_pitch), 0.0f);
    for (int64_t r = 0; r < l->out_features; ++r)
      std::copy_n(w.begin() + r * l->in_features, l->in_features, padded.begin() + r * l->a_pitch);
    w.swap(padded);
  }
  l->weight = upload_as(w, l->wt);
  if (!bias.empty()) {
    const std::vector<float> b = bias.to_f32_vector();
    l->bias32 = upload_table(b.data(), b.size() * sizeof(float));
    if (l->wt != DType::F32) l->bias_t = upload_as(b, l->wt);
  }
  l->bytes = l->weight.bytes() + l->bias32.bytes() + l->bias_t.bytes();
  return l;
}

const CudaLinear::Folded& CudaLinear::folded(cudaStream_t stream, const float* gamma, bool may_create) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = folded_.find(gamma);
  if (it != folded_.end()) return *it->second;
  PIXOOD_CHECK(may_create, "CUDA GEMM: LayerScale weights were first folded during a graph capture");
  auto f = std::make_unique<Folded>();
  PIXOOD_CUDA_CHECK(cudaStreamSynchronize(stream));  // γ is written by the stream's earlier work
  if (wt == DType::F16) {  // bf16 has fp32's range: its fold cannot underflow
    std::vector<uint16_t> w(static_cast<size_t>(out_features * a_pitch));
    std::vector<float> g(static_cast<size_t>(out_features));
    PIXOOD_CUDA_CHECK(
        cudaMemcpyAsync(w.data(), weight.get(), w.size() * sizeof(uint16_t), cudaMemcpyDeviceToHost, stream));
    PIXOOD_CUDA_CHECK(cudaMemcpyAsync(g.data(), gamma, g.size() * sizeof(float), cudaMemcpyDeviceToHost, stream));
    f->fused = fold_keeps_precision(w, g, in_features, a_pitch);
  }
  if (f->fused) {
    f->weight = DeviceMemory(weight.bytes());
    f->bias = DeviceMemory(static_cast<size_t>(out_features) * sizeof(float));
    fold_scale(stream, weight.get(), wt, gamma, bias32.as<float>(), out_features, a_pitch, f->weight.get(),
               f->bias.as<float>());
    // Other contexts (other streams) read it next.
    PIXOOD_CUDA_CHECK(cudaStreamSynchronize(stream));
  }
  return *folded_.emplace(gamma, std::move(f)).first->second;
}

int64_t activation_pitch(int64_t in, DType t) { return t == DType::F32 ? in : aligned_pitch(in, t); }

void gemm(CudaContext& ctx, const CudaLinear& l, const void* a, int64_t rows, void* d, DType dt,
          const float* residual_gamma) {
  if (ctx.skip() || rows <= 0) return;
  PIXOOD_CHECK(!residual_gamma || dt == DType::F32, "CUDA GEMM: the LayerScale residual accumulates in fp32");
  const int64_t N = l.out_features, ldc = aligned_pitch(N, dt);
  const void* w = l.weight.get();
  const void* bias = dt == DType::F32 ? l.bias32.get() : l.bias_t.get();
  DType bias_type = dt;
  if (residual_gamma) {
    const CudaLinear::Folded& f =
        l.folded(ctx.stream(), residual_gamma, ctx.mode() != CudaContext::Mode::Capture);
    if (!f.fused) {  // y += γ ⊙ (x·Wᵀ + b) in two passes
      auto* t = static_cast<float*>(ctx.scratch(kUnfusedSlot, static_cast<size_t>(rows * N) * sizeof(float)));
      gemm(ctx, l, a, rows, t, DType::F32);
      scaled_add(ctx.stream(), static_cast<float*>(d), t, residual_gamma, rows, N);
      return;
    }
    w = f.weight.get();
    bias = f.bias.get();
    bias_type = DType::F32;
  }
  // An output row pitch that is not 16-byte aligned: written padded into scratch (the residual's C copied there
  // first), compacted after.
  void* out = d;
  const size_t row_bytes = static_cast<size_t>(N) * dtype_bytes(dt);
  const size_t pitch_bytes = static_cast<size_t>(ldc) * dtype_bytes(dt);
  if (ldc != N) {
    out = ctx.scratch(kPaddedOutSlot, static_cast<size_t>(rows) * pitch_bytes);
    if (residual_gamma)
      PIXOOD_CUDA_CHECK(cudaMemcpy2DAsync(out, pitch_bytes, d, row_bytes, row_bytes, static_cast<size_t>(rows),
                                          cudaMemcpyDeviceToDevice, ctx.stream()));
  }
  GemmCache& cache = ctx.cached<GemmCache>(&kGemmTag, 0, 0, [] { return GemmCache{}; });
  const GemmKey key{&l, rows, static_cast<int>(dt), residual_gamma, alignment(a), alignment(out)};
  auto it = cache.plans.find(key);
  if (it == cache.plans.end()) {
    PIXOOD_CHECK(ctx.mode() != CudaContext::Mode::Capture, "CUDA GEMM: a plan was first asked for during a capture");
    it = cache.plans.emplace(key, make_plan(ctx, l, key, bias, bias_type)).first;
  }
  const GemmPlan& p = *it->second;
  const float alpha = 1.0f, beta = residual_gamma ? 1.0f : 0.0f;
  PIXOOD_CUBLAS_CHECK(cublasLtMatmul(ctx.lt(), p.op, &alpha, w, p.la, a, p.lb, &beta, out, p.lc, out, p.lc, &p.algo,
                                     ctx.workspace(), ctx.workspace_bytes(), ctx.stream()));
  if (out != d)
    PIXOOD_CUDA_CHECK(cudaMemcpy2DAsync(d, row_bytes, out, pitch_bytes, row_bytes, static_cast<size_t>(rows),
                                        cudaMemcpyDeviceToDevice, ctx.stream()));
}

}  // namespace pixood::cuda
