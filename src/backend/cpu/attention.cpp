// Multi-head attention on the CPU, fp32. Per head: Q (scaled, RoPE-rotated), Kᵀ (rotated, zero-padded) and V are
// packed once; then each (head, query tile) task computes its score rows S = Q·Kᵀ with a register-blocked
// microkernel, a softmax in place and O = P·V, so a tile's scores stay in L2 and the N×N matrix never exists.
// With bf16 operands (bf16 attention where oneDNN has no bf16 matmul) q, k, v and the normalised probabilities
// are rounded to bf16 as the native bf16 kernel (attention_bf16.cpp) rounds them; products are exact in f32.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "backend/cpu/attention.cpp"
#include <hwy/foreach_target.h>  // must precede highway.h
#include <hwy/highway.h>
#include <hwy/contrib/math/math-inl.h>

#include <hwy/aligned_allocator.h>

#include "backend/cpu/bf16-inl.h"
#include "backend/cpu/fast_exp-inl.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "backend/cpu/cpu_kernels.h"
#include "backend/cpu/scratch.h"
#include "core/check.h"
#include "core/thread_pool.h"
#include "core/half.h"

HWY_BEFORE_NAMESPACE();
namespace pixood::cpu {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;
using DF = hn::ScalableTag<float>;

// Accumulators per microkernel step: fill the register file (32 vector registers from AVX-512 on, 16 below,
// leaving room for the loads and the broadcast).
constexpr int kRegs = HWY_MAX_BYTES >= 64 ? 24 : 12;
// Value columns per P·V step: the whole head (VD vectors) from AVX-512 on; two vectors below, so that six rows
// share each load of V (with 16 registers a whole 64-wide head leaves one row per step, and the V rows of the head,
// 250 KB at 991 tokens, stream from L2 once per query row).
template <int VD>
constexpr int kValueChunk = HWY_MAX_BYTES >= 64 ? VD : std::min(VD, 2);
constexpr int kQkRows = kRegs / 2;  // S tile: kQkRows × 2 vectors
constexpr int kTileRows = 48;       // query rows per task
constexpr int64_t kKeyBlock = 32;   // keys per packed K block (a multiple of 2 vectors on every target)

struct Packed {
  int64_t n = 0, n_pad = 0;  // tokens, key count padded to 2 vectors
  int d = 0;
  const float* q;   // [H, N, d]
  const float* kt;  // [H, n_pad / kKeyBlock, d, kKeyBlock]
  const float* v;   // [H, n_pad, d]
};

// S[r, j] = Σ_c Q[r, c]·K[j, c] for MR rows and all padded keys. K is packed in blocks of kKeyBlock keys,
// [block][c][kKeyBlock], so the microkernel streams contiguous memory.
template <int MR>
void ScoreRows(const float* q, const float* kt, int64_t n_pad, int d, float* s) {
  const DF df;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(df));
  for (int64_t j = 0; j < n_pad; j += kKeyBlock) {
    const float* blk = kt + j * d;
    for (int64_t v0 = 0; v0 < kKeyBlock; v0 += 2 * nl) {
      hn::Vec<DF> acc0[MR], acc1[MR];
      for (int r = 0; r < MR; ++r) acc0[r] = acc1[r] = hn::Zero(df);
      for (int c = 0; c < d; ++c) {
        const auto b0 = hn::Load(df, blk + c * kKeyBlock + v0);
        const auto b1 = hn::Load(df, blk + c * kKeyBlock + v0 + nl);
        for (int r = 0; r < MR; ++r) {
          const auto a = hn::Set(df, q[r * d + c]);
          acc0[r] = hn::MulAdd(a, b0, acc0[r]);
          acc1[r] = hn::MulAdd(a, b1, acc1[r]);
        }
      }
      for (int r = 0; r < MR; ++r) {
        hn::Store(acc0[r], df, s + r * n_pad + j + v0);
        hn::Store(acc1[r], df, s + r * n_pad + j + v0 + nl);
      }
    }
  }
}

