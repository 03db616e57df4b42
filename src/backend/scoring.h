// Neyman-Pearson scoring stage: score_all[p, c] = F_c(r_c(z_pc)), z_pc = (logit[p, c], sim[p, c]), in the three
// variants of the paper (baseline, exact log-space, grid LUT), each with a plain reference and a fast path.
#pragma once
#include <cstdint>
#include <string_view>
#include <vector>

#include "core/tensor.h"
#include "model/np_params.h"
#include "pixood/options.h"

namespace pixood {

// "baseline": float64 linear-space densities (SciPy's pdf), r = p_c / p_ood, table lookup linear in r, as the
//   original. Where the original's r is +inf or NaN (p_ood underflows to 0) r is recomputed in log space
//   (exp(log p_c - log p_ood)); beyond the table (incl. overflow to +inf) the score is the last y. The original
//   gives 1 at r = +inf (np.interp's +inf node) and NaN at 0/0.
// "exact": float32 log space (the paper's searchsorted variant): log r = log p_c - log p_ood with S^-1 and
//   log|S| precomputed, binary search in float32 log x, interpolation linear in r evaluated without overflow;
//   log r past the last x gives the last y, below the first x y_0 r / x_0 (-> 0). Never NaN/inf for finite
//   inputs (|logit|, |sim| beyond 1e9 are clamped there, where every score has long saturated).
// "lut": bilinear interpolation in the model's LutGrid (align_corners = true, border clamp).
// Non-finite inputs give NaN in every variant.


// The exact variant's float32 terms for class c, as NpScorer evaluates them (for exporters that bake them):
// log r = 0.5 (qo - qc) + (g0 d0 + g1 d1) + c0 with d = z - (m0, m1), qc = w0 (d0 - k d1)^2 + w1 d1^2,
// qo = wo0 (d0 - ko d1)^2 + wo1 d1^2; the table as log x, y and inv_seg[j] = 1 / expm1(log_x[j] - log_x[j+1])
// (0 where the float32 logs are equal).
struct ExactClassTerms {
  float m0, m1, k, w0, w1, ko, wo0, wo1, g0, g1, c0;
  std::vector<float> log_x, y, inv_seg;
};
ExactClassTerms exact_class_terms(const NpParams& model, int c);

// Reference implementations (the oracles): plain loops, class by class like the original, no precomputed
// tables beyond what the variant defines. logits, sims, scores: [patches, C] row-major, C = model classes.
void score_reference(const NpParams& model, Scoring variant, const float* logits, const float* sims,
                     int64_t patches, float* scores);
// The baseline reference in float64 (what the parity tests compare with the original at 1e-9). Densities as
// SciPy computes them: eigendecomposition whitening, logpdf then exp.
void score_baseline_reference(const NpParams& model, const float* logits, const float* sims, int64_t patches,
                              double* scores);

// Fast implementations: per-class constants precomputed at construction (which validates the model), threaded
// over blocks of patches (the pool, core/thread_pool.h) and all classes per patch.
// NpScorer's precomputed constants as flat arrays (what a device backend uploads): per class, its exact-variant
// float32 constants (m0, m1, k, w0, w1, ko, wo0, wo1, g0, g1, c0) and log-space table, its baseline float64
// constants (m0, m1, k, w0, w1, log_norm) and table; tables concatenated, class c's at offsets[c] .. offsets[c + 1].
struct NpScorerTables {
  int classes = 0;
  std::vector<float> exact_class, log_x, y32, inv_seg;
  std::vector<int> offsets32;
  std::vector<double> class64, ood64, x64, y64;
  std::vector<int> offsets64;
  // The LUT (empty without one) and its float32 geometry as score_lut reads it.
  std::vector<float> lut;
  int n_logit = 0, n_sim = 0;
  float logit0 = 0, sim0 = 0, logit_scale = 0, sim_scale = 0;
};

class NpScorer {
 public:
  explicit NpScorer(const NpParams& model);
  NpScorerTables tables() const;

  int classes() const { return classes_; }
  bool has_lut() const { return !lut_.empty(); }

  void score(Scoring variant, const float* logits, const float* sims, int64_t patches, float* scores) const;
  // Baseline with float64 output.
  void score_baseline(const float* logits, const float* sims, int64_t patches, double* scores) const;
  // logits, sims: [P, C] F32 tensors; returns scores [P, C] F32.
  Tensor score(Scoring variant, const Tensor& logits, const Tensor& sims) const;

 private:
  // Search layout: x padded with +inf to a multiple of kSearchStride, top[b] = x[b * kSearchStride] (a small,
  // cache-resident first level); n = the real breakpoints.
  static constexpr size_t kSearchStride = 64;
  struct Table64 {
    std::vector<double> x, y, top;
    size_t n = 0;
  };
  struct Table32 {
    std::vector<float> log_x, y, inv_seg, top;  // inv_seg[k] = 1 / expm1(log_x[k] - log_x[k+1]) (0 if equal)
    size_t n = 0;
  };
  struct Class64 {
    double m0, m1, k, w0, w1, log_norm;
  };
  // Float32 constants of log r for one class, centred at the class mean (see make_exact_class in the .cpp).
  struct Class32 {
    float m0, m1, k, w0, w1, ko, wo0, wo1, g0, g1, c0;
  };
  friend struct ExactAccess;

  void score_exact(const float* logits, const float* sims, int64_t patches, float* scores) const;
  void score_lut(const float* logits, const float* sims, int64_t patches, float* scores) const;

  int classes_ = 0;
  std::vector<Class64> c64_;
  Class64 ood64_{};
  std::vector<Table64> t64_;
  std::vector<Class32> c32_;
  std::vector<Table32> t32_;
  LutGrid lut_geom_;
  std::vector<float> lut_;
};

}  // namespace pixood
