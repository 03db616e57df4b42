// Device-side helpers the .cu files share: element types and conversions, warp reductions, launch checks,
// dispatch on the activation type, and the two spellings that differ between nvcc and the CPU emulation
// (cuda-emu, src/backend/cuda_emu): the kernel launch and the dynamic shared memory declaration.
#pragma once
#include <cuda_bf16.h>
#include <cuda_fp16.h>
#include <cuda_runtime.h>

#include <cstdint>

#include "backend/cuda/kernels.h"

// extern __shared__ __align__(align) T name[]; under the emulation, the block's buffer of the launch's size.
#ifdef PIXOOD_CUDA_EMU
#define PIXOOD_EXTERN_SHARED(align, T, name) PIXOOD_EMU_EXTERN_SHARED(align, T, name)
#else
#define PIXOOD_EXTERN_SHARED(align, T, name) extern __shared__ __align__(align) T name[]
#endif

namespace pixood::cuda {

// K<<<grid, block, shared_bytes, stream>>>(args...); under the emulation the same kernel enqueued on its stream.
template <auto K, class... Args>
void launch_kernel(dim3 grid, dim3 block, size_t shared_bytes, cudaStream_t stream, Args... args) {
#ifdef PIXOOD_CUDA_EMU
  ::pixood::emu::launch<K>(grid, block, shared_bytes, stream, args...);
#else
  K<<<grid, block, shared_bytes, stream>>>(args...);
#endif
}

template <class T>
__device__ __forceinline__ float to_f32(T v);
template <>
__device__ __forceinline__ float to_f32<float>(float v) { return v; }
template <>
__device__ __forceinline__ float to_f32<__half>(__half v) { return __half2float(v); }
template <>
__device__ __forceinline__ float to_f32<__nv_bfloat16>(__nv_bfloat16 v) { return __bfloat162float(v); }

template <class T>
__device__ __forceinline__ T from_f32(float v);
template <>
__device__ __forceinline__ float from_f32<float>(float v) { return v; }
template <>
__device__ __forceinline__ __half from_f32<__half>(float v) { return __float2half_rn(v); }
template <>
__device__ __forceinline__ __nv_bfloat16 from_f32<__nv_bfloat16>(float v) { return __float2bfloat16_rn(v); }

__device__ __forceinline__ float warp_sum(float v) {
  for (int o = 16; o > 0; o >>= 1) v += __shfl_xor_sync(0xffffffffu, v, o);
  return v;
}

__device__ __forceinline__ float gelu_erf(float x) { return 0.5f * x * (1.0f + erff(x * 0.70710678118654752f)); }

inline unsigned blocks_for(int64_t n, int threads) {
  const int64_t b = (n + threads - 1) / threads;
  return static_cast<unsigned>(b < 1 ? 1 : (b > 2147483647 ? 2147483647 : b));
}

// Calls f(T{}) with T the C++ type of `t`.
template <class F>
void dispatch(DType t, F&& f) {
  switch (t) {
    case DType::F32: f(float{}); return;
    case DType::F16: f(__half{}); return;
    case DType::BF16: f(__nv_bfloat16{}); return;
  }
}

}  // namespace pixood::cuda
