// Per-class nearest-prototype squared distance on the CPU, fp32: d² = ‖e‖² + min_k (‖μ_k‖² − 2 e·μ_k), as
// torch.cdist's matmul path computes it. Prototypes are packed once in blocks of 32 ([D][32], k contiguous); a
// register-blocked microkernel computes a tile of dot products and folds it straight into a per-row running
// minimum, so no P × ΣK matrix is ever stored. Loops as a GEMM blocks them: a block's 128-dimension slice stays
// in L1 while every row tile (rows packed [D][MR]) streams past it, partial sums parked in L2 between slices.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "backend/cpu/prototypes.cpp"
#include <hwy/foreach_target.h>  // must precede highway.h
#include <hwy/highway.h>

#include <hwy/aligned_allocator.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "backend/cpu/cpu_kernels.h"
#include "backend/cpu/cpu_prototypes.h"
#include "backend/cpu/scratch.h"
#include "core/check.h"
#include "core/thread_pool.h"

HWY_BEFORE_NAMESPACE();
namespace pixood::cpu {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;
using DF = hn::ScalableTag<float>;

constexpr int kRegs = HWY_MAX_BYTES >= 64 ? 24 : 8;
constexpr int kRows = kRegs / 2;  // MR: rows of a register tile (two vectors of columns each)
constexpr int64_t kKc = 128;      // dimension slice: a block's kc × 32 slice (16 KB) stays in L1 for every row tile
constexpr int64_t kChunkRows = 256;  // rows per task

// One row tile × one 32-wide block × one dimension slice [s0, s0 + kc). `ep` is the tile's packed embeddings
// ([D][MR], this slice's rows), `b` the block's slice ([kc][32]). Dot products accumulate in `partial` across
// slices; the last slice folds them into running = min(running, norms − 2·dot).
void SliceKernel(const float* ep, int64_t kc, const float* b, bool first, bool last, const float* norms,
                 float* partial, float* running) {
  const DF df;
  constexpr int64_t W = CpuPrototypes::kBlock;
  constexpr int MR = kRows;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(df));
  for (int64_t v0 = 0; v0 < W; v0 += 2 * nl) {  // two vectors of columns at a time
    hn::Vec<DF> acc0[MR], acc1[MR];
    for (int r = 0; r < MR; ++r) {
      acc0[r] = first ? hn::Zero(df) : hn::Load(df, partial + r * W + v0);
      acc1[r] = first ? hn::Zero(df) : hn::Load(df, partial + r * W + v0 + nl);
    }
    for (int64_t i = 0; i < kc; ++i) {
      const auto b0 = hn::Load(df, b + i * W + v0);
      const auto b1 = hn::Load(df, b + i * W + v0 + nl);
      for (int r = 0; r < MR; ++r) {
        const auto a = hn::Set(df, ep[i * MR + r]);
        acc0[r] = hn::MulAdd(a, b0, acc0[r]);
        acc1[r] = hn::MulAdd(a, b1, acc1[r]);
      }
    }
    if (!last) {
      for (int r = 0; r < MR; ++r) {
        hn::Store(acc0[r], df, partial + r * W + v0);
        hn::Store(acc1[r], df, partial + r * W + v0 + nl);
      }
      continue;
    }
    const auto n0 = hn::Load(df, norms + v0), n1 = hn::Load(df, norms + v0 + nl);
    const auto minus2 = hn::Set(df, -2.0f);
    for (int r = 0; r < MR; ++r) {
      float* run = running + r * W + v0;
      hn::Store(hn::Min(hn::Load(df, run), hn::MulAdd(minus2, acc0[r], n0)), df, run);
      hn::Store(hn::Min(hn::Load(df, run + nl), hn::MulAdd(minus2, acc1[r], n1)), df, run + nl);
    }
  }
}

void MinSqDistanceImpl(const CpuPrototypes& pp, const float* e, int64_t rows, int64_t e_stride, float* out) {
  const DF df;
  constexpr int64_t W = CpuPrototypes::kBlock;
  constexpr int MR = kRows;
  const int64_t dim = pp.dim, classes = static_cast<int64_t>(pp.counts.size());
  // One task per (row chunk, class), handed out dynamically; a row's distances do not depend on its chunk.
  const int64_t chunks = (rows + kChunkRows - 1) / kChunkRows;
  parallel_for(chunks * classes, [&](int64_t task) HWY_ATTR {
    const int64_t c = task % classes, r0 = task / classes * kChunkRows, n = std::min(kChunkRows, rows - r0);
    const int64_t tiles = (n + MR - 1) / MR;
    const auto tile_floats = static_cast<size_t>(tiles * MR * W);
    float* running = scratch_floats(ScratchSlot::PrototypeRunning, std::max<size_t>(tile_floats, 1));
    float* partial = scratch_floats(ScratchSlot::PrototypePartial, std::max<size_t>(tile_floats, 1));
    float* e_norm = scratch_floats(ScratchSlot::PrototypeNorms, static_cast<size_t>(std::max<int64_t>(n, 1)));
    // The task's rows packed per tile as [D][MR] (padding rows zero): broadcasts read one contiguous stream.
    float* ep =
        scratch_floats(ScratchSlot::PrototypePackedRows, static_cast<size_t>(std::max<int64_t>(tiles * MR * dim, 1)));
    for (int64_t t = 0; t < tiles; ++t) {
      float* dst = ep + t * MR * dim;
      for (int r = 0; r < MR; ++r) {
        const int64_t row = t * MR + r;
        const float* er = row < n ? e + (r0 + row) * e_stride : nullptr;
        for (int64_t i = 0; i < dim; ++i) dst[i * MR + r] = er ? er[i] : 0.0f;
      }
    }
    for (int64_t r = 0; r < n; ++r) {
      const float* er = e + (r0 + r) * e_stride;
      float s = 0;
      for (int64_t i = 0; i < dim; ++i) s += er[i] * er[i];
      e_norm[r] = s;
    }
    {
      std::fill(running, running + tile_floats, std::numeric_limits<float>::infinity());
      const int64_t first = pp.first_block[static_cast<size_t>(c)], blocks = pp.blocks[static_cast<size_t>(c)];
      for (int64_t b = first; b < first + blocks; ++b) {
        const float* block = pp.packed.get() + b * W * dim;
        for (int64_t s0 = 0; s0 < dim; s0 += kKc) {
          const int64_t kc = std::min(kKc, dim - s0);
          for (int64_t t = 0; t < tiles; ++t) {
            SliceKernel(ep + t * MR * dim + s0 * MR, kc, block + s0 * W, s0 == 0, s0 + kc == dim,
                        pp.norms.get() + b * W, partial + t * MR * W, running + t * MR * W);
          }
        }
      }
      for (int64_t r = 0; r < n; ++r) {
        auto m = hn::Load(df, running + r * W);
        for (int64_t v = static_cast<int64_t>(hn::Lanes(df)); v < W; v += static_cast<int64_t>(hn::Lanes(df))) {
          m = hn::Min(m, hn::Load(df, running + r * W + v));
        }
        const float best = hn::GetLane(hn::MinOfLanes(df, m));
        out[(r0 + r) * classes + c] = std::max(0.0f, e_norm[r] + best);
      }
    }
  });
}

