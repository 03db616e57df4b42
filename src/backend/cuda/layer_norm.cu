// Row LayerNorm: one warp per row, two passes over the row in fp32 (mean, then the centred variance, as the CPU
// backend), the output in fp32 or the precision's type, with a row stride and row groups (the taps written
// straight into the head's [P, L·D] input, frame after frame).
#include "backend/cuda/kernel_util.cuh"

namespace pixood::cuda {

namespace {

constexpr int kWarps = 4;

template <class TO>
__global__ void layer_norm_kernel(LayerNormArgs a) {
  const int64_t r = blockIdx.x * int64_t{kWarps} + threadIdx.x / 32;
  if (r >= a.rows) return;
  const int lane = threadIdx.x % 32;
  const int64_t g = r / a.group_rows, j = r % a.group_rows;
  const float* x = a.x + (g * a.x_group_rows + j) * a.dim;
  TO* y = static_cast<TO*>(a.y) + g * a.y_group_stride + j * a.y_stride;
  float sum = 0;
  for (int64_t i = lane; i < a.dim; i += 32) sum += x[i];
  const float mean = warp_sum(sum) / static_cast<float>(a.dim);
  float sq = 0;
  for (int64_t i = lane; i < a.dim; i += 32) {
    const float d = x[i] - mean;
    sq += d * d;
  }
  const float var = warp_sum(sq) / static_cast<float>(a.dim);
  const float inv = 1.0f / sqrtf(var + a.eps);
  // Every lane has read its elements above; in place (y == x) each element is rewritten by the lane that read it.
  for (int64_t i = lane; i < a.dim; i += 32) y[i] = from_f32<TO>((x[i] - mean) * inv * a.weight[i] + a.bias[i]);
}

}  // namespace

void layer_norm(cudaStream_t s, const LayerNormArgs& args) {
  if (args.rows <= 0) return;
  LayerNormArgs a = args;
  if (a.group_rows <= 0) {
    a.group_rows = a.rows;
    a.x_group_rows = a.rows;
    a.y_group_stride = 0;
  }
  const unsigned blocks = static_cast<unsigned>((a.rows + kWarps - 1) / kWarps);
  dispatch(a.yt, [&](auto v) {
    using T = decltype(v);
    launch_kernel<layer_norm_kernel<T>>(blocks, kWarps * 32, 0, s, a);
  });
  check_launch("layer_norm");
}

}  // namespace pixood::cuda
