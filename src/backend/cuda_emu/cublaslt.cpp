// cuda-emu's cuBLASLt: cublasLtMatmul executed by a reference implementation of exactly the descriptor and layout
// attributes it implements, refusing (CUBLAS_STATUS_NOT_SUPPORTED, with a line on stderr naming it) any other
// attribute or value:
//   matmul: compute type CUBLAS_COMPUTE_32F with scale type CUDA_R_32F; TRANSA / TRANSB (N, T); EPILOGUE
//     (DEFAULT, BIAS, GELU, GELU_BIAS); BIAS_POINTER; BIAS_DATA_TYPE (D's type, or CUDA_R_32F); POINTER_MODE host;
//   layouts: CUDA_R_32F / CUDA_R_16F / CUDA_R_16BF; ORDER (COL, ROW); BATCH_COUNT; STRIDED_BATCH_OFFSET;
//   preferences: MAX_WORKSPACE_BYTES, MIN_ALIGNMENT_{A,B,C,D}_BYTES;
//   types: A = B ∈ {32F, 16F, 16BF}, C = D ∈ {A's type, 32F} (32F operands: 32F output).
// D = epilogue(α·op(A)·op(B) + β·C + bias): the 16-bit operands are exact in fp32, products summed in fp32 in k
// order (a GPU's kernel may split k and sum in another order: a few fp32 ulps), GELU the tanh form cuBLASLt uses.
// Every matrix's extent is checked against its device allocation when the matmul runs (a wrong leading dimension
// or batch stride that reaches past it is a device fault). The heuristic offers one algorithm, whose alignment
// requirements are the preference's (a pointer less aligned at cublasLtMatmul: NOT_SUPPORTED); an operand whose
// rows are not 16-byte aligned counts as a low-alignment GEMM (EmuStats), the slow kernels of a GPU.
#include <cublasLt.h>
#include <cuda_bf16.h>
#include <cuda_fp16.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numeric>
#include <string>
#include <vector>

#include "runtime_state.h"

