// Multi-head attention in bf16 (AMX / AVX-512 BF16 through oneDNN matmul, fp32 accumulation), fp32 softmax.
// Per head: Q (scaled, RoPE-rotated), K and V are converted to bf16 once, K and V reordered into the GEMM
// kernel's packed layout; each (head, query tile) task then computes S = Q·Kᵀ into an L2-resident tile, the
// softmax in fp32, P in bf16 and O = P·V straight into the output rows. Tasks run in parallel in the pool
// (core/thread_pool.h); each GEMM runs single-threaded inside its task.
#include <dnnl.hpp>

#include <algorithm>
#include <cmath>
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
constexpr int64_t kTile = 64;  // query rows per task
constexpr int64_t kKeyPad = 32;

// The matmul primitives of one (tokens, head dim) shape, built once and reused by every later frame.
struct Plan {
  int64_t n = 0, n_pad = 0, d = 0, dim = 0;
  size_t scratchpad_bytes = 0;       // the largest user scratchpad of the four GEMMs and the two reorders
  memory::desc k_packed, v_packed;   // weights layouts chosen by the full-tile primitives
  dnnl::matmul qk_full, pv_full;     // kTile rows
  dnnl::matmul qk_last, pv_last;     // the last, shorter tile (if any)
  dnnl::reorder k_reorder, v_reorder;
};

Plan make_plan(int64_t n, int64_t d, int64_t dim) {
  auto& ctx = OneDnnContext::get();
  Plan p;
  // Tasks run the same primitive concurrently: each brings its own scratchpad.
  const dnnl::primitive_attr attr = user_scratchpad_attr();
  p.n = n;
  p.d = d;
  p.dim = dim;
  p.n_pad = (n + kKeyPad - 1) / kKeyPad * kKeyPad;
  auto qk = [&](int64_t rows, const memory::desc& w) {
    return dnnl::matmul::primitive_desc(
        dnnl::matmul::desc(memory::desc({rows, d}, dt::bf16, tag::ab), w, memory::desc({rows, p.n_pad}, dt::f32, tag::ab)),
        attr, ctx.engine);
  };
  auto pv = [&](int64_t rows, const memory::desc& w) {
    // O rows land in the [N, H·d] output: row stride dim.
    return dnnl::matmul::primitive_desc(
        dnnl::matmul::desc(memory::desc({rows, p.n_pad}, dt::bf16, tag::ab), w,
                           memory::desc({rows, d}, dt::f32, memory::dims{dim, 1})),
        attr, ctx.engine);
  };
  const auto qk_pd = qk(kTile, memory::desc({d, p.n_pad}, dt::bf16, tag::any));
  const auto pv_pd = pv(kTile, memory::desc({p.n_pad, d}, dt::bf16, tag::any));
  p.k_packed = qk_pd.weights_desc();
  p.v_packed = pv_pd.weights_desc();
  p.qk_full = dnnl::matmul(qk_pd);
  p.pv_full = dnnl::matmul(pv_pd);
  p.scratchpad_bytes = std::max(qk_pd.scratchpad_desc().get_size(), pv_pd.scratchpad_desc().get_size());
  const int64_t last = n % kTile;
  if (last) {
    const auto qk_last = qk(last, p.k_packed), pv_last = pv(last, p.v_packed);
    p.qk_last = dnnl::matmul(qk_last);
    p.pv_last = dnnl::matmul(pv_last);
    p.scratchpad_bytes = std::max({p.scratchpad_bytes, qk_last.scratchpad_desc().get_size(),
                                   pv_last.scratchpad_desc().get_size()});
  }
  // K [n_pad, d] row-major is the [d, n_pad] weights matrix in "ba" order; V [n_pad, d] is "ab".
  const memory::desc k_plain({d, p.n_pad}, dt::bf16, tag::ba), v_plain({p.n_pad, d}, dt::bf16, tag::ab);
  const dnnl::reorder::primitive_desc k_pd(ctx.engine, k_plain, ctx.engine, p.k_packed, attr);
  const dnnl::reorder::primitive_desc v_pd(ctx.engine, v_plain, ctx.engine, p.v_packed, attr);
  p.k_reorder = dnnl::reorder(k_pd);
  p.v_reorder = dnnl::reorder(v_pd);
  p.scratchpad_bytes = std::max({p.scratchpad_bytes, k_pd.scratchpad_desc().get_size(), v_pd.scratchpad_desc().get_size()});
  return p;
}

// The plans' key in the context's cache.
const char kPlanTag = 0;

}  // namespace

