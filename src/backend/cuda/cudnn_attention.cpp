// cuDNN's fused scaled-dot-product attention (flash attention, cuDNN 9's graph API) on the backend's packed qkv
// layout: the second fp16/bf16 attention path (SessionOptions::attention = cudnn), the well-kept library the own
// kernel (attention.cu) is compared with on a GPU (scripts/device_check.sh). The graph is the one cuDNN's fused
// attention engines take: S = Q·Kᵀ, S·scale, softmax (max, subtract, exp, sum, divide; fp32), O = P·V, with Q, K,
// V read in place from qkv [frames, N, 3·H·d] and O written to [frames, N, H·d]. One execution plan per shape and
// type, built on the first (eager) frame and kept in the context. Never run yet: no GPU was available.
//
// cuda-emu builds this file without cuDNN (cuDNN's kernels are not pixood's to emulate): the call then fails with
// the reason, as it does in a CUDA build made without cuDNN (cmake/Cuda.cmake: PIXOOD_HAVE_CUDNN).
#include "backend/cuda/cudnn_attention.h"

#include "core/check.h"

#if defined(PIXOOD_HAVE_CUDNN) && !defined(PIXOOD_CUDA_EMU)
#include <cudnn.h>

#include <cmath>
#include <memory>
#include <string>
#include <utility>
#include <vector>
#endif

namespace pixood::cuda {

#if defined(PIXOOD_HAVE_CUDNN) && !defined(PIXOOD_CUDA_EMU)

namespace {

void check(cudnnStatus_t s, const char* what) {
  if (s != CUDNN_STATUS_SUCCESS)
    fail("cuDNN attention: {} failed: {} ({})", what, cudnnGetErrorString(s), static_cast<int>(s));
}

// An owned backend descriptor.
class Desc {
 public:
  explicit Desc(cudnnBackendDescriptorType_t type) {
    check(cudnnBackendCreateDescriptor(type, &d_), "create descriptor");
  }
  Desc(const Desc&) = delete;
  Desc& operator=(const Desc&) = delete;
  ~Desc() {
    if (d_) cudnnBackendDestroyDescriptor(d_);
  }
  cudnnBackendDescriptor_t get() const { return d_; }
  template <class T>
  Desc& set(cudnnBackendAttributeName_t name, cudnnBackendAttributeType_t type, const T* values, int64_t count = 1) {
    check(cudnnBackendSetAttribute(d_, name, type, count, values), "set attribute");
    return *this;
  }
  Desc& desc(cudnnBackendAttributeName_t name, const Desc& other) {
    cudnnBackendDescriptor_t o = other.get();
    return set(name, CUDNN_TYPE_BACKEND_DESCRIPTOR, &o);
  }
  Desc& finalize(const char* what) {
    check(cudnnBackendFinalize(d_), what);
    return *this;
  }

