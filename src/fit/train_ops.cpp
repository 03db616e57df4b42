// Training operators: oneDNN sgemm for the GEMMs, OpenMP (static schedules) for the element-wise passes.
#include "fit/train_ops.h"

#include <dnnl.h>

#include <algorithm>
#include <cmath>

#include "core/check.h"

namespace pixood {

namespace {

constexpr int64_t kChunk = 4096;  // rows per partial sum of the cross-entropy (fixed: thread-count independent)
constexpr int64_t kParallelMin = 16384;  // elements below which a pass runs on one thread

}  // namespace

template <>
void gemm<float>(bool trans_a, bool trans_b, int64_t m, int64_t n, int64_t k, float alpha, const float* a,
                 int64_t lda, const float* b, int64_t ldb, float beta, float* c, int64_t ldc) {
  if (m == 0 || n == 0) return;
  const dnnl_status_t st = dnnl_sgemm(trans_a ? 'T' : 'N', trans_b ? 'T' : 'N', m, n, k, alpha, a, lda, b, ldb, beta,
                                      c, ldc);
  PIXOOD_CHECK(st == dnnl_success, "dnnl_sgemm failed (status {}) for [{} x {}] · [{} x {}]", static_cast<int>(st), m,
               k, k, n);
}

template <>
void gemm<double>(bool trans_a, bool trans_b, int64_t m, int64_t n, int64_t k, double alpha, const double* a,
                  int64_t lda, const double* b, int64_t ldb, double beta, double* c, int64_t ldc) {
  for (int64_t i = 0; i < m; ++i) {
    for (int64_t j = 0; j < n; ++j) {
      double s = 0;
      for (int64_t p = 0; p < k; ++p) {
        const double av = trans_a ? a[p * lda + i] : a[i * lda + p];
        const double bv = trans_b ? b[j * ldb + p] : b[p * ldb + j];
        s += av * bv;
      }
      double& out = c[i * ldc + j];
      out = alpha * s + (beta == 0 ? 0.0 : beta * out);
    }
  }
}

template <class T>
void linear_forward(const T* x, int64_t rows, int64_t in, const T* w, const T* b, int64_t out, T* y) {
  if (b) {
#pragma omp parallel for schedule(static) if (rows * out > kParallelMin)
    for (int64_t r = 0; r < rows; ++r) std::copy(b, b + out, y + r * out);
  }
  gemm<T>(false, true, rows, out, in, T(1), x, in, w, in, b ? T(1) : T(0), y, out);
}

template <class T>
void linear_backward(const T* x, const T* dy, int64_t rows, int64_t in, const T* w, int64_t out, T* dw, T* db,
                     T* dx) {
  gemm<T>(true, false, out, in, rows, T(1), dy, out, x, in, T(0), dw, in);
  if (db) {
    // Columns in parallel, rows summed in order: deterministic.
#pragma omp parallel for schedule(static) if (rows * out > kParallelMin)
    for (int64_t o = 0; o < out; ++o) {
      T s = 0;
      for (int64_t r = 0; r < rows; ++r) s += dy[r * out + o];
      db[o] = s;
    }
  }
  if (dx) gemm<T>(false, false, rows, in, out, T(1), dy, out, w, in, T(0), dx, in);
}

template <class T>
void gelu_forward(const T* x, int64_t n, T* y) {
  const T inv_sqrt2 = static_cast<T>(0.70710678118654752440);
#pragma omp parallel for schedule(static) if (n > kParallelMin)
  for (int64_t i = 0; i < n; ++i) y[i] = static_cast<T>(0.5) * x[i] * (1 + std::erf(x[i] * inv_sqrt2));
}

template <class T>
void gelu_backward(const T* x, const T* dy, int64_t n, T* dx) {
  const T inv_sqrt2 = static_cast<T>(0.70710678118654752440);
  const T inv_sqrt_2pi = static_cast<T>(0.39894228040143267794);
#pragma omp parallel for schedule(static) if (n > kParallelMin)
  for (int64_t i = 0; i < n; ++i) {
    const T v = x[i];
    const T cdf = static_cast<T>(0.5) * (1 + std::erf(v * inv_sqrt2));
    const T pdf = inv_sqrt_2pi * std::exp(static_cast<T>(-0.5) * v * v);
    dx[i] = dy[i] * (cdf + v * pdf);
  }
}

BilinearUpsampler::BilinearUpsampler(int in_h, int in_w, int out_h, int out_w)
    : rows_(plan_resample_axis(ResampleMode::Bilinear, in_h, out_h)),
      cols_(plan_resample_axis(ResampleMode::Bilinear, in_w, out_w)),
      inv_rows_(invert(rows_)),
      inv_cols_(invert(cols_)) {}

BilinearUpsampler::Inverse BilinearUpsampler::invert(const ResampleAxis& axis) {
  Inverse inv;
  inv.first.assign(static_cast<size_t>(axis.in) + 1, 0);
  const auto taps = static_cast<size_t>(axis.taps);
  for (int o = 0; o < axis.out; ++o) {
    for (int k = 0; k < axis.count[static_cast<size_t>(o)]; ++k) {
      const size_t t = static_cast<size_t>(o) * taps + static_cast<size_t>(k);
      if (axis.weight[t] != 0.0f) ++inv.first[static_cast<size_t>(axis.index[t]) + 1];
    }
  }
  for (size_t i = 1; i < inv.first.size(); ++i) inv.first[i] += inv.first[i - 1];
  inv.out.resize(static_cast<size_t>(inv.first.back()));
  inv.weight.resize(inv.out.size());
  std::vector<int> fill(inv.first.begin(), inv.first.end() - 1);
  for (int o = 0; o < axis.out; ++o) {  // outputs ascending: each input's list is in output order
    for (int k = 0; k < axis.count[static_cast<size_t>(o)]; ++k) {
      const size_t t = static_cast<size_t>(o) * taps + static_cast<size_t>(k);
      if (axis.weight[t] == 0.0f) continue;
      const auto slot = static_cast<size_t>(fill[static_cast<size_t>(axis.index[t])]++);
      inv.out[slot] = o;
      inv.weight[slot] = axis.weight[t];
    }
  }
  return inv;
}

template <class T>
void BilinearUpsampler::forward(const T* in, int channels, T* out, std::vector<T>& scratch) const {
  const int64_t C = channels, ih = rows_.in, iw = cols_.in, oh = rows_.out, ow = cols_.out;
  scratch.resize(static_cast<size_t>(ih * ow * C));
  T* mid = scratch.data();
  const auto ct = static_cast<size_t>(cols_.taps), rt = static_cast<size_t>(rows_.taps);
#pragma omp parallel for schedule(static) if (ih * ow * C > kParallelMin)
  for (int64_t y = 0; y < ih; ++y) {
    for (int64_t x = 0; x < ow; ++x) {
      T* dst = mid + (y * ow + x) * C;
      const size_t t = static_cast<size_t>(x) * ct;
      const T* a = in + (y * iw + cols_.index[t]) * C;
      const T* b = in + (y * iw + cols_.index[t + 1]) * C;
      const T wa = cols_.weight[t], wb = cols_.weight[t + 1];
      for (int64_t c = 0; c < C; ++c) dst[c] = a[c] * wa + b[c] * wb;
    }
  }
#pragma omp parallel for schedule(static) if (oh * ow * C > kParallelMin)
  for (int64_t y = 0; y < oh; ++y) {
    const size_t t = static_cast<size_t>(y) * rt;
    const T* a = mid + rows_.index[t] * ow * C;
    const T* b = mid + rows_.index[t + 1] * ow * C;
    const T wa = rows_.weight[t], wb = rows_.weight[t + 1];
    T* dst = out + y * ow * C;
    for (int64_t i = 0; i < ow * C; ++i) dst[i] = a[i] * wa + b[i] * wb;
  }
}

template <class T>
void BilinearUpsampler::backward(const T* dout, int channels, T* din, std::vector<T>& scratch) const {
  const int64_t C = channels, ih = rows_.in, iw = cols_.in, ow = cols_.out;
  scratch.resize(static_cast<size_t>(ih * ow * C));
  T* mid = scratch.data();
  // Rows: mid[iy] = Σ_{y reads iy} w · dout[y].
#pragma omp parallel for schedule(static) if (ih * ow * C > kParallelMin)
  for (int64_t iy = 0; iy < ih; ++iy) {
    T* dst = mid + iy * ow * C;
    std::fill(dst, dst + ow * C, T(0));
    for (int j = inv_rows_.first[static_cast<size_t>(iy)]; j < inv_rows_.first[static_cast<size_t>(iy) + 1]; ++j) {
      const T w = inv_rows_.weight[static_cast<size_t>(j)];
      const T* src = dout + static_cast<int64_t>(inv_rows_.out[static_cast<size_t>(j)]) * ow * C;
      for (int64_t i = 0; i < ow * C; ++i) dst[i] += w * src[i];
    }
  }
  // Columns: din[iy, ix] = Σ_{x reads ix} w · mid[iy, x].
#pragma omp parallel for schedule(static) if (ih * ow * C > kParallelMin)
  for (int64_t iy = 0; iy < ih; ++iy) {
    for (int64_t ix = 0; ix < iw; ++ix) {
      T* dst = din + (iy * iw + ix) * C;
      std::fill(dst, dst + C, T(0));
      for (int j = inv_cols_.first[static_cast<size_t>(ix)]; j < inv_cols_.first[static_cast<size_t>(ix) + 1]; ++j) {
        const T w = inv_cols_.weight[static_cast<size_t>(j)];
        const T* src = mid + (iy * ow + inv_cols_.out[static_cast<size_t>(j)]) * C;
        for (int64_t c = 0; c < C; ++c) dst[c] += w * src[c];
      }
    }
  }
}

template <class T>
CrossEntropySum cross_entropy(const T* logits, const uint8_t* labels, int64_t n, int classes, T* grad,
                              double scale) {
  PIXOOD_CHECK(classes > 0, "cross_entropy: no classes");
  const int64_t C = classes;
  const int64_t chunks = (n + kChunk - 1) / kChunk;
  std::vector<double> loss(static_cast<size_t>(chunks), 0.0);
  std::vector<int64_t> valid(static_cast<size_t>(chunks), 0);
  int64_t bad = -1;
#pragma omp parallel for schedule(static) if (chunks > 1)
  for (int64_t ch = 0; ch < chunks; ++ch) {
    double l = 0;
    int64_t v = 0;
    const int64_t end = std::min(n, (ch + 1) * kChunk);
    for (int64_t i = ch * kChunk; i < end; ++i) {
      const T* z = logits + i * C;
      const uint8_t y = labels[i];
      if (y == kIgnoreLabel) {
        if (grad) std::fill(grad + i * C, grad + (i + 1) * C, T(0));
        continue;
      }
      if (y >= C) {
#pragma omp critical(pixood_ce_bad)
        bad = std::max(bad, i);
        continue;
      }
      T mx = z[0];
      for (int64_t c = 1; c < C; ++c) mx = std::max(mx, z[c]);
      T sum = 0;
      for (int64_t c = 0; c < C; ++c) sum += std::exp(z[c] - mx);
      const T log_sum = std::log(sum);
      l += static_cast<double>(log_sum + mx - z[y]);
      ++v;
      if (grad) {
        const T s = static_cast<T>(scale);
        for (int64_t c = 0; c < C; ++c) {
          const T p = std::exp(z[c] - mx - log_sum);
          grad[i * C + c] = s * (c == y ? p - T(1) : p);
        }
      }
    }
    loss[static_cast<size_t>(ch)] = l;
    valid[static_cast<size_t>(ch)] = v;
  }
  PIXOOD_CHECK(bad < 0, "cross_entropy: label {} of pixel {} is neither a class (0..{}) nor 255", labels[bad], bad,
               C - 1);
  CrossEntropySum out;
  for (int64_t ch = 0; ch < chunks; ++ch) {
    out.loss += loss[static_cast<size_t>(ch)];
    out.valid += valid[static_cast<size_t>(ch)];
  }
  return out;
}

#define PIXOOD_TRAIN_OPS(T)                                                                                         \
  template void linear_forward<T>(const T*, int64_t, int64_t, const T*, const T*, int64_t, T*);                     \
  template void linear_backward<T>(const T*, const T*, int64_t, int64_t, const T*, int64_t, T*, T*, T*);             \
  template void gelu_forward<T>(const T*, int64_t, T*);                                                             \
  template void gelu_backward<T>(const T*, const T*, int64_t, T*);                                                  \
  template void BilinearUpsampler::forward<T>(const T*, int, T*, std::vector<T>&) const;                            \
  template void BilinearUpsampler::backward<T>(const T*, int, T*, std::vector<T>&) const;                           \
  template CrossEntropySum cross_entropy<T>(const T*, const uint8_t*, int64_t, int, T*, double);
PIXOOD_TRAIN_OPS(float)
PIXOOD_TRAIN_OPS(double)
#undef PIXOOD_TRAIN_OPS

}  // namespace pixood
