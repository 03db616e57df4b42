// Per-class nearest-prototype squared distance in bf16 (AMX / AVX-512 BF16 through oneDNN matmul, fp32
// accumulation): for row chunks of e, dst = ‖μ̂‖² − 2 ê·μ̂ with the scale and the norm fused as post-ops, then a
// row minimum. ‖ê‖² and ‖μ̂‖² are taken of the bf16-rounded vectors, so d² is the distance between the rounded
// vectors (never meaningfully negative) rather than a mix of rounded and unrounded terms. Where oneDNN has no bf16
// matmul, the fp32 kernel (prototypes.cpp) computes the same distances on the rounded prototypes and rows.
#include <dnnl.hpp>

#include <algorithm>
#include <map>

#include "backend/cpu/cpu_context.h"
#include "backend/cpu/cpu_kernels.h"
#include "backend/cpu/cpu_prototypes.h"
#include "backend/cpu/onednn_context.h"
#include "backend/cpu/scratch.h"
#include "core/check.h"
#include "core/half.h"
#include "core/thread_pool.h"

namespace pixood::cpu {

namespace {

using dnnl::memory;
using tag = memory::format_tag;
using dt = memory::data_type;
constexpr int64_t kChunkRows = 128;  // rows per matmul: the [rows, K] tile stays in L2

class Bf16Prototypes : public PreparedPrototypes {
 public:
  struct Class {
    memory weights;  // packed bf16 [D, K]
    memory norms;    // f32 [1, K]
  };
  std::vector<Class> classes;
};

// Bf16Path::Fp32Kernels: the fp32 packing of the bf16-rounded prototypes, labelled bf16.
std::unique_ptr<PreparedPrototypes> prepare_rounded(const std::vector<Tensor>& classes) {
  std::vector<Tensor> rounded;
  for (const Tensor& t : classes) {
    PIXOOD_CHECK(t.rank() == 2, "prototypes must be [K, D], got {}", shape_str(t.shape()));
    const Tensor f = t.to_f32();
    std::vector<float> r(static_cast<size_t>(f.numel()));
    round_to_bf16(f.data_as<float>(), r.data(), f.numel());
    rounded.push_back(Tensor::from_f32(f.shape(), r));
  }
  auto p = prepare_prototypes(rounded, Precision::FP32);
  p->precision = Precision::BF16;
  return p;
}

void min_sq_distance_rounded(const CpuPrototypes& pp, const float* e, int64_t rows, int64_t e_stride, float* out) {
  const int64_t D = pp.dim;
  float* er = scratch_floats(ScratchSlot::Bf16Staging, static_cast<size_t>(rows * D));
  parallel_blocks(rows, block_size_for(rows, 64), [&](int64_t lo, int64_t hi) {
    for (int64_t r = lo; r < hi; ++r) round_to_bf16(e + r * e_stride, er + r * D, D);
  });
  min_sq_distance_packed(pp, er, rows, D, out);
}

}  // namespace

std::unique_ptr<PreparedPrototypes> prepare_prototypes_bf16(const std::vector<Tensor>& classes) {
  if (bf16_path() != Bf16Path::Native) return prepare_rounded(classes);
  auto& ctx = OneDnnContext::get();
  auto p = std::make_unique<Bf16Prototypes>();
  p->precision = Precision::BF16;
  p->dim = classes.at(0).dim(1);
  const int64_t D = p->dim;
  for (const Tensor& t : classes) {
    PIXOOD_CHECK(t.rank() == 2 && t.dim(0) >= 1 && t.dim(1) == D, "prototypes must be [K, {}] with K >= 1, got {}", D,
                 shape_str(t.shape()));
    const int64_t K = t.dim(0);
    p->counts.push_back(K);
    const Tensor f = t.to_f32();
    std::vector<uint16_t> rounded(static_cast<size_t>(K * D));
    to_bf16(f.data_as<float>(), rounded.data(), K * D);
    Bf16Prototypes::Class c;
    c.norms = memory(memory::desc({1, K}, dt::f32, tag::ab), ctx.engine);
    auto* norms = static_cast<float*>(c.norms.get_data_handle());
    for (int64_t k = 0; k < K; ++k) {
      float s = 0;
      for (int64_t i = 0; i < D; ++i) {
        const float v = bf16_to_f32(rounded[static_cast<size_t>(k * D + i)]);
        s += v * v;
      }
      norms[k] = s;
    }
    const memory::desc src({kChunkRows, D}, dt::bf16, tag::ab), dst({kChunkRows, K}, dt::f32, tag::ab);
    const auto pd = dnnl::matmul::primitive_desc(
        dnnl::matmul::desc(src, memory::desc({D, K}, dt::bf16, tag::any), dst), ctx.engine);
    memory plain(memory::desc({D, K}, dt::bf16, tag::ba), ctx.engine, rounded.data());  // μ [K, D] = [D, K] "ba"
    c.weights = memory(pd.weights_desc(), ctx.engine);
    dnnl::stream stream(ctx.engine);  // prepare may run in several threads at once
    dnnl::reorder(plain, c.weights).execute(stream, plain, c.weights);
    stream.wait();
    p->bytes += c.weights.get_desc().get_size() + static_cast<size_t>(K) * sizeof(float);
    p->classes.push_back(std::move(c));
  }
  return p;
}

void min_sq_distance_bf16(CpuContext& cctx, const PreparedPrototypes& prototypes, const MinSqDistanceArgs& args) {
  const float* e = args.e;
  const int64_t rows = args.rows, e_stride = args.e_pitch(prototypes.dim);
  float* out = args.out;
  if (const auto* packed = dynamic_cast<const CpuPrototypes*>(&prototypes)) {
    return min_sq_distance_rounded(*packed, e, rows, e_stride, out);
  }
  const auto& pp = backend_cast<const Bf16Prototypes>(prototypes, "cpu", "bf16 prototypes");
  auto& ctx = OneDnnContext::get();
  const int64_t D = pp.dim, C = static_cast<int64_t>(pp.classes.size());
  int64_t kmax = 0;
  for (int64_t k : pp.counts) kmax = std::max(kmax, k);
  // ê [rows, D] bf16 and ‖ê‖².
  auto* eb = reinterpret_cast<uint16_t*>(scratch_floats(ScratchSlot::Bf16Staging, static_cast<size_t>(rows * D + 1) / 2));
  float* e_norm = scratch_floats(ScratchSlot::PrototypeNorms, static_cast<size_t>(rows));
  parallel_blocks(rows, block_size_for(rows, 64), [&](int64_t lo, int64_t hi) {
    for (int64_t r = lo; r < hi; ++r) {
      to_bf16(e + r * e_stride, eb + r * D, D);
      float s = 0;
      for (int64_t i = 0; i < D; ++i) {
        const float v = bf16_to_f32(eb[r * D + i]);
        s += v * v;
      }
      e_norm[r] = s;
    }
  });
  // The primitive of each (class, chunk rows), made here (the context's cache is the calling thread's), then one
  // task per (row chunk, class), handed out dynamically, each GEMM single-threaded inside its task.
  using Prim = std::pair<dnnl::matmul, size_t>;
  const int64_t chunks = (rows + kChunkRows - 1) / kChunkRows;
  std::vector<Prim*> prims(static_cast<size_t>(2 * C), nullptr);
  size_t pad_bytes = 0;
  for (int64_t c = 0; c < C; ++c) {
    const auto& cls = pp.classes[static_cast<size_t>(c)];
    const int64_t K = pp.counts[static_cast<size_t>(c)];
    for (const int64_t n : {std::min(kChunkRows, rows), rows % kChunkRows}) {
      if (n == 0) continue;
      // Per (class, row count): the primitive and its scratchpad size, kept in the plan's context.
      Prim& prim = cctx.cached<Prim>(&cls, n, 0, [&] {
        dnnl::primitive_attr attr = user_scratchpad_attr();
        attr.set_output_scales(0, {-2.0f});
        dnnl::post_ops po;
        po.append_binary(dnnl::algorithm::binary_add, cls.norms.get_desc());
        attr.set_post_ops(po);
        const memory::desc src({n, D}, dt::bf16, tag::ab), dst({n, K}, dt::f32, tag::ab);
        const auto pd =
            dnnl::matmul::primitive_desc(dnnl::matmul::desc(src, cls.weights.get_desc(), dst), attr, ctx.engine);
        return std::make_pair(dnnl::matmul(pd), pd.scratchpad_desc().get_size());
      });
      prims[static_cast<size_t>(2 * c + (n == kChunkRows || n == rows ? 0 : 1))] = &prim;
      pad_bytes = std::max(pad_bytes, prim.second);
    }
  }
  parallel_for(chunks * C, [&](int64_t task) {
    float* tile = scratch_floats(ScratchSlot::PrototypeRunning, static_cast<size_t>(kChunkRows * kmax));
    const memory pad = thread_scratchpad(pad_bytes);
    dnnl::stream& stream = thread_stream();
    {
      const int64_t c = task % C, r0 = task / C * kChunkRows, n = std::min(kChunkRows, rows - r0);
      const auto& cls = pp.classes[static_cast<size_t>(c)];
      const int64_t K = pp.counts[static_cast<size_t>(c)];
      const Prim& prim = *prims[static_cast<size_t>(2 * c + (n == kChunkRows || n == rows ? 0 : 1))];
      memory src(memory::desc({n, D}, dt::bf16, tag::ab), ctx.engine, eb + r0 * D);
      memory dst(memory::desc({n, K}, dt::f32, tag::ab), ctx.engine, tile);
      prim.first.execute(stream, {{DNNL_ARG_SRC, src},
                                  {DNNL_ARG_WEIGHTS, cls.weights},
                                  {DNNL_ARG_DST, dst},
                                  {DNNL_ARG_ATTR_MULTIPLE_POST_OP(0) | DNNL_ARG_SRC_1, cls.norms},
                                  {DNNL_ARG_SCRATCHPAD, pad}});
      stream.wait();
      row_min(tile, n, K, K, out + r0 * C + c, C);
      for (int64_t r = 0; r < n; ++r) {
        float& o = out[(r0 + r) * C + c];
        o = std::max(0.0f, o + e_norm[r0 + r]);
      }
    }
  });
}

}  // namespace pixood::cpu