 private:
  cudnnBackendDescriptor_t d_ = nullptr;
};

std::unique_ptr<Desc> tensor(int64_t uid, cudnnDataType_t type, const std::vector<int64_t>& dims,
                             const std::vector<int64_t>& strides, bool is_virtual, bool by_value = false) {
  auto t = std::make_unique<Desc>(CUDNN_BACKEND_TENSOR_DESCRIPTOR);
  const int64_t align = 16;
  const bool v = is_virtual, bv = by_value;
  t->set(CUDNN_ATTR_TENSOR_UNIQUE_ID, CUDNN_TYPE_INT64, &uid)
      .set(CUDNN_ATTR_TENSOR_DATA_TYPE, CUDNN_TYPE_DATA_TYPE, &type)
      .set(CUDNN_ATTR_TENSOR_DIMENSIONS, CUDNN_TYPE_INT64, dims.data(), static_cast<int64_t>(dims.size()))
      .set(CUDNN_ATTR_TENSOR_STRIDES, CUDNN_TYPE_INT64, strides.data(), static_cast<int64_t>(strides.size()))
      .set(CUDNN_ATTR_TENSOR_BYTE_ALIGNMENT, CUDNN_TYPE_INT64, &align)
      .set(CUDNN_ATTR_TENSOR_IS_VIRTUAL, CUDNN_TYPE_BOOLEAN, &v);
  if (by_value) t->set(CUDNN_ATTR_TENSOR_IS_BY_VALUE, CUDNN_TYPE_BOOLEAN, &bv);
  t->finalize("tensor descriptor");
  return t;
}

enum Uid : int64_t { kQ = 1, kK = 2, kV = 3, kO = 4, kScale = 5 };

struct Plan {
  cudnnHandle_t handle = nullptr;
  std::vector<std::unique_ptr<Desc>> keep;  // every descriptor the plan refers to
  std::unique_ptr<Desc> plan;
  int64_t workspace = 0;
  DeviceMemory workspace_memory;
  float scale = 1.0f;
  Plan() = default;
  Plan(Plan&& o) noexcept
      : handle(std::exchange(o.handle, nullptr)), keep(std::move(o.keep)), plan(std::move(o.plan)),
        workspace(o.workspace), workspace_memory(std::move(o.workspace_memory)), scale(o.scale) {}
  Plan& operator=(Plan&&) = delete;
  ~Plan() {
    keep.clear();
    plan.reset();
    if (handle) cudnnDestroy(handle);
  }
};

Plan build(CudaContext& ctx, const AttentionArgs& a) {
  Plan p;
  check(cudnnCreate(&p.handle), "cudnnCreate");
  check(cudnnSetStream(p.handle, ctx.stream()), "cudnnSetStream");
  const int64_t F = a.frames, H = a.heads, N = a.tokens, d = a.head_dim, D = H * d;
  const cudnnDataType_t io = a.t == DType::BF16 ? CUDNN_DATA_BFLOAT16 : CUDNN_DATA_HALF, f32 = CUDNN_DATA_FLOAT;
  auto add = [&](std::unique_ptr<Desc> t) -> Desc& {
    p.keep.push_back(std::move(t));
    return *p.keep.back();
  };
  // Q, V, O: [F, H, N, d]; Kᵀ: [F, H, d, N]; all strided views of qkv and out.
  Desc& q = add(tensor(kQ, io, {F, H, N, d}, {N * 3 * D, d, 3 * D, 1}, false));
  Desc& kt = add(tensor(kK, io, {F, H, d, N}, {N * 3 * D, d, 1, 3 * D}, false));
  Desc& v = add(tensor(kV, io, {F, H, N, d}, {N * 3 * D, d, 3 * D, 1}, false));
  Desc& o = add(tensor(kO, io, {F, H, N, d}, {N * D, d, D, 1}, false));
  Desc& scale = add(tensor(kScale, f32, {1, 1, 1, 1}, {1, 1, 1, 1}, false, true));
  const std::vector<int64_t> s_dims = {F, H, N, N}, s_strides = {H * N * N, N * N, N, 1};
  const std::vector<int64_t> r_dims = {F, H, N, 1}, r_strides = {H * N, N, 1, 1};
  int64_t uid = 100;
  Desc& s = add(tensor(uid++, f32, s_dims, s_strides, true));
  Desc& s1 = add(tensor(uid++, f32, s_dims, s_strides, true));
  Desc& mx = add(tensor(uid++, f32, r_dims, r_strides, true));
  Desc& s2 = add(tensor(uid++, f32, s_dims, s_strides, true));
  Desc& s3 = add(tensor(uid++, f32, s_dims, s_strides, true));
  Desc& sum = add(tensor(uid++, f32, r_dims, r_strides, true));
  Desc& prob = add(tensor(uid++, f32, s_dims, s_strides, true));

  std::vector<cudnnBackendDescriptor_t> ops;
  auto op = [&](std::unique_ptr<Desc> d) { ops.push_back(add(std::move(d)).get()); };
  auto matmul = [&](const Desc& A, const Desc& B, const Desc& C) {
    auto m = std::make_unique<Desc>(CUDNN_BACKEND_MATMUL_DESCRIPTOR);
    m->set(CUDNN_ATTR_MATMUL_COMP_TYPE, CUDNN_TYPE_DATA_TYPE, &f32).finalize("matmul descriptor");
    auto o2 = std::make_unique<Desc>(CUDNN_BACKEND_OPERATION_MATMUL_DESCRIPTOR);
    o2->desc(CUDNN_ATTR_OPERATION_MATMUL_ADESC, A).desc(CUDNN_ATTR_OPERATION_MATMUL_BDESC, B)
        .desc(CUDNN_ATTR_OPERATION_MATMUL_CDESC, C).desc(CUDNN_ATTR_OPERATION_MATMUL_DESC, *m)
        .finalize("matmul operation");
    add(std::move(m));
    op(std::move(o2));
  };
  auto pointwise = [&](cudnnPointwiseMode_t mode, const Desc& x, const Desc* b, const Desc& y) {
    auto m = std::make_unique<Desc>(CUDNN_BACKEND_POINTWISE_DESCRIPTOR);
    m->set(CUDNN_ATTR_POINTWISE_MODE, CUDNN_TYPE_POINTWISE_MODE, &mode)
        .set(CUDNN_ATTR_POINTWISE_MATH_PREC, CUDNN_TYPE_DATA_TYPE, &f32)
        .finalize("pointwise descriptor");
    auto o2 = std::make_unique<Desc>(CUDNN_BACKEND_OPERATION_POINTWISE_DESCRIPTOR);
    o2->desc(CUDNN_ATTR_OPERATION_POINTWISE_PW_DESCRIPTOR, *m).desc(CUDNN_ATTR_OPERATION_POINTWISE_XDESC, x);
    if (b) o2->desc(CUDNN_ATTR_OPERATION_POINTWISE_BDESC, *b);
    o2->desc(CUDNN_ATTR_OPERATION_POINTWISE_YDESC, y).finalize("pointwise operation");
    add(std::move(m));
    op(std::move(o2));
  };
  auto reduce = [&](cudnnReduceTensorOp_t mode, const Desc& x, const Desc& y) {
    auto m = std::make_unique<Desc>(CUDNN_BACKEND_REDUCTION_DESCRIPTOR);
    m->set(CUDNN_ATTR_REDUCTION_OPERATOR, CUDNN_TYPE_REDUCTION_OPERATOR_TYPE, &mode)
        .set(CUDNN_ATTR_REDUCTION_COMP_TYPE, CUDNN_TYPE_DATA_TYPE, &f32)
        .finalize("reduction descriptor");
    auto o2 = std::make_unique<Desc>(CUDNN_BACKEND_OPERATION_REDUCTION_DESCRIPTOR);
    o2->desc(CUDNN_ATTR_OPERATION_REDUCTION_XDESC, x).desc(CUDNN_ATTR_OPERATION_REDUCTION_YDESC, y)
        .desc(CUDNN_ATTR_OPERATION_REDUCTION_DESC, *m).finalize("reduction operation");
    add(std::move(m));
    op(std::move(o2));
  };
  matmul(q, kt, s);
  pointwise(CUDNN_POINTWISE_MUL, s, &scale, s1);
  reduce(CUDNN_REDUCE_TENSOR_MAX, s1, mx);
  pointwise(CUDNN_POINTWISE_SUB, s1, &mx, s2);
  pointwise(CUDNN_POINTWISE_EXP, s2, nullptr, s3);
  reduce(CUDNN_REDUCE_TENSOR_ADD, s3, sum);
  pointwise(CUDNN_POINTWISE_DIV, s3, &sum, prob);
  matmul(prob, v, o);

  Desc& graph = add(std::make_unique<Desc>(CUDNN_BACKEND_OPERATIONGRAPH_DESCRIPTOR));
  graph.set(CUDNN_ATTR_OPERATIONGRAPH_HANDLE, CUDNN_TYPE_HANDLE, &p.handle)
      .set(CUDNN_ATTR_OPERATIONGRAPH_OPS, CUDNN_TYPE_BACKEND_DESCRIPTOR, ops.data(), static_cast<int64_t>(ops.size()))
      .finalize("operation graph (cuDNN found no fused attention for it)");
  Desc& heur = add(std::make_unique<Desc>(CUDNN_BACKEND_ENGINEHEUR_DESCRIPTOR));
  const cudnnBackendHeurMode_t mode = CUDNN_HEUR_MODE_A;
  heur.desc(CUDNN_ATTR_ENGINEHEUR_OPERATION_GRAPH, graph)
      .set(CUDNN_ATTR_ENGINEHEUR_MODE, CUDNN_TYPE_HEUR_MODE, &mode)
      .finalize("engine heuristics");
  constexpr int64_t kConfigs = 8;
  std::vector<std::unique_ptr<Desc>> configs;
  std::vector<cudnnBackendDescriptor_t> raw;
  for (int64_t i = 0; i < kConfigs; ++i) {
    configs.push_back(std::make_unique<Desc>(CUDNN_BACKEND_ENGINECFG_DESCRIPTOR));
    raw.push_back(configs.back()->get());
  }
  int64_t found = 0;
  check(cudnnBackendGetAttribute(heur.get(), CUDNN_ATTR_ENGINEHEUR_RESULTS, CUDNN_TYPE_BACKEND_DESCRIPTOR, kConfigs,
                                 &found, raw.data()),
        "engine heuristics' results");
  std::string tried;
  for (int64_t i = 0; i < found && !p.plan; ++i) {
    auto plan = std::make_unique<Desc>(CUDNN_BACKEND_EXECUTION_PLAN_DESCRIPTOR);
    plan->set(CUDNN_ATTR_EXECUTION_PLAN_HANDLE, CUDNN_TYPE_HANDLE, &p.handle)
        .desc(CUDNN_ATTR_EXECUTION_PLAN_ENGINE_CONFIG, *configs[static_cast<size_t>(i)]);
    const cudnnStatus_t st = cudnnBackendFinalize(plan->get());
    if (st == CUDNN_STATUS_SUCCESS) {
      p.plan = std::move(plan);
    } else {
      tried += std::string(tried.empty() ? "" : ", ") + cudnnGetErrorString(st);
    }
  }
  PIXOOD_CHECK(p.plan != nullptr, "cuDNN attention: no engine of {} for {} frames x {} heads x {} tokens x d {} ({})",
               found, F, H, N, d, tried.empty() ? "none offered" : tried);
  for (auto& c : configs) p.keep.push_back(std::move(c));
  int64_t count = 0;
  check(cudnnBackendGetAttribute(p.plan->get(), CUDNN_ATTR_EXECUTION_PLAN_WORKSPACE_SIZE, CUDNN_TYPE_INT64, 1, &count,
                                 &p.workspace),
        "workspace size");
  p.workspace_memory = DeviceMemory(static_cast<size_t>(p.workspace));
  p.scale = 1.0f / std::sqrt(static_cast<float>(d));
  return p;
}

constexpr int kCudnnTag = 0;

}  // namespace

bool cudnn_attention_built() { return true; }

void cudnn_attention(CudaContext& ctx, const AttentionArgs& a) {
  if (ctx.skip() || a.tokens <= 0) return;
  PIXOOD_CHECK(a.t != DType::F32, "cuDNN attention computes in fp16 or bf16");
  PIXOOD_CHECK(a.rope_cos == nullptr, "cuDNN attention: no RoPE (DINOv3 models use the own kernel)");
  const int64_t shape = ((a.tokens * 1024 + a.heads) * 1024 + a.head_dim) * 64 + a.frames;
  Plan& p = ctx.cached<Plan>(&kCudnnTag, shape, static_cast<int64_t>(a.t), [&] {
    PIXOOD_CHECK(ctx.mode() != CudaContext::Mode::Capture,
                 "cuDNN attention: a plan was first asked for during a capture");
    return build(ctx, a);
  });
  const int64_t uids[] = {kQ, kK, kV, kO, kScale};
  const int64_t D = int64_t{a.heads} * a.head_dim;
  const auto* qkv = static_cast<const char*>(a.qkv);
  const size_t el = dtype_bytes(a.t);
  void* ptrs[] = {const_cast<char*>(qkv), const_cast<char*>(qkv + D * el), const_cast<char*>(qkv + 2 * D * el), a.out,
                  &p.scale};
  Desc pack(CUDNN_BACKEND_VARIANT_PACK_DESCRIPTOR);
  void* ws = p.workspace_memory.get();
  pack.set(CUDNN_ATTR_VARIANT_PACK_UNIQUE_IDS, CUDNN_TYPE_INT64, uids, 5)
      .set(CUDNN_ATTR_VARIANT_PACK_DATA_POINTERS, CUDNN_TYPE_VOID_PTR, ptrs, 5)
      .set(CUDNN_ATTR_VARIANT_PACK_WORKSPACE, CUDNN_TYPE_VOID_PTR, &ws)
      .finalize("variant pack");
  check(cudnnSetStream(p.handle, ctx.stream()), "cudnnSetStream");
  check(cudnnBackendExecute(p.handle, p.plan->get(), pack.get()), "cudnnBackendExecute");
}

#else

bool cudnn_attention_built() { return false; }

void cudnn_attention(CudaContext&, const AttentionArgs&) {
#ifdef PIXOOD_CUDA_EMU
  fail("cuDNN attention runs cuDNN's own kernels, which cuda-emu does not execute: use the own attention kernel");
#else
  fail("this build of the CUDA backend has no cuDNN (configure where cuDNN 9 is installed: cmake/Cuda.cmake)");
#endif
}

#endif

}  // namespace pixood::cuda