void attention_bf16(CpuContext& cctx, const float* qkv, const AttentionShape& shape, float* out) {
  if (bf16_path() != Bf16Path::Native) return attention_bf16_on_fp32_kernels(qkv, shape, out);
  const int64_t n = shape.tokens, d = shape.head_dim, heads = shape.heads, dim = heads * d, stride = 3 * dim;
  const int64_t half = d / 2;
  Plan& p = cctx.cached<Plan>(&kPlanTag, n, (d << 32) | dim, [&] { return make_plan(n, d, dim); });
  auto& ctx = OneDnnContext::get();
  const int64_t n_pad = p.n_pad;
  const size_t packed_k = p.k_packed.get_size() / sizeof(uint16_t), packed_v = p.v_packed.get_size() / sizeof(uint16_t);
  // Scratch: Q, K, V in bf16 (plain), then K and V packed, per head.
  const size_t per_head = static_cast<size_t>(n * d + 2 * n_pad * d) + packed_k + packed_v;
  auto* base = reinterpret_cast<uint16_t*>(scratch_floats(ScratchSlot::AttentionPacked, (heads * per_head + 1) / 2));
  auto q_of = [&](int64_t h) { return base + h * per_head; };
  auto k_of = [&](int64_t h) { return q_of(h) + n * d; };
  auto v_of = [&](int64_t h) { return k_of(h) + n_pad * d; };
  auto kp_of = [&](int64_t h) { return v_of(h) + n_pad * d; };
  auto vp_of = [&](int64_t h) { return kp_of(h) + packed_k; };
  const float scale = 1.0f / std::sqrt(static_cast<float>(d));
  parallel_blocks(n_pad, block_size_for(n_pad, 16), [&](int64_t t0, int64_t t1) {
    float* row_q = scratch_floats(ScratchSlot::AttentionRow, static_cast<size_t>(2 * d));
    for (int64_t t = t0; t < t1; ++t) {
      for (int64_t h = 0; h < heads; ++h) {
        uint16_t* kh = k_of(h) + t * d;
        uint16_t* vh = v_of(h) + t * d;
        if (t >= n) {
          std::fill(kh, kh + d, uint16_t{0});
          std::fill(vh, vh + d, uint16_t{0});
          continue;
        }
        const float* src_q = qkv + t * stride + h * d;
        const float* src_k = src_q + dim;
        float* qr = row_q;
        float* kr = row_q + d;
        if (shape.rope_cos && t >= shape.prefix) {
          const float* cs = shape.rope_cos + (t - shape.prefix) * d;
          const float* sn = shape.rope_sin + (t - shape.prefix) * d;
          for (int64_t m = 0; m < half; ++m) {
            qr[m] = (src_q[m] * cs[m] - src_q[m + half] * sn[m]) * scale;
            qr[m + half] = (src_q[m + half] * cs[m + half] + src_q[m] * sn[m + half]) * scale;
            kr[m] = src_k[m] * cs[m] - src_k[m + half] * sn[m];
            kr[m + half] = src_k[m + half] * cs[m + half] + src_k[m] * sn[m + half];
          }
        } else {
          for (int64_t c = 0; c < d; ++c) {
            qr[c] = src_q[c] * scale;
            kr[c] = src_k[c];
          }
        }
        to_bf16(qr, q_of(h) + t * d, d);
        to_bf16(kr, kh, d);
        to_bf16(src_q + 2 * dim, vh, d);
      }
    }
  });
  // K and V of each head into the GEMMs' packed layouts: one task per (head, K or V), each reorder single-threaded.
  parallel_for(2 * heads, [&](int64_t task) {
    const int64_t h = task / 2;
    dnnl::stream& stream = thread_stream();
    const memory pad = thread_scratchpad(p.scratchpad_bytes);
    if (task % 2 == 0) {
      memory kplain(memory::desc({d, n_pad}, dt::bf16, tag::ba), ctx.engine, k_of(h));
      memory kpack(p.k_packed, ctx.engine, kp_of(h));
      p.k_reorder.execute(stream, {{DNNL_ARG_FROM, kplain}, {DNNL_ARG_TO, kpack}, {DNNL_ARG_SCRATCHPAD, pad}});
    } else {
      memory vplain(memory::desc({n_pad, d}, dt::bf16, tag::ab), ctx.engine, v_of(h));
      memory vpack(p.v_packed, ctx.engine, vp_of(h));
      p.v_reorder.execute(stream, {{DNNL_ARG_FROM, vplain}, {DNNL_ARG_TO, vpack}, {DNNL_ARG_SCRATCHPAD, pad}});
    }
    stream.wait();
  });
  const int64_t tiles = (n + kTile - 1) / kTile;
  parallel_for(heads * tiles, [&](int64_t task) {
    dnnl::stream& stream = thread_stream();
    float* s = scratch_floats(ScratchSlot::AttentionScores, static_cast<size_t>(kTile * n_pad + kTile * n_pad / 2));
    auto* pb = reinterpret_cast<uint16_t*>(s + kTile * n_pad);
    const memory pad = thread_scratchpad(p.scratchpad_bytes);
    {
      const int64_t h = task / tiles, row0 = (task % tiles) * kTile, rows = std::min(kTile, n - row0);
      const bool full = rows == kTile;
      memory qm(memory::desc({rows, d}, dt::bf16, tag::ab), ctx.engine, q_of(h) + row0 * d);
      memory kpack(p.k_packed, ctx.engine, kp_of(h));
      memory sm(memory::desc({rows, n_pad}, dt::f32, tag::ab), ctx.engine, s);
      (full ? p.qk_full : p.qk_last)
          .execute(stream, {{DNNL_ARG_SRC, qm}, {DNNL_ARG_WEIGHTS, kpack}, {DNNL_ARG_DST, sm}, {DNNL_ARG_SCRATCHPAD, pad}});
      stream.wait();
      softmax_rows_bf16(s, rows, n, n_pad, pb);
      memory pm(memory::desc({rows, n_pad}, dt::bf16, tag::ab), ctx.engine, pb);
      memory vpack(p.v_packed, ctx.engine, vp_of(h));
      memory om(memory::desc({rows, d}, dt::f32, memory::dims{dim, 1}), ctx.engine, out + row0 * dim + h * d);
      (full ? p.pv_full : p.pv_last)
          .execute(stream, {{DNNL_ARG_SRC, pm}, {DNNL_ARG_WEIGHTS, vpack}, {DNNL_ARG_DST, om}, {DNNL_ARG_SCRATCHPAD, pad}});
      stream.wait();
    }
  });
}

}  // namespace pixood::cpu
