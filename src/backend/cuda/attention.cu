// Fused multi-head attention, flash-style: a block holds 32 queries of one head of one frame and walks the keys in
// tiles, keeping the running row maximum, the running sum and the unnormalised output in shared memory (online
// softmax in fp32); the N×N score matrix never reaches global memory. fp16/bf16 run both products on the tensor
// cores (WMMA 16×16×16, fp32 accumulation) with the probabilities rounded to the operand type, as flash attention
// does; fp32 runs them on the CUDA cores in fp32 (the parity reference, no TF32). RoPE (rotate-half, DINOv3) is
// applied to the q and k tiles in shared memory, the prefix tokens unrotated. The head dimension is padded to the
// template's HD (32, 64 or 128) with zeros.
#include <mma.h>

#include <cmath>
#include <type_traits>

#include "backend/cuda/kernel_util.cuh"

namespace pixood::cuda {

namespace {

constexpr int kBQ = 32;                 // queries per block: two warps of 16 rows
constexpr int kThreads = 2 * 32;

template <class T, int HD>
struct Tile {
  static constexpr bool kWide = sizeof(T) == 4;
  static constexpr int BK = (kWide && HD == 128) ? 32 : 64;  // keys per tile
  static constexpr int LDQ = HD + (kWide ? 4 : 8);           // q/k/v rows (elements; 16-byte multiples)
  static constexpr int LDS = BK + 4;                         // scores (fp32)
  static constexpr int LDP = BK + (kWide ? 4 : 8);           // probabilities (T)
  static constexpr int LDO = HD + 4;                         // output accumulator (fp32)
  static constexpr size_t align(size_t b) { return (b + 127) / 128 * 128; }
  static constexpr size_t q_off = 0;
  static constexpr size_t k_off = q_off + align(sizeof(T) * kBQ * LDQ);
  static constexpr size_t v_off = k_off + align(sizeof(T) * BK * LDQ);
  static constexpr size_t s_off = v_off + align(sizeof(T) * BK * LDQ);
  static constexpr size_t p_off = s_off + align(sizeof(float) * kBQ * LDS);
  static constexpr size_t o_off = p_off + align(sizeof(T) * kBQ * LDP);
  static constexpr size_t m_off = o_off + align(sizeof(float) * kBQ * LDO);
  static constexpr size_t l_off = m_off + align(sizeof(float) * kBQ);
  static constexpr size_t bytes = l_off + align(sizeof(float) * kBQ);
};

// rows [row0, row0 + count) of one of q/k/v (column offset `col`, row pitch `pitch` elements) → dst [count][LDQ],
// zeros beyond `valid` rows and beyond d columns. 16-byte loads when `vec` (d and the pitch multiples of 16 bytes).
template <class T, int HD, int LDQ>
__device__ void load_rows(const T* __restrict__ src, int64_t pitch, int64_t col, int64_t row0, int count,
                          int64_t valid, int d, bool vec, T* dst) {
  constexpr int V = 16 / sizeof(T);
  if (vec) {
    constexpr int chunks = HD / V;
    for (int idx = threadIdx.x; idx < count * chunks; idx += blockDim.x) {
      const int r = idx / chunks, c = (idx % chunks) * V;
      uint4 v = make_uint4(0, 0, 0, 0);
      const int64_t t = row0 + r;
      if (t < valid && c < d) v = *reinterpret_cast<const uint4*>(src + t * pitch + col + c);
      *reinterpret_cast<uint4*>(dst + r * LDQ + c) = v;
    }
  } else {
    for (int idx = threadIdx.x; idx < count * HD; idx += blockDim.x) {
      const int r = idx / HD, c = idx % HD;
      const int64_t t = row0 + r;
      dst[r * LDQ + c] = (t < valid && c < d) ? src[t * pitch + col + c] : from_f32<T>(0.0f);
    }
  }
}

// Rotate-half RoPE in place on tile rows whose token index is ≥ prefix (and < valid).
template <class T, int LDQ>
__device__ void rope_rows(T* tile, int64_t row0, int count, int64_t valid, int64_t prefix, int d,
                          const float* __restrict__ cs, const float* __restrict__ sn) {
  const int half = d / 2;
  for (int idx = threadIdx.x; idx < count * half; idx += blockDim.x) {
    const int r = idx / half, m = idx % half;
    const int64_t t = row0 + r;
    if (t < prefix || t >= valid) continue;
    const int64_t p = (t - prefix) * d;
    T* row = tile + r * LDQ;
    const float a = to_f32(row[m]), b = to_f32(row[m + half]);
    row[m] = from_f32<T>(a * cs[p + m] - b * sn[p + m]);
    row[m + half] = from_f32<T>(b * cs[p + m + half] + a * sn[p + m + half]);
  }
}

template <class T, int HD>
__global__ void __launch_bounds__(kThreads) attention_kernel(AttentionArgs a, bool vec) {
  using L = Tile<T, HD>;
  constexpr int BK = L::BK, LDQ = L::LDQ, LDS = L::LDS, LDP = L::LDP, LDO = L::LDO;
  PIXOOD_EXTERN_SHARED(128, unsigned char, smem);
  T* qs = reinterpret_cast<T*>(smem + L::q_off);
  T* ks = reinterpret_cast<T*>(smem + L::k_off);
  T* vs = reinterpret_cast<T*>(smem + L::v_off);
  float* ss = reinterpret_cast<float*>(smem + L::s_off);
  T* ps = reinterpret_cast<T*>(smem + L::p_off);
  float* os = reinterpret_cast<float*>(smem + L::o_off);
  float* row_m = reinterpret_cast<float*>(smem + L::m_off);
  float* row_l = reinterpret_cast<float*>(smem + L::l_off);

  const int64_t N = a.tokens;
  const int d = a.head_dim, h = blockIdx.y;
  const int64_t D = int64_t{a.heads} * d, pitch = 3 * D;
  const T* base = static_cast<const T*>(a.qkv) + int64_t{blockIdx.z} * N * pitch;
  T* out = static_cast<T*>(a.out) + int64_t{blockIdx.z} * N * D;
  const int64_t q0 = int64_t{blockIdx.x} * kBQ;
  const float scale = 1.0f / sqrtf(static_cast<float>(d));

  load_rows<T, HD, LDQ>(base, pitch, int64_t{h} * d, q0, kBQ, N, d, vec, qs);
  for (int i = threadIdx.x; i < kBQ * LDO; i += blockDim.x) os[i] = 0.0f;
  for (int i = threadIdx.x; i < kBQ; i += blockDim.x) {
    row_m[i] = -INFINITY;
    row_l[i] = 0.0f;
  }
  __syncthreads();
  if (a.rope_cos) {
    rope_rows<T, LDQ>(qs, q0, kBQ, N, a.prefix, d, a.rope_cos, a.rope_sin);
    __syncthreads();
  }

  const int warp = threadIdx.x / 32;
  // Softmax ownership: two threads per row, each half of the tile's columns (partners are lanes t and t ^ 1).
  const int srow = threadIdx.x / 2, shalf = threadIdx.x % 2;
  constexpr int kHalfCols = BK / 2;

  for (int64_t k0 = 0; k0 < N; k0 += BK) {
    __syncthreads();  // the previous tile's products are done with ks / vs
    load_rows<T, HD, LDQ>(base, pitch, D + int64_t{h} * d, k0, BK, N, d, vec, ks);
    load_rows<T, HD, LDQ>(base, pitch, 2 * D + int64_t{h} * d, k0, BK, N, d, vec, vs);
    __syncthreads();
    if (a.rope_cos) {
      rope_rows<T, LDQ>(ks, k0, BK, N, a.prefix, d, a.rope_cos, a.rope_sin);
      __syncthreads();
    }

    // S = Q · Kᵀ (unscaled), [32, BK] fp32.
    if constexpr (L::kWide) {
      for (int idx = threadIdx.x; idx < kBQ * BK; idx += blockDim.x) {
        const int r = idx / BK, c = idx % BK;
        const float* q = qs + r * LDQ;
        const float* k = ks + c * LDQ;
        float acc = 0.0f;
#pragma unroll 8
        for (int j = 0; j < HD; ++j) acc += q[j] * k[j];
        ss[r * LDS + c] = acc;
      }
    } else {
      using namespace nvcuda;
      wmma::fragment<wmma::matrix_a, 16, 16, 16, T, wmma::row_major> qf[HD / 16];
#pragma unroll
      for (int kk = 0; kk < HD / 16; ++kk) wmma::load_matrix_sync(qf[kk], qs + warp * 16 * LDQ + kk * 16, LDQ);
#pragma unroll
      for (int j = 0; j < BK / 16; ++j) {
        wmma::fragment<wmma::accumulator, 16, 16, 16, float> acc;
        wmma::fill_fragment(acc, 0.0f);
#pragma unroll
        for (int kk = 0; kk < HD / 16; ++kk) {
          wmma::fragment<wmma::matrix_b, 16, 16, 16, T, wmma::col_major> kf;
          wmma::load_matrix_sync(kf, ks + j * 16 * LDQ + kk * 16, LDQ);
          wmma::mma_sync(acc, qf[kk], kf, acc);
        }
        wmma::store_matrix_sync(ss + warp * 16 * LDS + j * 16, acc, LDS, wmma::mem_row_major);
      }
    }
    __syncthreads();

    // Online softmax of row srow over this tile's valid columns.
    {
      const int64_t valid = N - k0;  // ≥ 1
      const float* srow_p = ss + srow * LDS;
      float mx = -INFINITY;
      for (int c = shalf * kHalfCols; c < (shalf + 1) * kHalfCols; ++c)
        if (c < valid) mx = fmaxf(mx, srow_p[c] * scale);
      mx = fmaxf(mx, __shfl_xor_sync(0xffffffffu, mx, 1));
      const float m_old = row_m[srow];
      const float m_new = fmaxf(m_old, mx);
      float sum = 0.0f;
      T* prow = ps + srow * LDP;
      for (int c = shalf * kHalfCols; c < (shalf + 1) * kHalfCols; ++c) {
        const float p = c < valid ? expf(srow_p[c] * scale - m_new) : 0.0f;
        prow[c] = from_f32<T>(p);
        sum += p;
      }
      sum += __shfl_xor_sync(0xffffffffu, sum, 1);
      const float alpha = expf(m_old - m_new);  // 0 on the first tile (m_old = −inf)
      float* orow = os + srow * LDO;
      for (int j = shalf * (HD / 2); j < (shalf + 1) * (HD / 2); ++j) orow[j] *= alpha;
      if (shalf == 0) {
        row_l[srow] = row_l[srow] * alpha + sum;
        row_m[srow] = m_new;
      }
    }
    __syncthreads();

    // O += P · V.
    if constexpr (L::kWide) {
      for (int idx = threadIdx.x; idx < kBQ * HD; idx += blockDim.x) {
        const int r = idx / HD, j = idx % HD;
        const float* p = ps + r * LDP;
        float acc = os[r * LDO + j];
#pragma unroll 8
        for (int c = 0; c < BK; ++c) acc += p[c] * vs[c * LDQ + j];
        os[r * LDO + j] = acc;
      }
    } else {
      using namespace nvcuda;
#pragma unroll
      for (int n = 0; n < HD / 16; ++n) {
        wmma::fragment<wmma::accumulator, 16, 16, 16, float> acc;
        wmma::load_matrix_sync(acc, os + warp * 16 * LDO + n * 16, LDO, wmma::mem_row_major);
#pragma unroll
        for (int kk = 0; kk < BK / 16; ++kk) {
          wmma::fragment<wmma::matrix_a, 16, 16, 16, T, wmma::row_major> pf;
          wmma::fragment<wmma::matrix_b, 16, 16, 16, T, wmma::row_major> vf;
          wmma::load_matrix_sync(pf, ps + warp * 16 * LDP + kk * 16, LDP);
          wmma::load_matrix_sync(vf, vs + kk * 16 * LDQ + n * 16, LDQ);
          wmma::mma_sync(acc, pf, vf, acc);
        }
        wmma::store_matrix_sync(os + warp * 16 * LDO + n * 16, acc, LDO, wmma::mem_row_major);
      }
    }
  }
  __syncthreads();
  for (int idx = threadIdx.x; idx < kBQ * d; idx += blockDim.x) {
    const int r = idx / d, j = idx % d;
    const int64_t t = q0 + r;
    if (t < N) out[t * D + int64_t{h} * d + j] = from_f32<T>(os[r * LDO + j] / row_l[r]);
  }
}

template <class T, int HD>
void launch(cudaStream_t s, const AttentionArgs& a) {
  using L = Tile<T, HD>;
  const auto kernel = attention_kernel<T, HD>;
  static const cudaError_t configured =
      cudaFuncSetAttribute(kernel, cudaFuncAttributeMaxDynamicSharedMemorySize, static_cast<int>(L::bytes));
  if (configured != cudaSuccess) fail_cuda("attention: raising the shared-memory limit", configured);
  if (static_cast<int>(L::bytes) > max_dynamic_smem())
    fail_cuda("attention: the tile needs more shared memory than this GPU allows", cudaErrorInvalidConfiguration);
  constexpr int V = 16 / sizeof(T);
  const int64_t pitch = 3LL * a.heads * a.head_dim;
  const bool vec = a.head_dim % V == 0 && pitch % V == 0 && reinterpret_cast<uintptr_t>(a.qkv) % 16 == 0;
  const dim3 grid(static_cast<unsigned>((a.tokens + kBQ - 1) / kBQ), static_cast<unsigned>(a.heads),
                  static_cast<unsigned>(a.frames));
  launch_kernel<attention_kernel<T, HD>>(grid, kThreads, L::bytes, s, a, vec);
  check_launch("attention");
}

template <class T>
void launch_for_dim(cudaStream_t s, const AttentionArgs& a) {
  if (a.head_dim <= 32) return launch<T, 32>(s, a);
  if (a.head_dim <= 64) return launch<T, 64>(s, a);
  return launch<T, 128>(s, a);
}

}  // namespace

int max_attention_head_dim() { return 128; }

void attention(cudaStream_t s, const AttentionArgs& a) {
  if (a.tokens <= 0 || a.heads <= 0 || a.frames <= 0) return;
  dispatch(a.t, [&](auto v) { launch_for_dim<decltype(v)>(s, a); });
}

}  // namespace pixood::cuda
