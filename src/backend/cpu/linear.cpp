// Linear layers on oneDNN matmul: weights reordered once into the layout the GEMM kernel wants; bias, exact GELU
// and the LayerScale residual (binary mul + sum post-ops) fused into the GEMM's epilogue; blocks of rows in the
// pool, each GEMM single-threaded. bf16 without a native
// bf16 matmul (Bf16Path::Fp32Kernels): the fp32 matmul on bf16-rounded weights (once) and activations (per call).
#include <dnnl.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <unordered_map>
#include <vector>

#include "backend/cpu/cpu_context.h"
#include "backend/cpu/cpu_kernels.h"
#include "backend/cpu/onednn_context.h"
#include "backend/cpu/scratch.h"
#include "core/check.h"
#include "core/thread_pool.h"

namespace pixood::cpu {

namespace {

using dnnl::memory;
using tag = memory::format_tag;
using dt = memory::data_type;

class OneDnnLinear : public PreparedLinear {
 public:
  memory weights;  // packed [K, N]
  memory bias;     // [1, N] f32, or empty
  dt compute_type = dt::f32;
  bool round_activations = false;  // bf16 on fp32 kernels (Bf16Path::Fp32Kernels): weights were rounded once
};

// Rows per block: blocks run in parallel in the pool (core/thread_pool.h), each GEMM single-threaded inside its
// block, so no OpenMP team (and no barrier a descheduled thread must reach) is involved; 64 rows keep a block's
// output in L2 and give a ViT-S layer 16 blocks to share out.
constexpr int64_t kRowBlock = 64;

// The matmul of one (layer, block rows, epilogue), kept in the execution context (one per plan) and reused by every
// later frame of that size. Where oneDNN has no optimised kernel for the fused epilogue (it falls back to its
// reference matmul: oneDNN 2.6 on AVX2 for binary_mul + sum, ~1000x slower), the epilogue is split off: the GEMM
// with its bias writes a partial block, and a loop applies the rest.
struct LinearPrim {
  dnnl::matmul matmul;
  size_t scratchpad = 0;
  bool split = false;
};

struct LinearPrims {
  LinearPrim full, last;  // kRowBlock rows; the last, shorter block (if any)
  int64_t block = 0;
};

bool is_reference_impl(const dnnl::matmul::primitive_desc& pd) {
  return std::string(pd.impl_info_str()).rfind("ref", 0) == 0;
}

// y = epilogue(partial) over rows: exact-erf GELU, or y += γ ⊙ partial.
void apply_epilogue(const Epilogue& e, const float* partial, int64_t rows, int64_t n, float* y) {
  for (int64_t m = 0; m < rows; ++m) {
    const float* t = partial + m * n;
    float* out = y + m * n;
    if (e.kind == Epilogue::Kind::Gelu) {
      for (int64_t j = 0; j < n; ++j) out[j] = 0.5f * t[j] * (1.0f + std::erf(t[j] * 0.70710678118654752f));
    } else {
      for (int64_t j = 0; j < n; ++j) out[j] += e.gamma[j] * t[j];
    }
  }
}

memory::desc weights_any(int64_t k, int64_t n, dt type) { return memory::desc({k, n}, type, tag::any); }

}  // namespace

std::unique_ptr<PreparedLinear> prepare_linear(const Tensor& weight, const Tensor& bias, Precision precision) {
  PIXOOD_CHECK(weight.rank() == 2, "linear weight must be [out, in], got {}", shape_str(weight.shape()));
  auto& ctx = OneDnnContext::get();
  auto l = std::make_unique<OneDnnLinear>();
  const int64_t n = weight.dim(0), k = weight.dim(1);
  l->out_features = n;
  l->in_features = k;
  l->precision = precision;
  const bool bf16 = precision == Precision::BF16, native = bf16 && bf16_path() == Bf16Path::Native;
  l->compute_type = native ? dt::bf16 : dt::f32;
  l->round_activations = bf16 && !native;
  const Tensor w32 = weight.to_f32();
  const float* w = w32.data_as<float>();
  std::vector<float> rounded;
  if (l->round_activations) {
    rounded.resize(static_cast<size_t>(n * k));
    round_to_bf16(w, rounded.data(), n * k);
    w = rounded.data();
  }
  // A representative row count picks the packed layout; brgemm matmul keeps it for every other row count.
  const memory::desc src({1024, k}, l->compute_type, tag::ab), dst({1024, n}, dt::f32, tag::ab);
  dnnl::stream stream(ctx.engine);  // prepare may run in several threads at once: a stream of its own
  const auto pd = dnnl::matmul::primitive_desc(dnnl::matmul::desc(src, weights_any(k, n, l->compute_type), dst),
                                               ctx.engine);
  // W is [N, K] row-major = the [K, N] matrix in "ba" order.
  memory plain(memory::desc({k, n}, dt::f32, tag::ba), ctx.engine, const_cast<float*>(w));
  l->weights = memory(pd.weights_desc(), ctx.engine);
  dnnl::reorder(plain, l->weights).execute(stream, plain, l->weights);
  if (!bias.empty()) {
    PIXOOD_CHECK(bias.numel() == n, "linear bias has {} values, expected {}", bias.numel(), n);
    l->bias = memory(memory::desc({1, n}, dt::f32, tag::ab), ctx.engine);
    const Tensor b32 = bias.to_f32();
    std::copy_n(b32.data_as<float>(), n, static_cast<float*>(l->bias.get_data_handle()));
  }
  stream.wait();
  l->bytes = l->weights.get_desc().get_size() + (l->bias ? static_cast<size_t>(n) * sizeof(float) : 0);
  return l;
}

namespace {

LinearPrim make_prim(const OneDnnLinear& l, int64_t rows, const Epilogue& e) {
  auto& ctx = OneDnnContext::get();
  const int64_t k = l.in_features, n = l.out_features;
  const memory::desc src({rows, k}, l.compute_type, tag::ab), dst({rows, n}, dt::f32, tag::ab);
  const memory::desc gamma({1, n}, dt::f32, tag::ab);
  dnnl::post_ops po;
  if (e.kind == Epilogue::Kind::Gelu) po.append_eltwise(1.0f, dnnl::algorithm::eltwise_gelu_erf, 0.0f, 0.0f);
  if (e.kind == Epilogue::Kind::ScaledResidual) {
    po.append_binary(dnnl::algorithm::binary_mul, gamma);
    po.append_sum(1.0f);
  }
  dnnl::primitive_attr attr = user_scratchpad_attr();
  attr.set_post_ops(po);
  const memory::desc bias_md = l.bias ? l.bias.get_desc() : memory::desc();
  const dnnl::matmul::desc md(src, l.weights.get_desc(), bias_md, dst);
  auto pd = dnnl::matmul::primitive_desc(md, attr, ctx.engine);
  bool split = false;
  if (e.kind != Epilogue::Kind::None && is_reference_impl(pd)) {
    pd = dnnl::matmul::primitive_desc(md, user_scratchpad_attr(), ctx.engine);
    split = true;
  }
  return LinearPrim{dnnl::matmul(pd), pd.scratchpad_desc().get_size(), split};
}

}  // namespace

void linear(CpuContext& cctx, const PreparedLinear& layer, const float* x, int64_t rows, float* y,
            const Epilogue& e) {
  const auto& l = backend_cast<const OneDnnLinear>(layer, "cpu", "a linear layer");
  PIXOOD_CHECK(e.kind != Epilogue::Kind::ScaledResidual || e.gamma != nullptr, "ScaledResidual epilogue without gamma");
  const auto& engine = OneDnnContext::get().engine;
  const int64_t k = l.in_features, n = l.out_features;
  // On one thread (or inside a task) one GEMM over every row: as fast as it gets there, and the same numbers (a
  // row's products do not depend on how the rows are blocked; ThreadPool.SessionMapsAreBitIdenticalForEveryThreadCount).
  const bool one_block = in_pool_task() || pool_thread_count() == 1;
  const LinearPrims& p = cctx.cached<LinearPrims>(&l, rows, static_cast<int64_t>(e.kind) * 2 + one_block, [&] {
    LinearPrims q;
    q.block = one_block ? rows : std::min(kRowBlock, rows);
    q.full = make_prim(l, q.block, e);
    if (rows % q.block) q.last = make_prim(l, rows % q.block, e);
    return q;
  });
  parallel_blocks(rows, p.block, [&](int64_t r0, int64_t r1) {
    const int64_t rb = r1 - r0;
    const LinearPrim& prim = rb == p.block ? p.full : p.last;
    // bf16 converts (or, on fp32 kernels, rounds) the block's activations; fp32 uses them in place.
    const void* src_ptr = x + r0 * k;
    if (l.round_activations) {
      float* staging = scratch_floats(ScratchSlot::Bf16Staging, static_cast<size_t>(rb * k));
      round_to_bf16(x + r0 * k, staging, rb * k);
      src_ptr = staging;
    } else if (l.compute_type == dt::bf16) {
      auto* staging = reinterpret_cast<uint16_t*>(scratch_floats(ScratchSlot::Bf16Staging, static_cast<size_t>(rb * k + 1) / 2));
      to_bf16(x + r0 * k, staging, rb * k);
      src_ptr = staging;
    }
    float* out = y + r0 * n;
    float* dst = prim.split ? scratch_floats(ScratchSlot::LinearPartial, static_cast<size_t>(rb * n)) : out;
    const memory src_m(memory::desc({rb, k}, l.compute_type, tag::ab), engine, const_cast<void*>(src_ptr));
    const memory dst_m(memory::desc({rb, n}, dt::f32, tag::ab), engine, dst);
    std::unordered_map<int, memory> args = {{DNNL_ARG_SRC, src_m},
                                            {DNNL_ARG_WEIGHTS, l.weights},
                                            {DNNL_ARG_DST, dst_m},
                                            {DNNL_ARG_SCRATCHPAD, thread_scratchpad(prim.scratchpad)}};
    if (l.bias) args[DNNL_ARG_BIAS] = l.bias;
    if (e.kind == Epilogue::Kind::ScaledResidual && !prim.split) {
      args[DNNL_ARG_ATTR_MULTIPLE_POST_OP(0) | DNNL_ARG_SRC_1] =
          memory(memory::desc({1, n}, dt::f32, tag::ab), engine, const_cast<float*>(e.gamma));
    }
    dnnl::stream& stream = thread_stream();
    prim.matmul.execute(stream, args);
    stream.wait();
    if (prim.split) apply_epilogue(e, dst, rb, n, out);
  });
}

}  // namespace pixood::cpu
