// cuda-emu's <mma.h>: the WMMA API (nvcuda::wmma) the tensor-core kernels use, on the host. Only the 16×16×16
// shape with __half / __nv_bfloat16 operands and float accumulators (what attention.cu and prototypes.cu use).
//
// A fragment is spread over the 32 lanes of a warp (8 of a tile's 256 elements each, in an order of the
// emulation's own, as the device's is unspecified). load_matrix_sync, store_matrix_sync and mma_sync are
// warp-collective: every lane of the warp must call them with the same arguments, or the launch fails; loads and
// stores check the device's rules (a 256-bit aligned pointer, a leading dimension of a multiple of 16 bytes) and
// that the tile lies inside the shared memory or the device allocation it points into. mma_sync multiplies the
// 16-bit operands exactly in fp32 and accumulates in fp32, k in ascending order (the tensor cores' internal order
// and rounding of the accumulation may differ from this by a few fp32 ulps).
#pragma once
#include <cuda_bf16.h>
#include <cuda_fp16.h>

#include <cstdint>
#include <source_location>
#include <type_traits>

#include "pixood_cuda_emu.h"

namespace nvcuda::wmma {

struct row_major {};
struct col_major {};
struct matrix_a {};
struct matrix_b {};
struct accumulator {};
enum layout_t { mem_row_major, mem_col_major };

template <class Use, int M, int N, int K, class T, class Layout = void>
class fragment {
  static_assert(M == 16 && N == 16 && K == 16, "cuda-emu emulates the m16n16k16 WMMA shape only");
  static_assert(std::is_same_v<Use, accumulator> ? std::is_same_v<T, float>
                                                 : (std::is_same_v<T, __half> || std::is_same_v<T, __nv_bfloat16>),
                "cuda-emu WMMA: __half / __nv_bfloat16 operands, float accumulators");