namespace pixood::emu {

bool& heuristic_returns_none() {
  static bool none = false;
  return none;
}

namespace {

struct Layout {
  cudaDataType_t type = CUDA_R_32F;
  uint64_t rows = 0, cols = 0;
  int64_t ld = 0;
  int32_t order = CUBLASLT_ORDER_COL;
  int32_t batch = 1;
  int64_t stride = 0;
};

struct Desc {
  cublasComputeType_t compute = CUBLAS_COMPUTE_32F;
  cudaDataType_t scale = CUDA_R_32F;
  int32_t transa = CUBLAS_OP_N, transb = CUBLAS_OP_N;
  uint32_t epilogue = CUBLASLT_EPILOGUE_DEFAULT;
  const void* bias = nullptr;
  int32_t bias_type = -1;
};

struct Pref {
  uint64_t workspace = 0;
  uint32_t align[4] = {256, 256, 256, 256};
};

constexpr uint64_t kAlgoMagic = 0x7069786f6f64656dull;  // "pixoodem"

cublasStatus_t refuse(const char* what, long value) {
  std::fprintf(stderr, "cuda-emu: cuBLASLt %s = %ld is not emulated\n", what, value);
  return CUBLAS_STATUS_NOT_SUPPORTED;
}

template <class T>
cublasStatus_t read(const void* buf, size_t size, T& out) {
  if (buf == nullptr || size != sizeof(T)) return CUBLAS_STATUS_INVALID_VALUE;
  std::memcpy(&out, buf, sizeof(T));
  return CUBLAS_STATUS_SUCCESS;
}

size_t type_bytes(cudaDataType_t t) { return t == CUDA_R_32F ? 4 : 2; }
bool known_type(cudaDataType_t t) { return t == CUDA_R_32F || t == CUDA_R_16F || t == CUDA_R_16BF; }

float load(cudaDataType_t t, const void* base, int64_t i) {
  switch (t) {
    case CUDA_R_16F: return __half2float(static_cast<const __half*>(base)[i]);
    case CUDA_R_16BF: return __bfloat162float(static_cast<const __nv_bfloat16*>(base)[i]);
    default: return static_cast<const float*>(base)[i];
  }
}

void store(cudaDataType_t t, void* base, int64_t i, float v) {
  switch (t) {
    case CUDA_R_16F: static_cast<__half*>(base)[i] = __float2half_rn(v); break;
    case CUDA_R_16BF: static_cast<__nv_bfloat16*>(base)[i] = __float2bfloat16_rn(v); break;
    default: static_cast<float*>(base)[i] = v;
  }
}

// Element (i, j) of a layout's batch b.
int64_t offset(const Layout& l, int64_t b, int64_t i, int64_t j) {
  return b * l.stride + (l.order == CUBLASLT_ORDER_COL ? i + j * l.ld : i * l.ld + j);
}

// The elements a layout reaches: one past its last element.
int64_t extent(const Layout& l) {
  if (l.rows == 0 || l.cols == 0) return 0;
  return offset(l, l.batch - 1, static_cast<int64_t>(l.rows) - 1, static_cast<int64_t>(l.cols) - 1) + 1;
}

bool check_layout(const Layout& l, const char* name) {
  const bool ok = l.order == CUBLASLT_ORDER_COL ? l.ld >= static_cast<int64_t>(std::max<uint64_t>(l.rows, 1))
                                               : l.ld >= static_cast<int64_t>(std::max<uint64_t>(l.cols, 1));
  if (!ok) std::fprintf(stderr, "cuda-emu: cuBLASLt matrix %s: leading dimension %ld is below its %s\n", name,
                        static_cast<long>(l.ld), l.order == CUBLASLT_ORDER_COL ? "rows" : "columns");
  return ok;
}

// The alignment (bytes, up to 16) every row or column start of an operand has: its pointer's, its leading
// dimension's and its batch stride's.
uint32_t row_alignment(const void* p, const Layout& l) {
  const uint64_t address = reinterpret_cast<uintptr_t>(p) % 16;
  uint64_t a = std::gcd(uint64_t{16}, address == 0 ? uint64_t{16} : address);
  a = std::gcd(a, static_cast<uint64_t>(l.ld) * type_bytes(l.type));
  if (l.batch > 1) a = std::gcd(a, static_cast<uint64_t>(l.stride) * type_bytes(l.type));
  return static_cast<uint32_t>(a == 0 ? 16 : a);
}

struct Problem {
  int64_t m = 0, n = 0, k = 0;
  bool ok = false;
};

Problem shape(const Desc& d, const Layout& a, const Layout& b, const Layout& c, const Layout& dl) {
  Problem p;
  const int64_t am = d.transa == CUBLAS_OP_N ? a.rows : a.cols, ak = d.transa == CUBLAS_OP_N ? a.cols : a.rows;
  const int64_t bk = d.transb == CUBLAS_OP_N ? b.rows : b.cols, bn = d.transb == CUBLAS_OP_N ? b.cols : b.rows;
  p.m = am;
  p.n = bn;
  p.k = ak;
  p.ok = ak == bk && static_cast<int64_t>(c.rows) == am && static_cast<int64_t>(c.cols) == bn && c.rows == dl.rows &&
         c.cols == dl.cols && a.batch == b.batch && a.batch == c.batch && c.batch == dl.batch;
  if (!p.ok)
    std::fprintf(stderr,
                 "cuda-emu: cuBLASLt shapes do not match: op(A) %ldx%ld, op(B) %ldx%ld, C %lux%lu, D %lux%lu, batches "
                 "%d/%d/%d/%d\n",
                 static_cast<long>(am), static_cast<long>(ak), static_cast<long>(bk), static_cast<long>(bn),
                 static_cast<unsigned long>(c.rows), static_cast<unsigned long>(c.cols),
                 static_cast<unsigned long>(dl.rows), static_cast<unsigned long>(dl.cols), a.batch, b.batch, c.batch,
                 dl.batch);
  return p;
}

cublasStatus_t check_types(const Desc& d, const Layout& a, const Layout& b, const Layout& c, const Layout& dl) {
  if (d.compute != CUBLAS_COMPUTE_32F) return refuse("compute type", d.compute);
  if (d.scale != CUDA_R_32F) return refuse("scale type", d.scale);
  for (const Layout* l : {&a, &b, &c, &dl})
    if (!known_type(l->type)) return refuse("matrix type", l->type);
  if (a.type != b.type) return refuse("B type differing from A's", b.type);
  if (c.type != dl.type) return refuse("C type differing from D's", c.type);
  if (dl.type != a.type && dl.type != CUDA_R_32F) return refuse("D type for these operands", dl.type);
  const int32_t bias_type = d.bias_type < 0 ? static_cast<int32_t>(dl.type) : d.bias_type;
  if ((d.epilogue & CUBLASLT_EPILOGUE_BIAS) && bias_type != dl.type && bias_type != CUDA_R_32F)
    return refuse("bias data type", bias_type);
  return CUBLAS_STATUS_SUCCESS;
}

float gelu_tanh(float x) {
  return 0.5f * x * (1.0f + std::tanh(0.7978845608028654f * (x + 0.044715f * x * x * x)));
}

// The matmul, run when its stream executes it.
void run_matmul(const Desc& d, const Layout& la, const Layout& lb, const Layout& lc, const Layout& ld, float alpha,
                float beta, const void* A, const void* B, const void* C, void* D, const Problem& p) {
  const struct {
    const char* name;
    const void* ptr;
    const Layout* l;
  } mats[] = {{"A", A, &la}, {"B", B, &lb}, {"C", C, &lc}, {"D", D, &ld}};
  for (const auto& m : mats) {
    if (m.ptr == C && beta == 0.0f && m.l == &lc) continue;  // C is not read when β = 0
    const size_t bytes = static_cast<size_t>(extent(*m.l)) * type_bytes(m.l->type);
    if (bytes && span_kind(m.ptr, bytes, false) != 1) {
      device_fault(cudaErrorIllegalAddress, std::string("cuBLASLt matmul: matrix ") + m.name + " (" +
                                                std::to_string(m.l->rows) + "x" + std::to_string(m.l->cols) +
                                                ", ld " + std::to_string(m.l->ld) + ") reaches " +
                                                std::to_string(bytes) + " bytes past its pointer, outside its device allocation");
      return;
    }
  }
  const int32_t bias_type = d.bias_type < 0 ? static_cast<int32_t>(ld.type) : d.bias_type;
  const bool bias = (d.epilogue & CUBLASLT_EPILOGUE_BIAS) != 0, gelu = (d.epilogue & CUBLASLT_EPILOGUE_GELU) != 0;
  if (bias && span_kind(d.bias, static_cast<size_t>(p.m) * type_bytes(static_cast<cudaDataType_t>(bias_type)), false) != 1) {
    device_fault(cudaErrorIllegalAddress, "cuBLASLt matmul: the bias vector is not " + std::to_string(p.m) +
                                              " elements of device memory");
    return;
  }
  ++stats().gemms;
  std::vector<float> a(static_cast<size_t>(p.m * p.k)), bt(static_cast<size_t>(p.k * p.n)), acc(static_cast<size_t>(p.n));
  for (int32_t batch = 0; batch < la.batch; ++batch) {
    for (int64_t i = 0; i < p.m; ++i)  // op(A) as [m, k] row-major
      for (int64_t kk = 0; kk < p.k; ++kk)
        a[static_cast<size_t>(i * p.k + kk)] =
            load(la.type, A, d.transa == CUBLAS_OP_N ? offset(la, batch, i, kk) : offset(la, batch, kk, i));
    for (int64_t kk = 0; kk < p.k; ++kk)  // op(B) as [k, n] row-major
      for (int64_t j = 0; j < p.n; ++j)
        bt[static_cast<size_t>(kk * p.n + j)] =
            load(lb.type, B, d.transb == CUBLAS_OP_N ? offset(lb, batch, kk, j) : offset(lb, batch, j, kk));
    for (int64_t i = 0; i < p.m; ++i) {
      std::fill(acc.begin(), acc.end(), 0.0f);
      for (int64_t kk = 0; kk < p.k; ++kk) {  // each sum in k order
        const float x = a[static_cast<size_t>(i * p.k + kk)];
        const float* row = bt.data() + kk * p.n;
        for (int64_t j = 0; j < p.n; ++j) acc[static_cast<size_t>(j)] += x * row[j];
      }
      const float bi = bias ? load(static_cast<cudaDataType_t>(bias_type), d.bias, i) : 0.0f;
      for (int64_t j = 0; j < p.n; ++j) {
        float v = alpha * acc[static_cast<size_t>(j)];
        if (beta != 0.0f) v += beta * load(lc.type, C, offset(lc, batch, i, j));
        v += bi;
        if (gelu) v = gelu_tanh(v);
        store(ld.type, D, offset(ld, batch, i, j), v);
      }
    }
  }
}

}  // namespace

}  // namespace pixood::emu

