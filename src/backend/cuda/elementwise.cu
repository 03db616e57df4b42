// Element-wise kernels: conversions, exact GELU, SwiGLU, similarities, the unfused LayerScale residual, the
// LayerScale fold, token assembly and im2col. Grid-stride loops; fp32 arithmetic.
#include "backend/cuda/kernel_util.cuh"

namespace pixood::cuda {

namespace {

constexpr int kThreads = 256;

template <class TI, class TO>
__global__ void convert_kernel(const TI* __restrict__ x, TO* __restrict__ y, int64_t n) {
  for (int64_t i = blockIdx.x * int64_t{blockDim.x} + threadIdx.x; i < n; i += int64_t{gridDim.x} * blockDim.x)
    y[i] = from_f32<TO>(to_f32(x[i]));
}

template <class TI, class TO>
__global__ void convert_rows_kernel(const TI* __restrict__ x, int64_t x_pitch, TO* __restrict__ y, int64_t y_pitch,
                                    int64_t rows, int64_t cols) {
  const int64_t n = rows * cols;
  for (int64_t i = blockIdx.x * int64_t{blockDim.x} + threadIdx.x; i < n; i += int64_t{gridDim.x} * blockDim.x) {
    const int64_t r = i / cols, c = i % cols;
    y[r * y_pitch + c] = from_f32<TO>(to_f32(x[r * x_pitch + c]));
  }
}

template <class T>
__global__ void gelu_kernel(T* x, int64_t n) {
  for (int64_t i = blockIdx.x * int64_t{blockDim.x} + threadIdx.x; i < n; i += int64_t{gridDim.x} * blockDim.x)
    x[i] = from_f32<T>(gelu_erf(to_f32(x[i])));
}

template <class T>
__global__ void swiglu_kernel(const T* __restrict__ x12, int64_t rows, int64_t hidden, T* __restrict__ out) {
  const int64_t n = rows * hidden;
  for (int64_t i = blockIdx.x * int64_t{blockDim.x} + threadIdx.x; i < n; i += int64_t{gridDim.x} * blockDim.x) {
    const int64_t r = i / hidden, j = i % hidden;
    const float a = to_f32(x12[r * 2 * hidden + j]), b = to_f32(x12[r * 2 * hidden + hidden + j]);
    out[i] = from_f32<T>(a / (1.0f + expf(-a)) * b);
  }
}

__global__ void similarity_kernel(const float* __restrict__ d2, int64_t n, float slope, float* __restrict__ sims) {
  for (int64_t i = blockIdx.x * int64_t{blockDim.x} + threadIdx.x; i < n; i += int64_t{gridDim.x} * blockDim.x)
    sims[i] = 1.0f / (1.0f + slope * sqrtf(d2[i]));
}

__global__ void scaled_add_kernel(float* __restrict__ y, const float* __restrict__ t, const float* __restrict__ gamma,
                                  int64_t rows, int64_t cols) {
  const int64_t n = rows * cols;
  for (int64_t i = blockIdx.x * int64_t{blockDim.x} + threadIdx.x; i < n; i += int64_t{gridDim.x} * blockDim.x)
    y[i] += gamma[i % cols] * t[i];
}

template <class T>
__global__ void fold_scale_kernel(const T* __restrict__ w, const float* __restrict__ gamma, const float* __restrict__ b,
                                  int64_t rows, int64_t cols, T* __restrict__ w_out, float* __restrict__ b_out) {
  const int64_t n = rows * cols;
  for (int64_t i = blockIdx.x * int64_t{blockDim.x} + threadIdx.x; i < n; i += int64_t{gridDim.x} * blockDim.x) {
    const int64_t r = i / cols;
    w_out[i] = from_f32<T>(gamma[r] * to_f32(w[i]));
    if (i % cols == 0) b_out[r] = b ? gamma[r] * b[r] : 0.0f;
  }
}

// One thread per (frame, row, element) of the prefix rows and the patch rows.
__global__ void embed_tokens_kernel(float* __restrict__ x, int64_t dim, const float* __restrict__ cls,
                                    const float* __restrict__ pos_cls, const float* __restrict__ registers,
                                    int64_t num_registers, const float* __restrict__ pos_patch, int64_t patches,
                                    int frames, int64_t frame_rows, const float* __restrict__ patch_tokens) {
  const int64_t prefix = 1 + num_registers;
  const bool patch_rows = pos_patch || patch_tokens;
  const int64_t per_frame = (prefix + (patch_rows ? patches : 0)) * dim;
  const int64_t n = per_frame * frames;
  for (int64_t i = blockIdx.x * int64_t{blockDim.x} + threadIdx.x; i < n; i += int64_t{gridDim.x} * blockDim.x) {
    const int64_t f = i / per_frame, k = i % per_frame, row = k / dim, j = k % dim;
    float* xf = x + f * frame_rows * dim;
    if (row == 0) {
      xf[j] = cls[j] + (pos_cls ? pos_cls[j] : 0.0f);
    } else if (row < prefix) {
      xf[row * dim + j] = registers[(row - 1) * dim + j];  // registers carry no position
    } else {
      const int64_t p = row - prefix;
      const float v = patch_tokens ? patch_tokens[(f * patches + p) * dim + j] : xf[row * dim + j];
      xf[row * dim + j] = pos_patch ? v + pos_patch[p * dim + j] : v;
    }
  }
}

template <class T>
__global__ void im2col_kernel(const float* __restrict__ input, int height, int width, int patch, int grid_h,
                              int grid_w, int frames, T* __restrict__ patches, int64_t pitch) {
  const int64_t row = 3LL * patch * patch, per_frame = int64_t{grid_h} * grid_w * row;
  const int64_t n = per_frame * frames;
  for (int64_t i = blockIdx.x * int64_t{blockDim.x} + threadIdx.x; i < n; i += int64_t{gridDim.x} * blockDim.x) {
    const int64_t f = i / per_frame, k = i % per_frame, t = k / row, e = k % row;
    const int py = static_cast<int>(t / grid_w), px = static_cast<int>(t % grid_w);
    const int ch = static_cast<int>(e / (patch * patch)), ky = static_cast<int>((e / patch) % patch),
              kx = static_cast<int>(e % patch);
    const float* src = input + (f * 3 + ch) * int64_t{height} * width;
    const float v = src[int64_t{py * patch + ky} * width + px * patch + kx];
    patches[(f * grid_h * grid_w + t) * pitch + e] = from_f32<T>(v);
  }
}

}  // namespace

void convert(cudaStream_t s, const void* x, DType xt, void* y, DType yt, int64_t n) {
  if (n <= 0) return;
  dispatch(xt, [&](auto xi) {
    dispatch(yt, [&](auto yo) {
      using TI = decltype(xi);
      using TO = decltype(yo);
      launch_kernel<convert_kernel<TI, TO>>(blocks_for(n, kThreads), kThreads, 0, s, static_cast<const TI*>(x),
                                            static_cast<TO*>(y), n);
    });
  });
  check_launch("convert");
}

void convert_rows(cudaStream_t s, const void* x, DType xt, int64_t x_pitch, void* y, DType yt, int64_t y_pitch,
                  int64_t rows, int64_t cols) {
  if (rows * cols <= 0) return;
  dispatch(xt, [&](auto xi) {
    dispatch(yt, [&](auto yo) {
      using TI = decltype(xi);
      using TO = decltype(yo);
      launch_kernel<convert_rows_kernel<TI, TO>>(blocks_for(rows * cols, kThreads), kThreads, 0, s,
                                                 static_cast<const TI*>(x), x_pitch, static_cast<TO*>(y), y_pitch,
                                                 rows, cols);
    });
  });
  check_launch("convert_rows");
}

void gelu_inplace(cudaStream_t s, void* x, DType t, int64_t n) {
  if (n <= 0) return;
  dispatch(t, [&](auto v) {
    using T = decltype(v);
    launch_kernel<gelu_kernel<T>>(blocks_for(n, kThreads), kThreads, 0, s, static_cast<T*>(x), n);
  });
  check_launch("gelu");
}

void swiglu(cudaStream_t s, const void* x12, DType t, int64_t rows, int64_t hidden, void* out) {
  if (rows * hidden <= 0) return;
  dispatch(t, [&](auto v) {
    using T = decltype(v);
    launch_kernel<swiglu_kernel<T>>(blocks_for(rows * hidden, kThreads), kThreads, 0, s, static_cast<const T*>(x12),
                                    rows, hidden, static_cast<T*>(out));
  });
  check_launch("swiglu");
}

void similarity(cudaStream_t s, const float* d2, int64_t n, float slope, float* sims) {
  if (n <= 0) return;
  launch_kernel<similarity_kernel>(blocks_for(n, kThreads), kThreads, 0, s, d2, n, slope, sims);
  check_launch("similarity");
}

void scaled_add(cudaStream_t s, float* y, const float* t, const float* gamma, int64_t rows, int64_t cols) {
  if (rows * cols <= 0) return;
  launch_kernel<scaled_add_kernel>(blocks_for(rows * cols, kThreads), kThreads, 0, s, y, t, gamma, rows, cols);
  check_launch("scaled_add");
}

void fold_scale(cudaStream_t s, const void* w, DType t, const float* gamma, const float* b, int64_t rows, int64_t cols,
                void* w_out, float* b_out) {
  if (rows * cols <= 0) return;
  dispatch(t, [&](auto v) {
    using T = decltype(v);
    launch_kernel<fold_scale_kernel<T>>(blocks_for(rows * cols, kThreads), kThreads, 0, s,
                                        static_cast<const T*>(w), gamma, b, rows, cols, static_cast<T*>(w_out), b_out);
  });
  check_launch("fold_scale");
}

void embed_tokens(cudaStream_t s, float* x, int64_t dim, const float* cls, const float* pos_cls, const float* registers,
                  int64_t num_registers, const float* pos_patch, int64_t patches, int frames, int64_t frame_rows,
                  const float* patch_tokens) {
  const int64_t n = (1 + num_registers + (pos_patch || patch_tokens ? patches : 0)) * dim * frames;
  if (n <= 0) return;
  launch_kernel<embed_tokens_kernel>(blocks_for(n, kThreads), kThreads, 0, s, x, dim, cls, pos_cls, registers,
                                     num_registers, pos_patch, patches, frames, frame_rows, patch_tokens);
  check_launch("embed_tokens");
}

void im2col(cudaStream_t s, const float* input, int height, int width, int patch, int grid_h, int grid_w, int frames,
            void* patches, DType t, int64_t pitch) {
  const int64_t n = int64_t{grid_h} * grid_w * 3 * patch * patch * frames;
  if (n <= 0) return;
  if (pitch <= 0) pitch = 3LL * patch * patch;
  dispatch(t, [&](auto v) {
    using T = decltype(v);
    launch_kernel<im2col_kernel<T>>(blocks_for(n, kThreads), kThreads, 0, s, input, height, width, patch, grid_h,
                                    grid_w, frames, static_cast<T*>(patches), pitch);
  });
  check_launch("im2col");
}

}  // namespace pixood::cuda