// O[r, :] = (Σ_j P[r, j]·V[j, :]) / sum[r] for MR rows and VC vectors of columns (V rows v_stride apart).
template <int MR, int VC>
void WeightedValues(const float* p, int64_t n_pad, int64_t n, const float* v, int64_t v_stride, const float* inv_sum,
                    float* o, int64_t o_stride) {
  const DF df;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(df));
  hn::Vec<DF> acc[MR][VC];
  for (int r = 0; r < MR; ++r)
    for (int k = 0; k < VC; ++k) acc[r][k] = hn::Zero(df);
  for (int64_t j = 0; j < n; ++j) {
    hn::Vec<DF> vj[VC];
    for (int k = 0; k < VC; ++k) vj[k] = hn::Load(df, v + j * v_stride + k * nl);
    for (int r = 0; r < MR; ++r) {
      const auto a = hn::Set(df, p[r * n_pad + j]);
      for (int k = 0; k < VC; ++k) acc[r][k] = hn::MulAdd(a, vj[k], acc[r][k]);
    }
  }
  for (int r = 0; r < MR; ++r) {
    const auto scale = hn::Set(df, inv_sum[r]);
    for (int k = 0; k < VC; ++k) hn::StoreU(hn::Mul(acc[r][k], scale), df, o + r * o_stride + k * nl);
  }
}

// Row softmax numerators in place over the first n of n_pad columns (padding set to 0); returns 1 / Σ.
float SoftmaxRow(float* s, int64_t n, int64_t n_pad) {
  const DF df;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(df));
  auto vmax = hn::Set(df, -HUGE_VALF);
  int64_t j = 0;
  for (; j + nl <= n; j += nl) vmax = hn::Max(vmax, hn::Load(df, s + j));
  float mx = hn::GetLane(hn::MaxOfLanes(df, vmax));
  for (; j < n; ++j) mx = std::max(mx, s[j]);
  const auto vmx = hn::Set(df, mx);
  auto vsum = hn::Zero(df);
  j = 0;
  for (; j + nl <= n; j += nl) {
    const auto e = ExpNonPositive(df, hn::Sub(hn::Load(df, s + j), vmx));
    hn::Store(e, df, s + j);
    vsum = hn::Add(vsum, e);
  }
  float sum = hn::GetLane(hn::SumOfLanes(df, vsum));
  for (; j < n; ++j) {
    s[j] = std::exp(s[j] - mx);
    sum += s[j];
  }
  for (; j < n_pad; ++j) s[j] = 0.0f;
  return 1.0f / sum;
}

template <int VD>
void ValuesForTile(const float* s, int64_t n_pad, int64_t n, const float* v, const float* inv_sum, int rows,
                   float* o, int64_t o_stride) {
  constexpr int VC = kValueChunk<VD>;
  constexpr int MR = std::max(1, kRegs / VC);
  const int64_t nl = static_cast<int64_t>(hn::Lanes(DF())), d = VD * nl;
  for (int c0 = 0; c0 < VD; c0 += VC) {
    const float* vc = v + c0 * nl;
    float* oc = o + c0 * nl;
    int r = 0;
    for (; r + MR <= rows; r += MR) {
      WeightedValues<MR, VC>(s + r * n_pad, n_pad, n, vc, d, inv_sum + r, oc + r * o_stride, o_stride);
    }
    for (; r < rows; ++r) WeightedValues<1, VC>(s + r * n_pad, n_pad, n, vc, d, inv_sum + r, oc + r * o_stride, o_stride);
  }
}

// The probabilities of a softmax row (numerators times inv_sum) rounded to bf16, in place over n_pad columns.
void RoundProbabilities(float* s, int64_t n_pad, float inv_sum) {
  const DF df;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(df));
  const auto inv = hn::Set(df, inv_sum);
  for (int64_t j = 0; j < n_pad; j += nl) hn::Store(RoundToBf16(df, hn::Mul(hn::Load(df, s + j), inv)), df, s + j);
}

