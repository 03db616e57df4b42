// Separable resampling on the device: preprocessing (8-bit RGB or float planes → antialiased resize →
// normalisation), the eval-scale resampling of feature rows, and the head's bilinear upsample with 1 − max over the
// classes, plus the nearest-neighbour class map. Taps are summed in the host's order with every multiply and add
// rounded on its own (no FMA contraction), so the maps equal the CPU backend's.
#include "backend/cuda/kernel_util.cuh"

namespace pixood::cuda {

namespace {

constexpr int kThreads = 256;

// Σ_k w_k · value(index_k) over output o's taps, accumulated as the host does: the first product, then += each.
template <class F>
__device__ __forceinline__ float taps_sum(const Axis& ax, int o, F&& value) {
  const int n = ax.count[o];
  const int* idx = ax.index + static_cast<int64_t>(o) * ax.taps;
  const float* w = ax.weight + static_cast<int64_t>(o) * ax.taps;
  if (n == 0) return 0.0f;
  float acc = __fmul_rn(value(idx[0]), w[0]);
  for (int k = 1; k < n; ++k) acc = __fadd_rn(acc, __fmul_rn(value(idx[k]), w[k]));
  return acc;
}

// tmp [3, H, w'] = horizontal pass of the image (RGB8 / 255 or float planes).
__global__ void preprocess_horizontal(PreprocessArgs a) {
  const int H = a.rows.in, W = a.cols.in, Wo = a.cols.out;
  const int64_t n = 3LL * H * Wo;
  for (int64_t i = blockIdx.x * int64_t{blockDim.x} + threadIdx.x; i < n; i += int64_t{gridDim.x} * blockDim.x) {
    const int c = static_cast<int>(i / (int64_t{H} * Wo));
    const int y = static_cast<int>((i / Wo) % H), o = static_cast<int>(i % Wo);
    float v;
    if (a.rgb8) {
      const uint8_t* row = static_cast<const uint8_t*>(a.image) + y * a.row_stride;
      // Division, not a reciprocal multiply: torchvision's to_tensor divides by 255 (so does the host).
      v = taps_sum(a.cols, o, [&](int x) { return __fdiv_rn(static_cast<float>(row[3 * x + c]), 255.0f); });
    } else {
      const float* row = static_cast<const float*>(a.image) + (int64_t{c} * H + y) * W;
      v = taps_sum(a.cols, o, [&](int x) { return row[x]; });
    }
    a.tmp[i] = v;
  }
}

// out [3, h', w'] = vertical pass of tmp, then (x − mean) / std.
__global__ void preprocess_vertical(PreprocessArgs a) {
  const int H = a.rows.in, Ho = a.rows.out, Wo = a.cols.out;
  const int64_t n = 3LL * Ho * Wo;
  for (int64_t i = blockIdx.x * int64_t{blockDim.x} + threadIdx.x; i < n; i += int64_t{gridDim.x} * blockDim.x) {
    const int c = static_cast<int>(i / (int64_t{Ho} * Wo));
    const int o = static_cast<int>((i / Wo) % Ho), x = static_cast<int>(i % Wo);
    const float* plane = a.tmp + int64_t{c} * H * Wo + x;
    const float v = taps_sum(a.rows, o, [&](int y) { return plane[int64_t{y} * Wo]; });
    a.out[i] = __fdiv_rn(__fsub_rn(v, a.mean[c]), a.std[c]);
  }
}

__global__ void resample_rows_kernel(Axis rows, Axis cols, const float* __restrict__ in, int64_t in_stride,
                                     int64_t channels, float* __restrict__ out) {
  const int w = cols.in, Wo = cols.out;
  const int64_t n = int64_t{rows.out} * Wo * channels;
  for (int64_t i = blockIdx.x * int64_t{blockDim.x} + threadIdx.x; i < n; i += int64_t{gridDim.x} * blockDim.x) {
    const int64_t c = i % channels, p = i / channels;
    const int oy = static_cast<int>(p / Wo), ox = static_cast<int>(p % Wo);
    out[i] = taps_sum(rows, oy, [&](int iy) {
      return taps_sum(cols, ox, [&](int ix) { return in[(int64_t{iy} * w + ix) * in_stride + c]; });
    });
  }
}

__global__ void upsample_anomaly_kernel(Axis rows, Axis cols, const float* __restrict__ scores, int num_classes,
                                        const int* __restrict__ chosen, int n_chosen, float* __restrict__ anomaly,
                                        float* __restrict__ per_class) {
  const int gw = cols.in, H = rows.out, W = cols.out;
  const int64_t n = int64_t{H} * W;
  for (int64_t i = blockIdx.x * int64_t{blockDim.x} + threadIdx.x; i < n; i += int64_t{gridDim.x} * blockDim.x) {
    const int y = static_cast<int>(i / W), x = static_cast<int>(i % W);
    float best = 0.0f;
    for (int e = 0; e < n_chosen; ++e) {
      const float* s = scores + chosen[e];
      const float v = taps_sum(rows, y, [&](int iy) {
        return taps_sum(cols, x, [&](int ix) { return s[(int64_t{iy} * gw + ix) * num_classes]; });
      });
      if (per_class) per_class[e * n + i] = v;
      best = e == 0 ? v : fmaxf(best, v);
    }
    anomaly[i] = __fsub_rn(1.0f, best);
  }
}

__global__ void class_map_kernel(const int* __restrict__ nearest_rows, const int* __restrict__ nearest_cols, int H,
                                 int W, int gw, const float* __restrict__ logits, int num_classes,
                                 uint8_t* __restrict__ out) {
  const int64_t n = int64_t{H} * W;
  for (int64_t i = blockIdx.x * int64_t{blockDim.x} + threadIdx.x; i < n; i += int64_t{gridDim.x} * blockDim.x) {
    const int y = static_cast<int>(i / W), x = static_cast<int>(i % W);
    const float* l = logits + (int64_t{nearest_rows[y]} * gw + nearest_cols[x]) * num_classes;
    int arg = 0;
    float best = l[0];
    for (int c = 1; c < num_classes; ++c)  // the first maximum, as std::max_element
      if (best < l[c]) {
        best = l[c];
        arg = c;
      }
    out[i] = static_cast<uint8_t>(arg);
  }
}

}  // namespace

void preprocess(cudaStream_t s, const PreprocessArgs& a) {
  const int64_t nh = 3LL * a.rows.in * a.cols.out, nv = 3LL * a.rows.out * a.cols.out;
  if (nh <= 0 || nv <= 0) return;
  launch_kernel<preprocess_horizontal>(blocks_for(nh, kThreads), kThreads, 0, s, a);
  check_launch("preprocess (horizontal)");
  launch_kernel<preprocess_vertical>(blocks_for(nv, kThreads), kThreads, 0, s, a);
  check_launch("preprocess (vertical)");
}

void resample_rows(cudaStream_t s, Axis rows, Axis cols, const float* in, int64_t in_stride, int64_t channels,
                   float* out) {
  const int64_t n = int64_t{rows.out} * cols.out * channels;
  if (n <= 0) return;
  launch_kernel<resample_rows_kernel>(blocks_for(n, kThreads), kThreads, 0, s, rows, cols, in, in_stride, channels,
                                      out);
  check_launch("resample_rows");
}

void upsample_anomaly(cudaStream_t s, Axis rows, Axis cols, const float* scores, int num_classes, const int* chosen,
                      int n_chosen, float* anomaly, float* per_class) {
  const int64_t n = int64_t{rows.out} * cols.out;
  if (n <= 0 || n_chosen <= 0) return;
  launch_kernel<upsample_anomaly_kernel>(blocks_for(n, kThreads), kThreads, 0, s, rows, cols, scores, num_classes,
                                         chosen, n_chosen, anomaly, per_class);
  check_launch("upsample_anomaly");
}

void class_map(cudaStream_t s, const int* nearest_rows, const int* nearest_cols, int out_h, int out_w, int grid_w,
               const float* logits, int num_classes, uint8_t* out) {
  const int64_t n = int64_t{out_h} * out_w;
  if (n <= 0) return;
  launch_kernel<class_map_kernel>(blocks_for(n, kThreads), kThreads, 0, s, nearest_rows, nearest_cols, out_h, out_w,
                                  grid_w, logits, num_classes, out);
  check_launch("class_map");
}

}  // namespace pixood::cuda
