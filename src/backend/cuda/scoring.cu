// Neyman–Pearson scores on the device, one thread per (patch, class), in the three variants of backend/scoring.h
// with the host fast path's arithmetic: LUT bilinear and exact log-space in float32 (the multiplies and adds
// rounded one by one, as the host computes them without FMA contraction), baseline in float64.
#include <cmath>

#include "backend/cuda/kernel_util.cuh"

namespace pixood::cuda {

namespace {

constexpr int kThreads = 256;
constexpr float kExactInputLimit = 1e9f;

// #{x[i] ≤ v} for sorted x[0, n): upper_bound; NaN gives 0.
template <class F>
__device__ int count_le(const F* x, int n, F v) {
  int lo = 0, len = n;
  while (len > 0) {
    const int half = len / 2;
    if (x[lo + half] <= v) {
      lo += half + 1;
      len -= half + 1;
    } else {
      len = half;
    }
  }
  return lo;
}

__device__ float lut_score(const ScorerArgs& a, int c, float l, float s) {
  const float u = fminf(fmaxf(__fmul_rn(__fsub_rn(l, a.l0), a.lscale), 0.0f), static_cast<float>(a.nl - 1));
  const float v = fminf(fmaxf(__fmul_rn(__fsub_rn(s, a.s0), a.sscale), 0.0f), static_cast<float>(a.ns - 1));
  const int j0 = min(static_cast<int>(u), a.nl - 2), i0 = min(static_cast<int>(v), a.ns - 2);
  const float fu = __fsub_rn(u, static_cast<float>(j0)), fv = __fsub_rn(v, static_cast<float>(i0));
  const float* r0 = a.lut + (static_cast<int64_t>(c) * a.ns + i0) * a.nl + j0;
  const float* r1 = r0 + a.nl;
  const float x = __fadd_rn(r0[0], __fmul_rn(fu, __fsub_rn(r0[1], r0[0])));
  const float y = __fadd_rn(r1[0], __fmul_rn(fu, __fsub_rn(r1[1], r1[0])));
  return __fadd_rn(x, __fmul_rn(fv, __fsub_rn(y, x)));
}

// ExactAccess::log_ratio of backend/scoring.cpp, operation for operation.
__device__ float log_ratio(const float* e, float l, float s) {
  const float d0 = __fsub_rn(l, e[0]), d1 = __fsub_rn(s, e[1]);
  float u = __fsub_rn(d0, __fmul_rn(e[2], d1));
  const float qc = __fadd_rn(__fmul_rn(__fmul_rn(e[3], u), u), __fmul_rn(__fmul_rn(e[4], d1), d1));
  u = __fsub_rn(d0, __fmul_rn(e[5], d1));
  const float qo = __fadd_rn(__fmul_rn(__fmul_rn(e[6], u), u), __fmul_rn(__fmul_rn(e[7], d1), d1));
  const float lin = __fadd_rn(__fmul_rn(e[8], d0), __fmul_rn(e[9], d1));
  return __fadd_rn(__fadd_rn(__fmul_rn(0.5f, __fsub_rn(qo, qc)), lin), e[10]);
}

__device__ float exact_score(const ScorerArgs& a, int c, float l, float s) {
  l = fminf(fmaxf(l, -kExactInputLimit), kExactInputLimit);
  s = fminf(fmaxf(s, -kExactInputLimit), kExactInputLimit);
  const float lr = log_ratio(a.exact_class + 11 * c, l, s);
  const int off = a.offsets32[c], n = a.offsets32[c + 1] - off;
  const float* lx = a.log_x + off;
  const float* y = a.y32 + off;
  const int k = count_le(lx, n, lr);
  if (k == n) return y[n - 1];
  if (k == 0) return __fmul_rn(y[0], expf(__fsub_rn(lr, lx[0])));
  const int j = k - 1;
  const float da = __fsub_rn(lr, lx[j]), db = __fsub_rn(lr, lx[k]);
  const float t = fminf(fmaxf(__fmul_rn(__fmul_rn(expf(db), expm1f(-da)), a.inv_seg[off + j]), 0.0f), 1.0f);
  return __fadd_rn(y[j], __fmul_rn(t, __fsub_rn(y[k], y[j])));
}

__device__ double log_density(const double* d, double l, double s) {
  const double ds = s - d[1], u = (l - d[0]) - d[2] * ds;
  return -0.5 * (d[5] + (d[3] * u * u + d[4] * ds * ds));
}

__device__ float baseline_score(const ScorerArgs& a, int c, float lf, float sf) {
  const double l = lf, s = sf;
  const double lpc = log_density(a.class64 + 6 * c, l, s), lpo = log_density(a.ood64, l, s);
  const double pc = exp(lpc), po = exp(lpo);
  const double r = po > 0 ? pc / po : exp(lpc - lpo);
  if (isnan(r)) return static_cast<float>(r);
  const int off = a.offsets64[c], n = a.offsets64[c + 1] - off;
  const double* x = a.x64 + off;
  const double* y = a.y64 + off;
  const int k = count_le(x, n, r);
  if (k == n) return static_cast<float>(y[n - 1]);
  if (k == 0) return static_cast<float>(r <= 0 ? 0.0 : y[0] / x[0] * r);
  if (x[k - 1] == r) return static_cast<float>(y[k - 1]);
  const double slope = (y[k] - y[k - 1]) / (x[k] - x[k - 1]);
  return static_cast<float>(slope * (r - x[k - 1]) + y[k - 1]);
}

__global__ void np_score_kernel(ScorerArgs a, ScoreVariant v, const float* __restrict__ logits,
                                const float* __restrict__ sims, int64_t n, float* __restrict__ scores) {
  for (int64_t i = blockIdx.x * int64_t{blockDim.x} + threadIdx.x; i < n; i += int64_t{gridDim.x} * blockDim.x) {
    const int c = static_cast<int>(i % a.classes);
    const float l = logits[i], s = sims[i];
    if (v == ScoreVariant::Baseline) {
      scores[i] = baseline_score(a, c, l, s);
    } else if (!isfinite(l) || !isfinite(s)) {
      scores[i] = NAN;
    } else {
      scores[i] = v == ScoreVariant::Exact ? exact_score(a, c, l, s) : lut_score(a, c, l, s);
    }
  }
}

}  // namespace

void np_score(cudaStream_t s, const ScorerArgs& a, ScoreVariant v, const float* logits, const float* sims,
              int64_t patches, float* scores) {
  const int64_t n = patches * a.classes;
  if (n <= 0) return;
  launch_kernel<np_score_kernel>(blocks_for(n, kThreads), kThreads, 0, s, a, v, logits, sims, n, scores);
  check_launch("np_score");
}

}  // namespace pixood::cuda