void AttentionTile(const Packed& pk, int h, int64_t row0, int rows, bool bf16, float* s, float* inv_sum, float* out,
                   int64_t out_stride) {
  const DF df;
  const int nl = static_cast<int>(hn::Lanes(df));
  const float* q = pk.q + (h * pk.n + row0) * pk.d;
  const float* kt = pk.kt + static_cast<int64_t>(h) * pk.d * pk.n_pad;
  int r = 0;
  for (; r + kQkRows <= rows; r += kQkRows) ScoreRows<kQkRows>(q + r * pk.d, kt, pk.n_pad, pk.d, s + r * pk.n_pad);
  for (; r + 4 <= rows; r += 4) ScoreRows<4>(q + r * pk.d, kt, pk.n_pad, pk.d, s + r * pk.n_pad);
  for (; r < rows; ++r) ScoreRows<1>(q + r * pk.d, kt, pk.n_pad, pk.d, s + r * pk.n_pad);
  for (int i = 0; i < rows; ++i) {
    inv_sum[i] = SoftmaxRow(s + i * pk.n_pad, pk.n, pk.n_pad);
    if (bf16) {
      RoundProbabilities(s + i * pk.n_pad, pk.n_pad, inv_sum[i]);
      inv_sum[i] = 1.0f;
    }
  }
  const float* v = pk.v + static_cast<int64_t>(h) * pk.n_pad * pk.d;
  float* o = out + row0 * out_stride + static_cast<int64_t>(h) * pk.d;
  switch (pk.d % nl == 0 ? pk.d / nl : 0) {
    case 1: ValuesForTile<1>(s, pk.n_pad, pk.n, v, inv_sum, rows, o, out_stride); break;
    case 2: ValuesForTile<2>(s, pk.n_pad, pk.n, v, inv_sum, rows, o, out_stride); break;
    case 4: ValuesForTile<4>(s, pk.n_pad, pk.n, v, inv_sum, rows, o, out_stride); break;
    case 8: ValuesForTile<8>(s, pk.n_pad, pk.n, v, inv_sum, rows, o, out_stride); break;
    default:  // head dims that are not 1, 2, 4 or 8 vectors: plain loops
      for (int i = 0; i < rows; ++i) {
        for (int c = 0; c < pk.d; ++c) {
          float acc = 0;
          for (int64_t j = 0; j < pk.n; ++j) acc += s[i * pk.n_pad + j] * v[j * pk.d + c];
          o[i * out_stride + c] = acc * inv_sum[i];
        }
      }
  }
}

void AttentionImpl(const float* qkv, const AttentionShape& shape, bool bf16, float* out) {
  const int64_t n = shape.tokens;
  const int heads = shape.heads, d = shape.head_dim, half = d / 2;
  const int64_t dim = static_cast<int64_t>(heads) * d, stride = 3 * dim;
  const int64_t n_pad = (n + kKeyBlock - 1) / kKeyBlock * kKeyBlock;
  const size_t need = static_cast<size_t>(heads) * (static_cast<size_t>(n * d) + 2 * static_cast<size_t>(n_pad * d));
  float* buffer = scratch_floats(ScratchSlot::AttentionPacked, need);
  Packed pk{n, n_pad, d, buffer, buffer + heads * n * d, buffer + heads * n * d + heads * d * n_pad};
  float* q = buffer;
  float* kt = q + heads * n * d;
  float* v = kt + heads * d * n_pad;
  const float scale = 1.0f / std::sqrt(static_cast<float>(d));
  // bf16 operands: rounded after scaling and rotation, as the native path converts them.
  const auto op = [bf16](float x) { return bf16 ? bf16_to_f32(f32_to_bf16(x)) : x; };
  const int64_t tiles = (n + kTileRows - 1) / kTileRows;
  parallel_blocks(n_pad, block_size_for(n_pad, 16), [&](int64_t t0, int64_t t1) HWY_ATTR {
    for (int64_t t = t0; t < t1; ++t) {
      for (int h = 0; h < heads; ++h) {
        float* vh = v + (h * n_pad + t) * d;
        float* kh = kt + static_cast<int64_t>(h) * d * n_pad;
        // Key t's column inside its packed block.
        float* kcol = kh + (t / kKeyBlock) * kKeyBlock * d + t % kKeyBlock;
        if (t >= n) {
          std::fill(vh, vh + d, 0.0f);
          for (int c = 0; c < d; ++c) kcol[c * kKeyBlock] = 0.0f;
          continue;
        }
        const float* src_q = qkv + t * stride + h * d;
        const float* src_k = src_q + dim;
        for (int c = 0; c < d; ++c) vh[c] = op(src_q[dim * 2 + c]);
        float* qh = q + (h * n + t) * d;
        if (shape.rope_cos && t >= shape.prefix) {
          const float* cs = shape.rope_cos + (t - shape.prefix) * d;
          const float* sn = shape.rope_sin + (t - shape.prefix) * d;
          for (int m = 0; m < half; ++m) {
            qh[m] = op((src_q[m] * cs[m] - src_q[m + half] * sn[m]) * scale);
            qh[m + half] = op((src_q[m + half] * cs[m + half] + src_q[m] * sn[m + half]) * scale);
            kcol[m * kKeyBlock] = op(src_k[m] * cs[m] - src_k[m + half] * sn[m]);
            kcol[(m + half) * kKeyBlock] = op(src_k[m + half] * cs[m + half] + src_k[m] * sn[m + half]);
          }
        } else {
          for (int c = 0; c < d; ++c) {
            qh[c] = op(src_q[c] * scale);
            kcol[c * kKeyBlock] = op(src_k[c]);
          }
        }
      }
    }
  });
  parallel_for(heads * tiles, [&](int64_t task) HWY_ATTR {
    float* scores = scratch_floats(ScratchSlot::AttentionScores, static_cast<size_t>(kTileRows * n_pad + kTileRows));
    const int h = static_cast<int>(task / tiles);
    const int64_t row0 = (task % tiles) * kTileRows;
    const int rows = static_cast<int>(std::min<int64_t>(kTileRows, n - row0));
    AttentionTile(pk, h, row0, rows, bf16, scores, scores + kTileRows * n_pad, out, dim);
  });
}

