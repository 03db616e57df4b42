// Linear layers on oneDNN matmul: weights reordered once into the layout the GEMM kernel wants; bias, exact GELU
// and the LayerScale residual (binary mul + sum post-ops) fused into the GEMM's epilogue. bf16 without a native
// bf16 matmul (Bf16Path::Fp32Kernels): the fp32 matmul on bf16-rounded weights (once) and activations (per call).
#include <dnnl.hpp>

#include <cmath>
#include <string>
#include <vector>

#include "backend/cpu/cpu_context.h"
#include "backend/cpu/cpu_kernels.h"
#include "backend/cpu/onednn_context.h"
#include "backend/cpu/scratch.h"
#include "core/check.h"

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

// The matmul of one (layer, rows, epilogue), kept in the execution context (one per plan) and reused by every
// later frame of that size; its memory objects get this call's data handles. Where oneDNN has no optimised
// kernel for the fused epilogue (it falls back to its reference matmul: oneDNN 2.6 on AVX2 for binary_mul + sum,
// ~1000x slower), the epilogue is split off: the GEMM with its bias writes `partial`, and a loop applies the rest.
struct LinearPrim {
  dnnl::matmul matmul;
  memory src, dst, gamma;
  size_t scratchpad = 0;
  bool split = false;
  std::vector<float> partial;  // [rows, N] when split
};

bool is_reference_impl(const dnnl::matmul::primitive_desc& pd) {
  return std::string(pd.impl_info_str()).rfind("ref", 0) == 0;
}

// y = epilogue(partial): exact-erf GELU, or y += γ ⊙ partial.
void apply_epilogue(const Epilogue& e, const float* partial, int64_t rows, int64_t n, float* y) {
#pragma omp parallel for schedule(static)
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

void linear(CpuContext& cctx, const PreparedLinear& layer, const float* x, int64_t rows, float* y,
            const Epilogue& e) {
  const auto& l = static_cast<const OneDnnLinear&>(layer);
  auto& ctx = OneDnnContext::get();
  const int64_t k = l.in_features, n = l.out_features;
  LinearPrim* prim = &cctx.cached<LinearPrim>(&l, rows, static_cast<int64_t>(e.kind), [&] {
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
      LinearPrim p{dnnl::matmul(pd), memory(src, ctx.engine, DNNL_MEMORY_NONE),
                   memory(dst, ctx.engine, DNNL_MEMORY_NONE), memory(gamma, ctx.engine, DNNL_MEMORY_NONE),
                   pd.scratchpad_desc().get_size(), split, {}};
      if (split) p.partial.resize(static_cast<size_t>(rows * n));
      return p;
  });
  // bf16 converts (or, on fp32 kernels, rounds) the activations once per call; fp32 uses them in place.
  const void* src_ptr = x;
  if (l.round_activations) {
    float* staging = scratch_floats(ScratchSlot::Bf16Staging, static_cast<size_t>(rows * k));
    round_to_bf16(x, staging, rows * k);
    src_ptr = staging;
  } else if (l.compute_type == dt::bf16) {
    auto* staging = reinterpret_cast<uint16_t*>(scratch_floats(ScratchSlot::Bf16Staging, static_cast<size_t>(rows * k + 1) / 2));
    to_bf16(x, staging, rows * k);
    src_ptr = staging;
  }
  prim->src.set_data_handle(const_cast<void*>(src_ptr));
  prim->dst.set_data_handle(prim->split ? prim->partial.data() : y);
  std::unordered_map<int, memory> args = {{DNNL_ARG_SRC, prim->src},
                                          {DNNL_ARG_WEIGHTS, l.weights},
                                          {DNNL_ARG_DST, prim->dst},
                                          {DNNL_ARG_SCRATCHPAD, thread_scratchpad(prim->scratchpad)}};
  if (l.bias) args[DNNL_ARG_BIAS] = l.bias;
  if (e.kind == Epilogue::Kind::ScaledResidual) {
    PIXOOD_CHECK(e.gamma != nullptr, "ScaledResidual epilogue without gamma");
    if (!prim->split) {
      prim->gamma.set_data_handle(const_cast<float*>(e.gamma));
      args[DNNL_ARG_ATTR_MULTIPLE_POST_OP(0) | DNNL_ARG_SRC_1] = prim->gamma;
    }
  }
  prim->matmul.execute(cctx.stream(), args);
  cctx.stream().wait();
  if (prim->split) apply_epilogue(e, prim->partial.data(), rows, n, y);
}

}  // namespace pixood::cpu
