// Int8 linear layers (Precision::INT8, backend/int8.h): weights quantized per output channel once and packed for
// oneDNN's s8 × s8 → s32 matmul; per call, blocks of rows run in parallel (the pool), each in one thread:
// quantize its tokens (quantize.cpp), the integer GEMM (oneDNN, single-threaded inside the block, L2-sized
// operands), then the dequantizing epilogue straight into y. oneDNN 2.6 has no per-row source scale, and its
// fused output scales leave the fast brgemm kernel, so the scales are applied by the epilogue.
#include <dnnl.hpp>

#include <algorithm>
#include <vector>

#include "backend/cpu/cpu_context.h"
#include "backend/cpu/cpu_kernels.h"
#include "backend/cpu/int8_path.h"
#include "backend/cpu/onednn_context.h"
#include "backend/cpu/scratch.h"
#include "backend/int8.h"
#include "core/check.h"
#include "core/thread_pool.h"

namespace pixood::cpu {

namespace {

using dnnl::memory;
using tag = memory::format_tag;
using dt = memory::data_type;

// Rows per block: the block's int32 products (≤ 64 × 1536 × 4 B) stay in L2 and a ViT-S layer has 16 blocks to
// share out, so a thread that loses its core for a while does not hold up the other.
constexpr int64_t kRowBlock = 64;

class Int8Linear : public PreparedLinear {
 public:
  memory weights;                  // packed s8 [K, N] with oneDNN's s8 source compensation
  std::vector<float> scales, bias; // s_n [N]; b [N] or empty
  int max_q = 127;
};

struct Int8Prims {
  dnnl::matmul full, last;  // kRowBlock rows; the last, shorter block (if any)
  int64_t block = 0;
  size_t scratchpad = 0;
};

dnnl::matmul::primitive_desc product_pd(int64_t rows, int64_t k, int64_t n, const memory::desc& weights) {
  return dnnl::matmul::primitive_desc(
      dnnl::matmul::desc(memory::desc({rows, k}, dt::s8, tag::ab), weights, memory::desc({rows, n}, dt::s32, tag::ab)),
      user_scratchpad_attr(), OneDnnContext::get().engine);
}

const char kPrimsTag = 0;

// Runs fn(row0, rows, acc [rows, N], row_scales [rows]) for every block of x's rows, blocks in parallel.
template <class Fn>
void for_each_block(CpuContext& cctx, const Int8Linear& l, const float* x, int64_t rows, Fn fn) {
  const int64_t k = l.in_features, n = l.out_features;
  const int64_t block = std::min(kRowBlock, rows), blocks = (rows + block - 1) / block;
  Int8Prims& p = cctx.cached<Int8Prims>(&l, rows, reinterpret_cast<intptr_t>(&kPrimsTag), [&] {
    Int8Prims q;
    q.block = block;
    const auto full = product_pd(block, k, n, l.weights.get_desc());
    q.full = dnnl::matmul(full);
    q.scratchpad = full.scratchpad_desc().get_size();
    if (rows % block) {
      const auto last = product_pd(rows % block, k, n, l.weights.get_desc());
      q.last = dnnl::matmul(last);
      q.scratchpad = std::max(q.scratchpad, last.scratchpad_desc().get_size());
    }
    return q;
  });
  const auto& engine = OneDnnContext::get().engine;
  parallel_for(blocks, [&](int64_t b) {
    auto* xq = reinterpret_cast<int8_t*>(scratch_floats(ScratchSlot::Int8Rows, static_cast<size_t>(block * k + 3) / 4));
    auto* acc = reinterpret_cast<int32_t*>(scratch_floats(ScratchSlot::Int8Products, static_cast<size_t>(block * n)));
    float* sx = scratch_floats(ScratchSlot::Int8Scales, static_cast<size_t>(block));
    dnnl::stream& stream = thread_stream();
    const int64_t r0 = b * block, rb = std::min(block, rows - r0);
    quantize_rows(x + r0 * k, rb, k, xq, sx);
    memory src(memory::desc({rb, k}, dt::s8, tag::ab), engine, xq);
    memory dst(memory::desc({rb, n}, dt::s32, tag::ab), engine, acc);
    (rb == block ? p.full : p.last)
        .execute(stream, {{DNNL_ARG_SRC, src}, {DNNL_ARG_WEIGHTS, l.weights}, {DNNL_ARG_DST, dst},
                          {DNNL_ARG_SCRATCHPAD, thread_scratchpad(p.scratchpad)}});
    stream.wait();
    fn(r0, rb, acc, sx);
  });
}

}  // namespace

std::unique_ptr<PreparedLinear> prepare_linear_int8(const Tensor& weight, const Tensor& bias) {
  PIXOOD_CHECK(weight.rank() == 2, "linear weight must be [out, in], got {}", shape_str(weight.shape()));
  const Int8Path path = int8_path();
  PIXOOD_CHECK(path != Int8Path::None, "int8: oneDNN has no int8 matmul on this CPU");
  auto& ctx = OneDnnContext::get();
  auto l = std::make_unique<Int8Linear>();
  const int64_t n = weight.dim(0), k = weight.dim(1);
  l->out_features = n;
  l->in_features = k;
  l->precision = Precision::INT8;
  l->max_q = int8_weight_max(path);
  const Tensor w32 = weight.to_f32();
  Int8Weights q = quantize_weights(w32.data_as<float>(), n, k, l->max_q);
  l->scales = std::move(q.scale);
  const auto pd = product_pd(kRowBlock, k, n, memory::desc({k, n}, dt::s8, tag::any));
  dnnl::stream stream(ctx.engine);  // prepare may run in several threads at once: a stream of its own
  // W is [N, K] row-major = the [K, N] matrix in "ba" order.
  memory plain(memory::desc({k, n}, dt::s8, tag::ba), ctx.engine, q.q.data());
  l->weights = memory(pd.weights_desc(), ctx.engine);
  dnnl::reorder(plain, l->weights).execute(stream, plain, l->weights);
  stream.wait();
  if (!bias.empty()) {
    PIXOOD_CHECK(bias.numel() == n, "linear bias has {} values, expected {}", bias.numel(), n);
    l->bias = bias.to_f32_vector();
  }
  l->bytes = l->weights.get_desc().get_size() + (l->scales.size() + l->bias.size()) * sizeof(float);
  return l;
}

void linear_int8(CpuContext& cctx, const PreparedLinear& layer, const float* x, int64_t rows, float* y,
                 const Epilogue& e) {
  const auto& l = backend_cast<const Int8Linear>(layer, "cpu", "an int8 linear layer");
  PIXOOD_CHECK(e.kind != Epilogue::Kind::ScaledResidual || e.gamma != nullptr, "ScaledResidual epilogue without gamma");
  const int64_t n = l.out_features;
  const float* bias = l.bias.empty() ? nullptr : l.bias.data();
  for_each_block(cctx, l, x, rows, [&](int64_t r0, int64_t rb, const int32_t* acc, const float* sx) {
    dequantize_rows(acc, rb, n, sx, l.scales.data(), bias, e, y + r0 * n);
  });
}

void int8_products(CpuContext& cctx, const PreparedLinear& layer, const float* x, int64_t rows, int32_t* acc_out) {
  const auto& l = backend_cast<const Int8Linear>(layer, "cpu", "an int8 linear layer");
  const int64_t n = l.out_features;
  for_each_block(cctx, l, x, rows, [&](int64_t r0, int64_t rb, const int32_t* acc, const float*) {
    std::copy_n(acc, rb * n, acc_out + r0 * n);
  });
}

int int8_weight_max_of(const PreparedLinear& layer) { return backend_cast<const Int8Linear>(layer, "cpu", "an int8 linear layer").max_q; }

}  // namespace pixood::cpu