void ExpNonPositiveImpl(const float* x, float* out, int64_t n) {
  const DF df;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(df));
  int64_t i = 0;
  for (; i + nl <= n; i += nl) hn::StoreU(ExpNonPositive(df, hn::LoadU(df, x + i)), df, out + i);
  if (i < n) {
    const auto m = hn::FirstN(df, static_cast<size_t>(n - i));
    hn::BlendedStore(ExpNonPositive(df, hn::MaskedLoad(m, df, x + i)), m, df, out + i);
  }
}

// Rows of scores → probabilities (normalised, padding 0) rounded to bf16 into `out` ([rows, n_pad]), for the
// bf16 path: normalising and rounding in one pass saves a pass over the score tile.
void SoftmaxRowsBf16Impl(float* s, int64_t rows, int64_t n, int64_t n_pad, uint16_t* out) {
  const DF df;
  const int64_t nl = static_cast<int64_t>(hn::Lanes(df));
  for (int64_t r = 0; r < rows; ++r) {
    float* row = s + r * n_pad;
    uint16_t* dst = out + r * n_pad;
    const float inv_sum = SoftmaxRow(row, n, n_pad);
    const auto inv = hn::Set(df, inv_sum);
    int64_t j = 0;
    for (; j + nl <= n_pad; j += nl) StoreBf16(df, hn::Mul(hn::Load(df, row + j), inv), dst + j);
    for (; j < n_pad; ++j) dst[j] = f32_to_bf16(row[j] * inv_sum);
  }
}

}  // namespace HWY_NAMESPACE
}  // namespace pixood::cpu
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pixood::cpu {
HWY_EXPORT(AttentionImpl);
HWY_EXPORT(SoftmaxRowsBf16Impl);
HWY_EXPORT(ExpNonPositiveImpl);

void exp_nonpositive(const float* x, float* out, int64_t n) { HWY_DYNAMIC_DISPATCH(ExpNonPositiveImpl)(x, out, n); }

void attention(const float* qkv, const AttentionShape& shape, float* out) {
  PIXOOD_CHECK(shape.precision == Precision::FP32, "cpu::attention is the fp32 kernel (bf16: attention_bf16)");
  HWY_DYNAMIC_DISPATCH(AttentionImpl)(qkv, shape, false, out);
}

void attention_bf16_on_fp32_kernels(const float* qkv, const AttentionShape& shape, float* out) {
  HWY_DYNAMIC_DISPATCH(AttentionImpl)(qkv, shape, true, out);
}

void softmax_rows_bf16(float* scores, int64_t rows, int64_t n, int64_t n_pad, uint16_t* out) {
  HWY_DYNAMIC_DISPATCH(SoftmaxRowsBf16Impl)(scores, rows, n, n_pad, out);
}

}  // namespace pixood::cpu
#endif
