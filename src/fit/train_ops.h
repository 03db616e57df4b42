// Training operators with backward passes for `pixood fit`: GEMM, Linear, exact GELU, channels-last bilinear
// upsampling (align_corners=False), cross-entropy with ignore label. Float is the fit; double is for the checks.
#pragma once
#include <cstdint>
#include <vector>

#include "backend/resample.h"
#include "data/training_dataset.h"

namespace pixood {

// Row-major c[m, n] = alpha · op(a) · op(b) + beta · c, op(x) = xᵀ when trans_*. Float runs on oneDNN's sgemm;
// double on a plain loop (only the gradient checks use it).
template <class T>
void gemm(bool trans_a, bool trans_b, int64_t m, int64_t n, int64_t k, T alpha, const T* a, int64_t lda,
          const T* b, int64_t ldb, T beta, T* c, int64_t ldc);

// y [rows, out] = x [rows, in] · wᵀ + b, w [out, in] (PyTorch Linear layout), b [out] or null.
template <class T>
void linear_forward(const T* x, int64_t rows, int64_t in, const T* w, const T* b, int64_t out, T* y);
// Given dy = ∂L/∂y: dw = dyᵀ x (overwritten), db = Σ_rows dy (overwritten, when non-null), dx = dy · w
// (overwritten, when non-null).
template <class T>
void linear_backward(const T* x, const T* dy, int64_t rows, int64_t in, const T* w, int64_t out, T* dw, T* db, T* dx);

// gelu(x) = x · Φ(x) = 0.5 x (1 + erf(x / √2)) (torch.nn.GELU(), approximate="none").
template <class T>
void gelu_forward(const T* x, int64_t n, T* y);
// dx = dy · (Φ(x) + x φ(x)); dx may alias dy.
template <class T>
void gelu_backward(const T* x, const T* dy, int64_t n, T* dx);

// F.interpolate(mode="bilinear", align_corners=False, size=(out_h, out_w)) on channels-last data [h, w, C] →
// [out_h, out_w, C], separable (rows of the input resampled along x, then along y), as PyTorch weighs the four
// taps. backward is the transposed map, written as a gather over precomputed inverse taps so that it runs in
// parallel without atomics and sums in a fixed order.
class BilinearUpsampler {
 public:
  BilinearUpsampler(int in_h, int in_w, int out_h, int out_w);
  int in_h() const { return rows_.in; }
  int in_w() const { return cols_.in; }
  int out_h() const { return rows_.out; }
  int out_w() const { return cols_.out; }
  // scratch is resized to in_h · out_w · channels.
  template <class T>
  void forward(const T* in, int channels, T* out, std::vector<T>& scratch) const;
  // din [in_h, in_w, C] = Aᵀ dout, A the forward map.
  template <class T>
  void backward(const T* dout, int channels, T* din, std::vector<T>& scratch) const;

 private:
  struct Inverse {  // input i is read by outputs out[first[i] .. first[i+1]) with weights weight[...]
    std::vector<int> first, out;
    std::vector<float> weight;
  };
  static Inverse invert(const ResampleAxis& axis);
  ResampleAxis rows_, cols_;
  Inverse inv_rows_, inv_cols_;
};

// Sum over rows with a label other than 255 of −log softmax(logits)[label]; logits [n, C] row-major.
struct CrossEntropySum {
  double loss = 0;
  int64_t valid = 0;
};
// When grad is non-null it receives scale · (softmax − onehot(label)) per valid row and 0 per ignored row; grad may
// alias logits. torch.nn.CrossEntropyLoss(ignore_index=255) is loss / valid with scale = 1 / valid over the batch.
// Labels must be < C or 255. Sums are taken over fixed chunks in order: the same for every thread count.
template <class T>
CrossEntropySum cross_entropy(const T* logits, const uint8_t* labels, int64_t n, int classes, T* grad, double scale);

}  // namespace pixood