void RowMinImpl(const float* x, int64_t rows, int64_t cols, int64_t stride, float* out, int64_t out_stride) {
  const DF df;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(df));
  parallel_blocks(rows, block_size_for(rows, 64), [&](int64_t lo, int64_t hi) HWY_ATTR {
    for (int64_t r = lo; r < hi; ++r) {
      const float* row = x + r * stride;
      auto m = hn::Set(df, std::numeric_limits<float>::infinity());
      int64_t i = 0;
      for (; i + nl <= cols; i += nl) m = hn::Min(m, hn::LoadU(df, row + i));
      float best = hn::GetLane(hn::MinOfLanes(df, m));
      for (; i < cols; ++i) best = std::min(best, row[i]);
      out[r * out_stride] = best;
    }
  });
}

}  // namespace HWY_NAMESPACE
}  // namespace pixood::cpu
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pixood::cpu {
HWY_EXPORT(MinSqDistanceImpl);
HWY_EXPORT(RowMinImpl);

void row_min(const float* x, int64_t rows, int64_t cols, int64_t stride, float* out, int64_t out_stride) {
  HWY_DYNAMIC_DISPATCH(RowMinImpl)(x, rows, cols, stride, out, out_stride);
}

std::unique_ptr<PreparedPrototypes> prepare_prototypes(const std::vector<Tensor>& classes, Precision precision) {
  PIXOOD_CHECK(!classes.empty(), "no prototype classes");
  if (precision == Precision::BF16) return prepare_prototypes_bf16(classes);
  auto p = std::make_unique<CpuPrototypes>();
  constexpr int64_t W = CpuPrototypes::kBlock;
  p->dim = classes[0].dim(1);
  int64_t total_blocks = 0;
  for (const Tensor& t : classes) {
    PIXOOD_CHECK(t.rank() == 2 && t.dim(0) >= 1 && t.dim(1) == p->dim,
                 "prototypes must be [K, {}] with K >= 1, got {}", p->dim, shape_str(t.shape()));
    p->counts.push_back(t.dim(0));
    p->first_block.push_back(total_blocks);
    p->blocks.push_back((t.dim(0) + W - 1) / W);
    total_blocks += p->blocks.back();
  }
  p->packed = hwy::AllocateAligned<float>(static_cast<size_t>(total_blocks * W * p->dim));
  p->norms = hwy::AllocateAligned<float>(static_cast<size_t>(total_blocks * W));
  std::fill(p->packed.get(), p->packed.get() + total_blocks * W * p->dim, 0.0f);
  // Padding columns get an infinite norm, so they never win the minimum.
  std::fill(p->norms.get(), p->norms.get() + total_blocks * W, std::numeric_limits<float>::infinity());
  for (size_t c = 0; c < classes.size(); ++c) {
    const Tensor f = classes[c].to_f32();
    const float* mu = f.data_as<float>();
    for (int64_t k = 0; k < f.dim(0); ++k) {
      const int64_t blk = p->first_block[c] + k / W, col = k % W;
      float* dst = p->packed.get() + blk * W * p->dim;
      float norm = 0;
      for (int64_t i = 0; i < p->dim; ++i) {
        const float v = mu[k * p->dim + i];
        dst[i * W + col] = v;
        norm += v * v;
      }
      p->norms[static_cast<size_t>(blk * W + col)] = norm;
    }
  }
  p->bytes = static_cast<size_t>(total_blocks * W * (p->dim + 1)) * sizeof(float);
  return p;
}

void min_sq_distance(const PreparedPrototypes& prototypes, const MinSqDistanceArgs& a) {
  PIXOOD_CHECK(prototypes.precision == Precision::FP32, "cpu::min_sq_distance is the fp32 kernel (bf16: min_sq_distance_bf16)");
  min_sq_distance_packed(backend_cast<const CpuPrototypes>(prototypes, "cpu", "prototypes"), a.e, a.rows,
                         a.e_pitch(prototypes.dim), a.out);
}

void min_sq_distance_packed(const CpuPrototypes& prototypes, const float* e, int64_t rows, int64_t e_stride,
                            float* out) {
  HWY_DYNAMIC_DISPATCH(MinSqDistanceImpl)(prototypes, e, rows, e_stride, out);
}

}  // namespace pixood::cpu
#endif
