// N-P scoring: reference and fast implementations of the baseline, exact (float32 log-space) and LUT variants.
#include "backend/scoring.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "backend/checks.h"
#include "core/check.h"
#include "core/thread_pool.h"
#include "model/np_density.h"

namespace pixood {

namespace {

// The padded search layout of NpScorer: x padded with +inf to a multiple of `stride`, top[b] = x[b * stride].
template <class T>
void pad_for_search(std::vector<T>& x, std::vector<T>& top, size_t stride) {
  top.clear();
  for (size_t i = 0; i < x.size(); i += stride) top.push_back(x[i]);
  x.resize(top.size() * stride, std::numeric_limits<T>::infinity());
}

// Batched branchless binary search (the paper's searchsorted): k[g] = min(n, #{x <= v[g]}) for g < count, all
// searches in lockstep so their dependent loads overlap. First over top, then within the selected stride-long
// block. Each level keeps "all entries before base are <= v"; NaN compares false and gives 0.
template <class T>
void count_le_batch(const T* x, size_t n, const std::vector<T>& top, size_t stride, const T* v, size_t count,
                    size_t* k) {
  constexpr size_t kGroup = 16;
  const size_t m = top.size();
  for (size_t g0 = 0; g0 < count; g0 += kGroup) {
    const size_t gn = std::min(kGroup, count - g0);
    const T* vv = v + g0;
    size_t base[kGroup];
    for (size_t g = 0; g < gn; ++g) base[g] = 0;
    for (size_t len = m; len > 1;) {
      const size_t half = len / 2;
      for (size_t g = 0; g < gn; ++g) base[g] += top[base[g] + half - 1] <= vv[g] ? half : 0;
      len -= half;
    }
    // Block = (#top <= v) - 1; with no top entry <= v the answer is 0, which block 0's search also gives.
    for (size_t g = 0; g < gn; ++g) {
      const size_t kb = base[g] + (top[base[g]] <= vv[g] ? 1 : 0);
      base[g] = kb > 0 ? (kb - 1) * stride : 0;
    }
    size_t off[kGroup];
    for (size_t g = 0; g < gn; ++g) off[g] = base[g];
    for (size_t len = stride; len > 1;) {
      const size_t half = len / 2;
      for (size_t g = 0; g < gn; ++g) off[g] += x[off[g] + half - 1] <= vv[g] ? half : 0;
      len -= half;
    }
    for (size_t g = 0; g < gn; ++g) k[g0 + g] = std::min(n, off[g] + (x[off[g]] <= vv[g] ? 1 : 0));
  }
}

// Below this many scores the fast paths run on one thread (a parallel region costs more than the work; a LUT
// score costs ~5 ns, a table search ~50).
constexpr int64_t kParallelMinScores = 8192, kParallelMinScoresLut = 1 << 17;
// The table-search variants walk patch blocks class by class, so one class's table stays in cache.
constexpr int64_t kPatchBlock = 256;

// np.interp on [0, x..., +inf] -> [0, y..., 1] given k = min(n, #{x <= r}), with the last y at and beyond x_last.
inline double interp_at(const double* x, const double* y, size_t n, size_t k, double r) {
  if (std::isnan(r)) return r;
  if (k == n) return y[n - 1];
  if (k == 0) return r <= 0 ? 0.0 : y[0] / x[0] * r;
  if (x[k - 1] == r) return y[k - 1];
  const double slope = (y[k] - y[k - 1]) / (x[k] - x[k - 1]);
  return slope * (r - x[k - 1]) + y[k - 1];
}

// Float32 log-space interpolation on log x: t = (r - x_j) / (x_k - x_j) = e^(lr - lx_k) (1 - e^-(lr - lx_j)) /
// (1 - e^-(lx_k - lx_j)): every factor <= 1, so nothing overflows however wide the segment.
inline float exact_at(const float* lx, const float* y, const float* inv_seg, size_t n, size_t k, float lr) {
  if (k == n) return y[n - 1];
  if (k == 0) return y[0] * std::exp(lr - lx[0]);
  const size_t j = k - 1;
  const float a = lr - lx[j], b = lr - lx[k];
  const float t = std::clamp(std::exp(b) * std::expm1(-a) * inv_seg[j], 0.0f, 1.0f);
  return y[j] + t * (y[k] - y[j]);
}

inline double lut_axis(double v, double lo, double hi, int n, int& i0) {
  double u = (v - lo) / (hi - lo) * (n - 1);
  // Written so that a NaN position clamps too (std::max(NaN, 0) is NaN, and casting it to int is undefined).
  u = u > 0 ? std::min(u, static_cast<double>(n - 1)) : 0.0;
  i0 = std::min(static_cast<int>(u), n - 2);
  return u - i0;
}

// Exact-variant inputs beyond this are clamped: the scores saturate long before, and the squared distances stay
// finite in float32 for any covariance check_gaussian accepts.
constexpr float kExactInputLimit = 1e9f;

inline float clamp_input(float v) { return std::clamp(v, -kExactInputLimit, kExactInputLimit); }

}  // namespace

// log r = log p_c - log p_ood in float32, both log N = -0.5 (d_M^2 + 2 log 2pi + log|S|) with S^-1 and log|S|
// precomputed; the 2 log 2pi cancel. Centred at the class mean, dz = z - m_c, so that in-cloud points only
// meet small terms: d_ood^2(z) = dz^T P_ood dz + 2 g . dz + C with g = P_ood (m_c - m_ood),
// C = d_ood^2(m_c), hence log r = 0.5 (dz^T P_ood dz - dz^T P_c dz) + g . dz + c0,
// c0 = 0.5 C + 0.5 (log|S_ood| - log|S_c|); each quadratic form through its LDL^T factors (no cancellation).
struct ExactAccess {
  using Class32 = NpScorer::Class32;
  static Class32 make(const Gaussian2& cls, const Gaussian2& ood) {
    const LogDensity2 dc(cls), dood(ood);
    const double a = ood.cov[0][0], b = ood.cov[0][1], c = ood.cov[1][1], det = a * c - b * b;
    const double d0 = cls.mean[0] - ood.mean[0], d1 = cls.mean[1] - ood.mean[1];
    const double g0 = (c * d0 - b * d1) / det, g1 = (a * d1 - b * d0) / det;
    const double c0 = 0.5 * dood.maha(cls.mean[0], cls.mean[1]) + 0.5 * (dood.log_norm - dc.log_norm);
    const auto f = [](double v) { return static_cast<float>(v); };
    return {f(dc.m0), f(dc.m1), f(dc.k), f(dc.w0), f(dc.w1), f(dood.k), f(dood.w0), f(dood.w1), f(g0), f(g1), f(c0)};
  }
  static float log_ratio(const Class32& e, float l, float s) {
    const float d0 = l - e.m0, d1 = s - e.m1;
    float u = d0 - e.k * d1;
    const float qc = e.w0 * u * u + e.w1 * d1 * d1;
    u = d0 - e.ko * d1;
    const float qo = e.wo0 * u * u + e.wo1 * d1 * d1;
    return 0.5f * (qo - qc) + (e.g0 * d0 + e.g1 * d1) + e.c0;
  }
};

namespace {

void check_inputs(const float* logits, const float* sims, int64_t patches, const void* out) {
  PIXOOD_CHECK(patches >= 0, "scoring: negative patch count {}", patches);
  PIXOOD_CHECK(patches == 0 || (logits && sims && out), "scoring: null logits, sims or scores");
}

}  // namespace

void score_baseline_reference(const NpParams& model, const float* logits, const float* sims, int64_t patches,
                              double* scores) {
  check_np_model(model);
  check_inputs(logits, sims, patches, scores);
  const int64_t classes = static_cast<int64_t>(model.classes.size());
  const ScipyGaussian go(model.ood);
  for (int64_t c = 0; c < classes; ++c) {
    const ScipyGaussian gc(model.classes[static_cast<size_t>(c)]);
    const CalibrationTable& t = model.tables[static_cast<size_t>(c)];
    for (int64_t p = 0; p < patches; ++p) {
      const int64_t i = p * classes + c;
      scores[i] = baseline_ref_value(gc, go, t, logits[i], sims[i]);
    }
  }
}

void score_reference(const NpParams& model, Scoring variant, const float* logits, const float* sims,
                     int64_t patches, float* scores) {
  check_np_model(model);
  check_inputs(logits, sims, patches, scores);
  const int64_t classes = static_cast<int64_t>(model.classes.size());
  if (variant == Scoring::Baseline) {
    std::vector<double> out(static_cast<size_t>(patches * classes));
    score_baseline_reference(model, logits, sims, patches, out.data());
    for (size_t i = 0; i < out.size(); ++i) scores[i] = static_cast<float>(out[i]);
    return;
  }
  if (variant == Scoring::Exact) {
    for (int64_t c = 0; c < classes; ++c) {
      const ExactAccess::Class32 e = ExactAccess::make(model.classes[static_cast<size_t>(c)], model.ood);
      const CalibrationTable& t = model.tables[static_cast<size_t>(c)];
      const size_t n = t.x.size();
      std::vector<float> lx(n), y(n), inv(n, 0.0f);
      for (size_t j = 0; j < n; ++j) {
        lx[j] = static_cast<float>(std::log(t.x[j]));
        y[j] = static_cast<float>(t.y[j]);
      }
      for (size_t j = 0; j + 1 < n; ++j)
        if (lx[j + 1] > lx[j]) inv[j] = 1.0f / std::expm1(lx[j] - lx[j + 1]);
      for (int64_t p = 0; p < patches; ++p) {
        const int64_t i = p * classes + c;
        if (!std::isfinite(logits[i]) || !std::isfinite(sims[i])) {
          scores[i] = std::numeric_limits<float>::quiet_NaN();
          continue;
        }
        const float lr = ExactAccess::log_ratio(e, clamp_input(logits[i]), clamp_input(sims[i]));
        const size_t cnt = static_cast<size_t>(std::upper_bound(lx.begin(), lx.end(), lr) - lx.begin());
        scores[i] = exact_at(lx.data(), y.data(), inv.data(), n, cnt, lr);
      }
    }
    return;
  }
  const LutGrid& g = model.lut;
  require_lut(!g.values.empty(), Scoring::Lut, "scoring");
  for (int64_t c = 0; c < classes; ++c) {
    const float* v = g.values.data() + static_cast<size_t>(c) * g.n_sim * g.n_logit;
    for (int64_t p = 0; p < patches; ++p) {
      const int64_t i = p * classes + c;
      if (!std::isfinite(logits[i]) || !std::isfinite(sims[i])) {
        scores[i] = std::numeric_limits<float>::quiet_NaN();
        continue;
      }
      int j0, i0;
      const double fu = lut_axis(logits[i], g.logit_min, g.logit_max, g.n_logit, j0);
      const double fv = lut_axis(sims[i], g.sim_min, g.sim_max, g.n_sim, i0);
      const float* r0 = v + static_cast<size_t>(i0) * g.n_logit + j0;
      const float* r1 = r0 + g.n_logit;
      scores[i] = static_cast<float>((1 - fv) * ((1 - fu) * r0[0] + fu * r0[1]) + fv * ((1 - fu) * r1[0] + fu * r1[1]));
    }
  }
}

NpScorer::NpScorer(const NpParams& model) {
  check_np_model(model);
  classes_ = static_cast<int>(model.classes.size());
  const auto to64 = [](const Gaussian2& g) {
    const LogDensity2 d(g);
    return Class64{d.m0, d.m1, d.k, d.w0, d.w1, d.log_norm};
  };
  ood64_ = to64(model.ood);
  for (int c = 0; c < classes_; ++c) {
    const Class64 d = to64(model.classes[static_cast<size_t>(c)]);
    c64_.push_back(d);
    c32_.push_back(ExactAccess::make(model.classes[static_cast<size_t>(c)], model.ood));
    const CalibrationTable& t = model.tables[static_cast<size_t>(c)];
    Table64 t64{t.x, t.y, {}, t.x.size()};
    pad_for_search(t64.x, t64.top, kSearchStride);
    t64_.push_back(std::move(t64));
    Table32 t32;
    const size_t n = t.x.size();
    t32.log_x.resize(n);
    t32.y.resize(n);
    t32.inv_seg.assign(n, 0.0f);
    for (size_t j = 0; j < n; ++j) {
      t32.log_x[j] = static_cast<float>(std::log(t.x[j]));
      t32.y[j] = static_cast<float>(t.y[j]);
    }
    // Equal float32 logs (near-duplicate x) leave 0: count_le never stops inside such a segment.
    for (size_t j = 0; j + 1 < n; ++j)
      if (t32.log_x[j + 1] > t32.log_x[j]) t32.inv_seg[j] = 1.0f / std::expm1(t32.log_x[j] - t32.log_x[j + 1]);
    t32.n = n;
    pad_for_search(t32.log_x, t32.top, kSearchStride);
    t32_.push_back(std::move(t32));
  }
  if (!model.lut.values.empty()) {
    lut_geom_ = model.lut;
    lut_geom_.values.clear();
    lut_ = model.lut.values;
  }
}

NpScorerTables NpScorer::tables() const {
  NpScorerTables t;
  t.classes = classes_;
  t.offsets32.push_back(0);
  t.offsets64.push_back(0);
  for (int c = 0; c < classes_; ++c) {
    const Class32& e = c32_[static_cast<size_t>(c)];
    t.exact_class.insert(t.exact_class.end(), {e.m0, e.m1, e.k, e.w0, e.w1, e.ko, e.wo0, e.wo1, e.g0, e.g1, e.c0});
    const Table32& a = t32_[static_cast<size_t>(c)];
    t.log_x.insert(t.log_x.end(), a.log_x.begin(), a.log_x.begin() + static_cast<std::ptrdiff_t>(a.n));
    t.y32.insert(t.y32.end(), a.y.begin(), a.y.begin() + static_cast<std::ptrdiff_t>(a.n));
    t.inv_seg.insert(t.inv_seg.end(), a.inv_seg.begin(), a.inv_seg.begin() + static_cast<std::ptrdiff_t>(a.n));
    t.offsets32.push_back(static_cast<int>(t.log_x.size()));
    const Class64& d = c64_[static_cast<size_t>(c)];
    t.class64.insert(t.class64.end(), {d.m0, d.m1, d.k, d.w0, d.w1, d.log_norm});
    const Table64& b = t64_[static_cast<size_t>(c)];
    t.x64.insert(t.x64.end(), b.x.begin(), b.x.begin() + static_cast<std::ptrdiff_t>(b.n));
    t.y64.insert(t.y64.end(), b.y.begin(), b.y.begin() + static_cast<std::ptrdiff_t>(b.n));
    t.offsets64.push_back(static_cast<int>(t.x64.size()));
  }
  t.ood64 = {ood64_.m0, ood64_.m1, ood64_.k, ood64_.w0, ood64_.w1, ood64_.log_norm};
  t.lut = lut_;
  if (!lut_.empty()) {
    t.n_logit = lut_geom_.n_logit;
    t.n_sim = lut_geom_.n_sim;
    t.logit0 = static_cast<float>(lut_geom_.logit_min);
    t.sim0 = static_cast<float>(lut_geom_.sim_min);
    t.logit_scale = static_cast<float>((lut_geom_.n_logit - 1) / (lut_geom_.logit_max - lut_geom_.logit_min));
    t.sim_scale = static_cast<float>((lut_geom_.n_sim - 1) / (lut_geom_.sim_max - lut_geom_.sim_min));
  }
  return t;
}

void NpScorer::score_baseline(const float* logits, const float* sims, int64_t patches, double* scores) const {
  PIXOOD_CHECK(patches >= 0, "scoring: negative patch count {}", patches);
  PIXOOD_CHECK(patches == 0 || (logits && sims && scores), "scoring: null logits, sims or scores");
  const int classes = classes_;
  const Class64 o = ood64_;
  const int64_t blocks = (patches + kPatchBlock - 1) / kPatchBlock;
  parallel_for(blocks, [&](int64_t b) {
    const int64_t p0 = b * kPatchBlock, p1 = std::min(patches, p0 + kPatchBlock);
    const size_t count = static_cast<size_t>(p1 - p0);
    double r[kPatchBlock];
    size_t k[kPatchBlock];
    for (int c = 0; c < classes; ++c) {
      const Class64 d = c64_[static_cast<size_t>(c)];
      const Table64& t = t64_[static_cast<size_t>(c)];
      for (size_t q = 0; q < count; ++q) {
        const int64_t i = (p0 + static_cast<int64_t>(q)) * classes + c;
        const double l = logits[i], s = sims[i];
        double ds = s - d.m1, u = (l - d.m0) - d.k * ds;
        const double lpc = -0.5 * (d.log_norm + (d.w0 * u * u + d.w1 * ds * ds));
        ds = s - o.m1;
        u = (l - o.m0) - o.k * ds;
        const double lpo = -0.5 * (o.log_norm + (o.w0 * u * u + o.w1 * ds * ds));
        r[q] = density_ratio(lpc, lpo);
      }
      count_le_batch(t.x.data(), t.n, t.top, kSearchStride, r, count, k);
      for (size_t q = 0; q < count; ++q)
        scores[(p0 + static_cast<int64_t>(q)) * classes + c] = interp_at(t.x.data(), t.y.data(), t.n, k[q], r[q]);
    }
  }, patches * classes >= kParallelMinScores ? 0 : 1);
}

void NpScorer::score_exact(const float* logits, const float* sims, int64_t patches, float* scores) const {
  const int classes = classes_;
  const int64_t blocks = (patches + kPatchBlock - 1) / kPatchBlock;
  parallel_for(blocks, [&](int64_t b) {
    const int64_t p0 = b * kPatchBlock, p1 = std::min(patches, p0 + kPatchBlock);
    const size_t count = static_cast<size_t>(p1 - p0);
    float lr[kPatchBlock];
    size_t k[kPatchBlock];
    for (int c = 0; c < classes; ++c) {
      const Class32 e = c32_[static_cast<size_t>(c)];
      const Table32& t = t32_[static_cast<size_t>(c)];
      for (size_t q = 0; q < count; ++q) {
        const int64_t i = (p0 + static_cast<int64_t>(q)) * classes + c;
        lr[q] = std::isfinite(logits[i]) && std::isfinite(sims[i])
                    ? ExactAccess::log_ratio(e, clamp_input(logits[i]), clamp_input(sims[i]))
                    : std::numeric_limits<float>::quiet_NaN();  // NaN searches to 0 and interpolates to NaN
      }
      count_le_batch(t.log_x.data(), t.n, t.top, kSearchStride, lr, count, k);
      for (size_t q = 0; q < count; ++q)
        scores[(p0 + static_cast<int64_t>(q)) * classes + c] =
            exact_at(t.log_x.data(), t.y.data(), t.inv_seg.data(), t.n, k[q], lr[q]);
    }
  }, patches * classes >= kParallelMinScores ? 0 : 1);
}

void NpScorer::score_lut(const float* logits, const float* sims, int64_t patches, float* scores) const {
  require_lut(!lut_.empty(), Scoring::Lut, "scoring");
  const int classes = classes_, nl = lut_geom_.n_logit, ns = lut_geom_.n_sim;
  const float l0 = static_cast<float>(lut_geom_.logit_min), s0 = static_cast<float>(lut_geom_.sim_min);
  const float lscale = static_cast<float>((nl - 1) / (lut_geom_.logit_max - lut_geom_.logit_min));
  const float sscale = static_cast<float>((ns - 1) / (lut_geom_.sim_max - lut_geom_.sim_min));
  const float lmax = static_cast<float>(nl - 1), smax = static_cast<float>(ns - 1);
  const size_t plane = static_cast<size_t>(nl) * static_cast<size_t>(ns);
  const float* lut = lut_.data();
  parallel_blocks(patches, 4096, [&](int64_t p0, int64_t p1) {
    for (int64_t p = p0; p < p1; ++p) {
      for (int c = 0; c < classes; ++c) {
        const int64_t i = p * classes + c;
        const float l = logits[i], s = sims[i];
        if (!std::isfinite(l) || !std::isfinite(s)) {
          scores[i] = std::numeric_limits<float>::quiet_NaN();
          continue;
        }
        // NaN-safe clamps: a NaN position (inf * 0) must not reach the int cast below.
        const float lu = (l - l0) * lscale, sv = (s - s0) * sscale;
        const float u = lu > 0.0f ? std::min(lu, lmax) : 0.0f;
        const float v = sv > 0.0f ? std::min(sv, smax) : 0.0f;
        const int j0 = std::min(static_cast<int>(u), nl - 2), i0 = std::min(static_cast<int>(v), ns - 2);
        const float fu = u - static_cast<float>(j0), fv = v - static_cast<float>(i0);
        const float* r0 = lut + static_cast<size_t>(c) * plane + static_cast<size_t>(i0) * nl + j0;
        const float* r1 = r0 + nl;
        const float a = r0[0] + fu * (r0[1] - r0[0]), b = r1[0] + fu * (r1[1] - r1[0]);
        scores[i] = a + fv * (b - a);
      }
    }
  }, patches * classes >= kParallelMinScoresLut ? 0 : 1);
}

void NpScorer::score(Scoring variant, const float* logits, const float* sims, int64_t patches,
                     float* scores) const {
  PIXOOD_CHECK(patches >= 0, "scoring: negative patch count {}", patches);
  PIXOOD_CHECK(patches == 0 || (logits && sims && scores), "scoring: null logits, sims or scores");
  switch (variant) {
    case Scoring::Baseline: {
      std::vector<double> out(static_cast<size_t>(patches) * static_cast<size_t>(classes_));
      score_baseline(logits, sims, patches, out.data());
      for (size_t i = 0; i < out.size(); ++i) scores[i] = static_cast<float>(out[i]);
      return;
    }
    case Scoring::Exact: score_exact(logits, sims, patches, scores); return;
    case Scoring::Lut: score_lut(logits, sims, patches, scores); return;
  }
}

Tensor NpScorer::score(Scoring variant, const Tensor& logits, const Tensor& sims) const {
  for (const auto& [name, t] : {std::pair<const char*, const Tensor*>{"logits", &logits}, {"sims", &sims}}) {
    PIXOOD_CHECK(t->dtype() == DType::F32, "scoring: tensor '{}' must be F32, got {}", name, dtype_name(t->dtype()));
    PIXOOD_CHECK(t->rank() == 2 && t->dim(1) == classes_, "scoring: tensor '{}' must be [P, {}], got {}", name,
                 classes_, shape_str(t->shape()));
  }
  PIXOOD_CHECK(logits.dim(0) == sims.dim(0), "scoring: tensors 'logits' {} and 'sims' {} differ in patches",
               shape_str(logits.shape()), shape_str(sims.shape()));
  Tensor out = Tensor::zeros(DType::F32, logits.shape());
  score(variant, logits.data_as<float>(), sims.data_as<float>(), logits.dim(0), out.mutable_data_as<float>());
  return out;
}

ExactClassTerms exact_class_terms(const NpParams& model, int c) {
  check_np_model(model);
  PIXOOD_CHECK(c >= 0 && c < static_cast<int>(model.classes.size()), "scoring: class {} out of range", c);
  const ExactAccess::Class32 e = ExactAccess::make(model.classes[static_cast<size_t>(c)], model.ood);
  ExactClassTerms t{e.m0, e.m1, e.k, e.w0, e.w1, e.ko, e.wo0, e.wo1, e.g0, e.g1, e.c0, {}, {}, {}};
  const CalibrationTable& table = model.tables[static_cast<size_t>(c)];
  const size_t n = table.x.size();
  t.log_x.resize(n);
  t.y.resize(n);
  t.inv_seg.assign(n, 0.0f);
  for (size_t j = 0; j < n; ++j) {
    t.log_x[j] = static_cast<float>(std::log(table.x[j]));
    t.y[j] = static_cast<float>(table.y[j]);
  }
  for (size_t j = 0; j + 1 < n; ++j)
    if (t.log_x[j + 1] > t.log_x[j]) t.inv_seg[j] = 1.0f / std::expm1(t.log_x[j] - t.log_x[j + 1]);
  return t;
}

}  // namespace pixood