 public:
  static constexpr int num_elements = 8;
  T x[num_elements];
};

namespace detail {

// Element e of lane l is tile element l·8 + e in row-major order (row = that / 16, column = that % 16).
inline constexpr int kLaneElements = 8;

template <class T>
float as_float(T v) {
  if constexpr (std::is_same_v<T, float>) {
    return v;
  } else if constexpr (std::is_same_v<T, __half>) {
    return __half2float(v);
  } else {
    return __bfloat162float(v);
  }
}

struct TileArgs {
  const void* ptr;
  unsigned ldm;
  int layout;  // 0 row-major, 1 column-major (as stored in memory)
};

template <class T>
struct Move {
  // Load: every lane's fragment from memory; store: memory from every lane's fragment.
  static void load(void* const* payloads, unsigned, void* context) {
    const TileArgs& a = *static_cast<const TileArgs*>(context);
    const T* p = static_cast<const T*>(a.ptr);
    for (int lane = 0; lane < 32; ++lane) {
      T* x = static_cast<T*>(payloads[lane]);
      for (int e = 0; e < kLaneElements; ++e) {
        const int i = lane * kLaneElements + e, r = i / 16, c = i % 16;
        x[e] = a.layout == 0 ? p[r * a.ldm + c] : p[c * a.ldm + r];
      }
    }
  }
  static void store(void* const* payloads, unsigned, void* context) {
    const TileArgs& a = *static_cast<const TileArgs*>(context);
    T* p = const_cast<T*>(static_cast<const T*>(a.ptr));
    for (int lane = 0; lane < 32; ++lane) {
      const T* x = static_cast<const T*>(payloads[lane]);
      for (int e = 0; e < kLaneElements; ++e) {
        const int i = lane * kLaneElements + e, r = i / 16, c = i % 16;
        (a.layout == 0 ? p[r * a.ldm + c] : p[c * a.ldm + r]) = x[e];
      }
    }
  }
};

template <class T>
void tile_collective(pixood::emu::Collective kind, T* lane_elements, const void* ptr, unsigned ldm, int layout,
                     std::source_location where) {
  const uintptr_t addr = reinterpret_cast<uintptr_t>(ptr);
  if (addr % 32 != 0) pixood::emu::fault("WMMA: the tile pointer is not 256-bit aligned");
  if ((ldm * sizeof(T)) % 16 != 0) pixood::emu::fault("WMMA: the leading dimension is not a multiple of 16 bytes");
  // The tile's footprint: 16 rows (or columns) of 16 elements, ldm apart.
  pixood::emu::check_span(ptr, (15 * static_cast<size_t>(ldm) + 16) * sizeof(T),
                          kind == pixood::emu::Collective::WmmaLoad ? "WMMA load" : "WMMA store", where);
  TileArgs args{ptr, ldm, layout};
  pixood::emu::warp_collective(kind, 0xffffffffu, lane_elements, &args, sizeof(args),
                               kind == pixood::emu::Collective::WmmaLoad ? &Move<T>::load : &Move<T>::store, &args,
                               where);
}

template <class T>
struct MmaArgs {
  float* d;
  const T* a;
  const T* b;
  const float* c;
};

template <class T>
void mma_complete(void* const* payloads, unsigned, void*) {
  float A[16][16], B[16][16], C[16][16];
  for (int lane = 0; lane < 32; ++lane) {
    const auto& m = *static_cast<const MmaArgs<T>*>(payloads[lane]);
    for (int e = 0; e < kLaneElements; ++e) {
      const int i = lane * kLaneElements + e, r = i / 16, c = i % 16;
      A[r][c] = as_float(m.a[e]);
      B[r][c] = as_float(m.b[e]);
      C[r][c] = m.c[e];
    }
  }
  for (int lane = 0; lane < 32; ++lane) {
    const auto& m = *static_cast<const MmaArgs<T>*>(payloads[lane]);
    for (int e = 0; e < kLaneElements; ++e) {
      const int i = lane * kLaneElements + e, r = i / 16, c = i % 16;
      float acc = C[r][c];
      for (int k = 0; k < 16; ++k) acc += A[r][k] * B[k][c];  // 16-bit products are exact in fp32
      m.d[e] = acc;
    }
  }
}

template <class L>
constexpr int layout_of() {
  return std::is_same_v<L, col_major> ? 1 : 0;
}

}  // namespace detail

template <class Use, int M, int N, int K, class T, class L>
void fill_fragment(fragment<Use, M, N, K, T, L>& f, const T& v) {
  for (T& e : f.x) e = v;
}

template <class Use, int M, int N, int K, class T, class L>
void load_matrix_sync(fragment<Use, M, N, K, T, L>& f, const T* p, unsigned ldm,
                      std::source_location w = std::source_location::current()) {
  static_assert(!std::is_same_v<Use, accumulator>, "an accumulator load names its memory layout");
  // matrix_a is M×K and matrix_b K×N; both 16×16: row r, column c of the operand as the math sees it.
  detail::tile_collective(pixood::emu::Collective::WmmaLoad, f.x, p, ldm, detail::layout_of<L>(), w);
}

template <int M, int N, int K>
void load_matrix_sync(fragment<accumulator, M, N, K, float, void>& f, const float* p, unsigned ldm, layout_t layout,
                      std::source_location w = std::source_location::current()) {
  detail::tile_collective(pixood::emu::Collective::WmmaLoad, f.x, p, ldm, layout == mem_col_major ? 1 : 0, w);
}

template <int M, int N, int K>
void store_matrix_sync(float* p, const fragment<accumulator, M, N, K, float, void>& f, unsigned ldm, layout_t layout,
                       std::source_location w = std::source_location::current()) {
  detail::tile_collective(pixood::emu::Collective::WmmaStore, const_cast<float*>(f.x), p, ldm,
                          layout == mem_col_major ? 1 : 0, w);
}

template <int M, int N, int K, class T, class LA, class LB>
void mma_sync(fragment<accumulator, M, N, K, float, void>& d, const fragment<matrix_a, M, N, K, T, LA>& a,
              const fragment<matrix_b, M, N, K, T, LB>& b, const fragment<accumulator, M, N, K, float, void>& c,
              std::source_location w = std::source_location::current()) {
  detail::MmaArgs<T> args{d.x, a.x, b.x, c.x};
  pixood::emu::warp_collective(pixood::emu::Collective::WmmaMma, 0xffffffffu, &args, nullptr, 0,
                               &detail::mma_complete<T>, nullptr, w);
}

}  // namespace nvcuda::wmma