using namespace pixood::emu;
using Guard = std::lock_guard<std::recursive_mutex>;

struct cublasLtContext {
  int magic = 1;
};

extern "C" {

cublasStatus_t cublasLtCreate(cublasLtHandle_t* handle) {
  if (!handle) return CUBLAS_STATUS_INVALID_VALUE;
  *handle = new cublasLtContext;
  return CUBLAS_STATUS_SUCCESS;
}

cublasStatus_t cublasLtDestroy(cublasLtHandle_t handle) {
  delete handle;
  return CUBLAS_STATUS_SUCCESS;
}

const char* cublasLtGetStatusName(cublasStatus_t s) {
  switch (s) {
    case CUBLAS_STATUS_SUCCESS: return "CUBLAS_STATUS_SUCCESS";
    case CUBLAS_STATUS_INVALID_VALUE: return "CUBLAS_STATUS_INVALID_VALUE";
    case CUBLAS_STATUS_NOT_SUPPORTED: return "CUBLAS_STATUS_NOT_SUPPORTED";
    case CUBLAS_STATUS_EXECUTION_FAILED: return "CUBLAS_STATUS_EXECUTION_FAILED";
    default: return "CUBLAS_STATUS_INTERNAL_ERROR";
  }
}

const char* cublasLtGetStatusString(cublasStatus_t s) {
  switch (s) {
    case CUBLAS_STATUS_SUCCESS: return "success";
    case CUBLAS_STATUS_INVALID_VALUE: return "an invalid value was used as an argument";
    case CUBLAS_STATUS_NOT_SUPPORTED: return "the functionality requested is not supported (by cuda-emu's cuBLASLt)";
    case CUBLAS_STATUS_EXECUTION_FAILED: return "the GPU program failed to execute";
    default: return "an internal operation failed";
  }
}

cublasStatus_t cublasLtMatmulDescCreate(cublasLtMatmulDesc_t* desc, cublasComputeType_t compute, cudaDataType_t scale) {
  if (!desc) return CUBLAS_STATUS_INVALID_VALUE;
  auto* d = new Desc;
  d->compute = compute;
  d->scale = scale;
  *desc = reinterpret_cast<cublasLtMatmulDesc_t>(d);
  return CUBLAS_STATUS_SUCCESS;
}

cublasStatus_t cublasLtMatmulDescDestroy(cublasLtMatmulDesc_t desc) {
  delete reinterpret_cast<Desc*>(desc);
  return CUBLAS_STATUS_SUCCESS;
}

cublasStatus_t cublasLtMatmulDescSetAttribute(cublasLtMatmulDesc_t desc, cublasLtMatmulDescAttributes_t attr,
                                              const void* buf, size_t size) {
  if (!desc) return CUBLAS_STATUS_INVALID_VALUE;
  Desc& d = *reinterpret_cast<Desc*>(desc);
  switch (attr) {
    case CUBLASLT_MATMUL_DESC_TRANSA:
    case CUBLASLT_MATMUL_DESC_TRANSB: {
      int32_t op = 0;
      if (cublasStatus_t s = read(buf, size, op); s != CUBLAS_STATUS_SUCCESS) return s;
      if (op != CUBLAS_OP_N && op != CUBLAS_OP_T) return refuse("TRANSA/TRANSB", op);
      (attr == CUBLASLT_MATMUL_DESC_TRANSA ? d.transa : d.transb) = op;
      return CUBLAS_STATUS_SUCCESS;
    }
    case CUBLASLT_MATMUL_DESC_EPILOGUE: {
      uint32_t e = 0;
      if (cublasStatus_t s = read(buf, size, e); s != CUBLAS_STATUS_SUCCESS) return s;
      if (e != CUBLASLT_EPILOGUE_DEFAULT && e != CUBLASLT_EPILOGUE_BIAS && e != CUBLASLT_EPILOGUE_GELU &&
          e != CUBLASLT_EPILOGUE_GELU_BIAS)
        return refuse("EPILOGUE", e);
      d.epilogue = e;
      return CUBLAS_STATUS_SUCCESS;
    }
    case CUBLASLT_MATMUL_DESC_BIAS_POINTER: return read(buf, size, d.bias);
    case CUBLASLT_MATMUL_DESC_BIAS_DATA_TYPE: return read(buf, size, d.bias_type);
    case CUBLASLT_MATMUL_DESC_POINTER_MODE: {
      int32_t mode = 0;
      if (cublasStatus_t s = read(buf, size, mode); s != CUBLAS_STATUS_SUCCESS) return s;
      return mode == CUBLASLT_POINTER_MODE_HOST ? CUBLAS_STATUS_SUCCESS : refuse("POINTER_MODE", mode);
    }
    default: return refuse("matmul descriptor attribute", attr);
  }
}

cublasStatus_t cublasLtMatrixLayoutCreate(cublasLtMatrixLayout_t* layout, cudaDataType type, uint64_t rows,
                                          uint64_t cols, int64_t ld) {
  if (!layout) return CUBLAS_STATUS_INVALID_VALUE;
  if (!known_type(type)) return refuse("matrix type", type);
  auto* l = new Layout;
  l->type = type;
  l->rows = rows;
  l->cols = cols;
  l->ld = ld;
  *layout = reinterpret_cast<cublasLtMatrixLayout_t>(l);
  return CUBLAS_STATUS_SUCCESS;
}

cublasStatus_t cublasLtMatrixLayoutDestroy(cublasLtMatrixLayout_t layout) {
  delete reinterpret_cast<Layout*>(layout);
  return CUBLAS_STATUS_SUCCESS;
}

cublasStatus_t cublasLtMatrixLayoutSetAttribute(cublasLtMatrixLayout_t layout, cublasLtMatrixLayoutAttribute_t attr,
                                                const void* buf, size_t size) {
  if (!layout) return CUBLAS_STATUS_INVALID_VALUE;
  Layout& l = *reinterpret_cast<Layout*>(layout);
  switch (attr) {
    case CUBLASLT_MATRIX_LAYOUT_ORDER: {
      int32_t o = 0;
      if (cublasStatus_t s = read(buf, size, o); s != CUBLAS_STATUS_SUCCESS) return s;
      if (o != CUBLASLT_ORDER_COL && o != CUBLASLT_ORDER_ROW) return refuse("ORDER", o);
      l.order = o;
      return CUBLAS_STATUS_SUCCESS;
    }
    case CUBLASLT_MATRIX_LAYOUT_BATCH_COUNT: {
      int32_t b = 0;
      if (cublasStatus_t s = read(buf, size, b); s != CUBLAS_STATUS_SUCCESS) return s;
      if (b < 1) return CUBLAS_STATUS_INVALID_VALUE;
      l.batch = b;
      return CUBLAS_STATUS_SUCCESS;
    }
    case CUBLASLT_MATRIX_LAYOUT_STRIDED_BATCH_OFFSET: return read(buf, size, l.stride);
    default: return refuse("matrix layout attribute", attr);
  }
}

cublasStatus_t cublasLtMatmulPreferenceCreate(cublasLtMatmulPreference_t* pref) {
  if (!pref) return CUBLAS_STATUS_INVALID_VALUE;
  *pref = reinterpret_cast<cublasLtMatmulPreference_t>(new Pref);
  return CUBLAS_STATUS_SUCCESS;
}

cublasStatus_t cublasLtMatmulPreferenceDestroy(cublasLtMatmulPreference_t pref) {
  delete reinterpret_cast<Pref*>(pref);
  return CUBLAS_STATUS_SUCCESS;
}

cublasStatus_t cublasLtMatmulPreferenceSetAttribute(cublasLtMatmulPreference_t pref,
                                                    cublasLtMatmulPreferenceAttributes_t attr, const void* buf,
                                                    size_t size) {
  if (!pref) return CUBLAS_STATUS_INVALID_VALUE;
  Pref& p = *reinterpret_cast<Pref*>(pref);
  switch (attr) {
    case CUBLASLT_MATMUL_PREF_MAX_WORKSPACE_BYTES: return read(buf, size, p.workspace);
    case CUBLASLT_MATMUL_PREF_MIN_ALIGNMENT_A_BYTES: return read(buf, size, p.align[0]);
    case CUBLASLT_MATMUL_PREF_MIN_ALIGNMENT_B_BYTES: return read(buf, size, p.align[1]);
    case CUBLASLT_MATMUL_PREF_MIN_ALIGNMENT_C_BYTES: return read(buf, size, p.align[2]);
    case CUBLASLT_MATMUL_PREF_MIN_ALIGNMENT_D_BYTES: return read(buf, size, p.align[3]);
    default: return refuse("preference attribute", attr);
  }
}

cublasStatus_t cublasLtMatmulAlgoGetHeuristic(cublasLtHandle_t handle, cublasLtMatmulDesc_t desc,
                                              cublasLtMatrixLayout_t a, cublasLtMatrixLayout_t b,
                                              cublasLtMatrixLayout_t c, cublasLtMatrixLayout_t d,
                                              cublasLtMatmulPreference_t pref, int requested,
                                              cublasLtMatmulHeuristicResult_t results[], int* found) {
  if (!handle || !desc || !a || !b || !c || !d || !pref || !found || requested < 1 || !results)
    return CUBLAS_STATUS_INVALID_VALUE;
  *found = 0;
  const Desc& op = *reinterpret_cast<Desc*>(desc);
  const Layout &la = *reinterpret_cast<Layout*>(a), &lb = *reinterpret_cast<Layout*>(b),
               &lc = *reinterpret_cast<Layout*>(c), &ld = *reinterpret_cast<Layout*>(d);
  if (cublasStatus_t s = check_types(op, la, lb, lc, ld); s != CUBLAS_STATUS_SUCCESS) return s;
  if (!shape(op, la, lb, lc, ld).ok) return CUBLAS_STATUS_INVALID_VALUE;
  for (const auto& [l, n] : {std::pair{&la, "A"}, {&lb, "B"}, {&lc, "C"}, {&ld, "D"}})
    if (!check_layout(*l, n)) return CUBLAS_STATUS_INVALID_VALUE;
  {
    Guard g(big_lock());
    if (heuristic_returns_none()) return CUBLAS_STATUS_NOT_SUPPORTED;  // as cuBLASLt does when nothing fits
  }
  const Pref& p = *reinterpret_cast<Pref*>(pref);
  std::memset(&results[0], 0, sizeof results[0]);
  results[0].algo.data[0] = kAlgoMagic;
  for (int i = 0; i < 4; ++i) results[0].algo.data[1 + i] = std::clamp<uint32_t>(p.align[i], 1, 16);
  results[0].workspaceSize = 0;
  results[0].state = CUBLAS_STATUS_SUCCESS;
  results[0].wavesCount = 1.0f;
  *found = 1;
  return CUBLAS_STATUS_SUCCESS;
}

cublasStatus_t cublasLtMatmul(cublasLtHandle_t handle, cublasLtMatmulDesc_t desc, const void* alpha, const void* A,
                              cublasLtMatrixLayout_t a, const void* B, cublasLtMatrixLayout_t b, const void* beta,
                              const void* C, cublasLtMatrixLayout_t c, void* D, cublasLtMatrixLayout_t d,
                              const cublasLtMatmulAlgo_t* algo, void*, size_t, cudaStream_t stream) {
  if (!handle || !desc || !alpha || !beta || !a || !b || !c || !d || !A || !B || !D) return CUBLAS_STATUS_INVALID_VALUE;
  // Snapshots: the descriptors may change or go after the call; a captured matmul keeps these (as the kernel's
  // parameters would), and the scalars are read now (host pointer mode).
  const Desc op = *reinterpret_cast<Desc*>(desc);
  const Layout la = *reinterpret_cast<Layout*>(a), lb = *reinterpret_cast<Layout*>(b), lc = *reinterpret_cast<Layout*>(c),
               ld = *reinterpret_cast<Layout*>(d);
  if (cublasStatus_t s = check_types(op, la, lb, lc, ld); s != CUBLAS_STATUS_SUCCESS) return s;
  const Problem p = shape(op, la, lb, lc, ld);
  if (!p.ok) return CUBLAS_STATUS_INVALID_VALUE;
  for (const auto& [l, n] : {std::pair{&la, "A"}, {&lb, "B"}, {&lc, "C"}, {&ld, "D"}})
    if (!check_layout(*l, n)) return CUBLAS_STATUS_INVALID_VALUE;
  const void* ptrs[4] = {A, B, C, D};
  if (algo) {
    if (algo->data[0] != kAlgoMagic) return CUBLAS_STATUS_INVALID_VALUE;
    for (int i = 0; i < 4; ++i) {
      if (reinterpret_cast<uintptr_t>(ptrs[i]) % algo->data[1 + i] != 0) {
        std::fprintf(stderr, "cuda-emu: cuBLASLt matrix %c is less aligned than the algorithm's %lu bytes\n", "ABCD"[i],
                     static_cast<unsigned long>(algo->data[1 + i]));
        return CUBLAS_STATUS_NOT_SUPPORTED;
      }
    }
  }
  float al = 0, be = 0;
  std::memcpy(&al, alpha, sizeof al);
  std::memcpy(&be, beta, sizeof be);
  const bool low = row_alignment(A, la) < 16 || row_alignment(B, lb) < 16 || row_alignment(D, ld) < 16 ||
                   (be != 0.0f && row_alignment(C, lc) < 16);
  Guard g(big_lock());
  Op o;
  o.what = "cublasLtMatmul";
  o.run = [op, la, lb, lc, ld, al, be, A, B, C, D, p, low] {
    if (low) ++stats().low_alignment_gemms;
    run_matmul(op, la, lb, lc, ld, al, be, A, B, C, D, p);
  };
  const cudaError_t e = enqueue(stream, std::move(o));
  return e == cudaSuccess ? CUBLAS_STATUS_SUCCESS : CUBLAS_STATUS_EXECUTION_FAILED;
}

}  // extern "C"
