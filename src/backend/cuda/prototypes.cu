// Prototype distances as a GEMM with the per-class minimum fused into its epilogue: a block holds BM feature
// rows (converted to the operand type once, resident in shared memory) and walks one class's prototype tiles of 64;
// each tile's dot products (tensor cores for fp16/bf16, fp32 CUDA cores for fp32) are folded at once into a running
// minimum of ‖μ‖² − 2 e·μ. No P × ΣK matrix exists anywhere. Two threads per row share a tile's 64 columns.
#include <mma.h>

#include <cmath>

#include "backend/cuda/kernel_util.cuh"

namespace pixood::cuda {

namespace {

constexpr int BN = kPrototypeTile;  // prototypes per tile
constexpr int KC = 64;              // dimensions per chunk of the prototype tile

template <class T>
struct ProtoLayout {
  static constexpr bool kWide = sizeof(T) == 4;
  static constexpr int pad = kWide ? 4 : 8;
  static constexpr int LDM = KC + pad;
  static constexpr int LDA = BN + 4;
  static size_t align(size_t b) { return (b + 127) / 128 * 128; }
  int bm = 0, lde = 0;
  size_t e_off = 0, m_off = 0, a_off = 0, n_off = 0, bytes = 0;
  ProtoLayout(int rows_per_block, int64_t dim_pad) : bm(rows_per_block), lde(static_cast<int>(dim_pad) + pad) {
    m_off = e_off + align(sizeof(T) * static_cast<size_t>(bm) * static_cast<size_t>(lde));
    a_off = m_off + align(sizeof(T) * BN * LDM);
    n_off = a_off + (kWide ? 0 : align(sizeof(float) * static_cast<size_t>(bm) * LDA));
    bytes = n_off + align(sizeof(float) * static_cast<size_t>(bm));
  }
};

template <class T>
__global__ void min_sq_distance_kernel(PrototypeArgs a, ProtoLayout<T> lay) {
  using L = ProtoLayout<T>;
  constexpr int LDM = L::LDM, LDA = L::LDA;
  PIXOOD_EXTERN_SHARED(128, unsigned char, smem);
  T* es = reinterpret_cast<T*>(smem + lay.e_off);
  T* ms = reinterpret_cast<T*>(smem + lay.m_off);
  const int bm = lay.bm, lde = lay.lde;
  const int64_t row0 = int64_t{blockIdx.x} * bm;
  const int c = blockIdx.y;
  const T* mu = static_cast<const T*>(a.mu);

  // The feature rows, rounded to T, zero beyond dim and beyond the last row.
  for (int64_t idx = threadIdx.x; idx < int64_t{bm} * a.dim_pad; idx += blockDim.x) {
    const int r = static_cast<int>(idx / a.dim_pad);
    const int64_t k = idx % a.dim_pad;
    const int64_t row = row0 + r;
    es[r * int64_t{lde} + k] = from_f32<T>(row < a.rows && k < a.dim ? a.e[row * a.e_stride + k] : 0.0f);
  }
  __syncthreads();
  const int r = threadIdx.x / 2, half = threadIdx.x % 2;  // this thread's row and column half in the epilogue
  float enorm = 0.0f;
  for (int64_t k = half; k < a.dim_pad; k += 2) {
    const float v = to_f32(es[r * int64_t{lde} + k]);
    enorm += v * v;
  }
  enorm += __shfl_xor_sync(0xffffffffu, enorm, 1);
  float best = INFINITY;

  for (int tile = a.class_tiles[c]; tile < a.class_tiles[c + 1]; ++tile) {
    const T* mt = mu + int64_t{tile} * BN * a.dim_pad;
    const float* nt = a.mu_norm + int64_t{tile} * BN;
    if constexpr (L::kWide) {
      float acc[BN / 2];
#pragma unroll
      for (int j = 0; j < BN / 2; ++j) acc[j] = 0.0f;
      for (int64_t k0 = 0; k0 < a.dim_pad; k0 += KC) {
        const int kc = static_cast<int>(a.dim_pad - k0 < KC ? a.dim_pad - k0 : KC);
        __syncthreads();
        for (int idx = threadIdx.x; idx < BN * kc; idx += blockDim.x) {
          const int j = idx / kc, kk = idx % kc;
          ms[j * LDM + kk] = mt[j * a.dim_pad + k0 + kk];
        }
        __syncthreads();
        const T* er = es + r * int64_t{lde} + k0;
        const T* mh = ms + half * (BN / 2) * LDM;
        for (int kk = 0; kk < kc; ++kk) {
          const float e = er[kk];
#pragma unroll
          for (int j = 0; j < BN / 2; ++j) acc[j] += e * mh[j * LDM + kk];
        }
      }
#pragma unroll
      for (int j = 0; j < BN / 2; ++j) best = fminf(best, nt[half * (BN / 2) + j] - 2.0f * acc[j]);
    } else {
      using namespace nvcuda;
      const int warp = threadIdx.x / 32;
      float* as = reinterpret_cast<float*>(smem + lay.a_off);
      wmma::fragment<wmma::accumulator, 16, 16, 16, float> acc[BN / 16];
#pragma unroll
      for (int j = 0; j < BN / 16; ++j) wmma::fill_fragment(acc[j], 0.0f);
      for (int64_t k0 = 0; k0 < a.dim_pad; k0 += KC) {
        const int kc = static_cast<int>(a.dim_pad - k0 < KC ? a.dim_pad - k0 : KC);  // a multiple of 16
        __syncthreads();
        // 16-byte loads: rows are dim_pad (a multiple of 16) elements, chunks start at multiples of 64.
        const int vecs = kc / 8;
        for (int idx = threadIdx.x; idx < BN * vecs; idx += blockDim.x) {
          const int j = idx / vecs, v = (idx % vecs) * 8;
          *reinterpret_cast<uint4*>(ms + j * LDM + v) = *reinterpret_cast<const uint4*>(mt + j * a.dim_pad + k0 + v);
        }
        __syncthreads();
        for (int kk = 0; kk < kc / 16; ++kk) {
          wmma::fragment<wmma::matrix_a, 16, 16, 16, T, wmma::row_major> ef;
          wmma::load_matrix_sync(ef, es + warp * 16 * int64_t{lde} + k0 + kk * 16, lde);
#pragma unroll
          for (int j = 0; j < BN / 16; ++j) {
            wmma::fragment<wmma::matrix_b, 16, 16, 16, T, wmma::col_major> mf;
            wmma::load_matrix_sync(mf, ms + j * 16 * LDM + kk * 16, LDM);
            wmma::mma_sync(acc[j], ef, mf, acc[j]);
          }
        }
      }
#pragma unroll
      for (int j = 0; j < BN / 16; ++j) wmma::store_matrix_sync(as + warp * 16 * LDA + j * 16, acc[j], LDA, wmma::mem_row_major);
      __syncwarp();  // a warp's rows are its own: rows 16·warp .. +15 are threads 32·warp .. +31
      const float* ar = as + r * LDA + half * (BN / 2);
      for (int j = 0; j < BN / 2; ++j) best = fminf(best, nt[half * (BN / 2) + j] - 2.0f * ar[j]);
      __syncwarp();
    }
  }
  best = fminf(best, __shfl_xor_sync(0xffffffffu, best, 1));
  const int64_t row = row0 + r;
  if (half == 0 && row < a.rows) a.out[row * a.classes + c] = fmaxf(0.0f, enorm + best);
}

template <class T>
void launch(cudaStream_t s, const PrototypeArgs& a) {
  const auto kernel = min_sq_distance_kernel<T>;
  static const cudaError_t configured =
      cudaFuncSetAttribute(kernel, cudaFuncAttributeMaxDynamicSharedMemorySize, max_dynamic_smem());
  if (configured != cudaSuccess) fail_cuda("prototypes: raising the shared-memory limit", configured);
  // The most feature rows per block whose tile fits the GPU's shared memory.
  for (int bm : {64, 32, 16}) {
    const ProtoLayout<T> lay(bm, a.dim_pad);
    if (static_cast<int>(lay.bytes) > max_dynamic_smem()) continue;
    const dim3 grid(static_cast<unsigned>((a.rows + bm - 1) / bm), static_cast<unsigned>(a.classes));
    launch_kernel<min_sq_distance_kernel<T>>(grid, 2 * bm, lay.bytes, s, a, lay);
    check_launch("min_sq_distance");
    return;
  }
  fail_cuda("prototypes: the feature width does not fit this GPU's shared memory", cudaErrorInvalidConfiguration);
}

}  // namespace

void min_sq_distance(cudaStream_t s, const PrototypeArgs& a) {
  if (a.rows <= 0 || a.classes <= 0) return;
  dispatch(a.t, [&](auto v) { launch<decltype(v)>(s, a); });
}

}  // namespace pixood::cuda
