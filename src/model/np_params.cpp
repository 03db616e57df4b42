// N-P model fitting: class Gaussians, the OOD reference, calibration tables (the original's procedure), compaction.
#include "model/np_params.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <limits>

#include "core/check.h"
#include "core/rng.h"
#include "model/np_density.h"

namespace pixood {

namespace {

constexpr int kOodDraws = 10000;

// np.linspace(start, stop, num) for float64: j * step + start, the last node exactly stop.
std::vector<double> numpy_linspace(double start, double stop, int num) {
  std::vector<double> v(static_cast<size_t>(num));
  const double div = num - 1, delta = stop - start, step = delta / div;
  for (int j = 0; j < num; ++j) {
    double y = static_cast<double>(j);
    if (step == 0) {
      y = y / div * delta;
    } else {
      y *= step;
    }
    v[static_cast<size_t>(j)] = y + start;
  }
  v.back() = stop;
  return v;
}

// A grid node: key = sort_key(r), p = the class density.
struct Node {
  uint64_t key;
  double p;
};

// NumPy's pairwise summation (np.sum of a float64 array), bit for bit, of the nodes' p.
double numpy_pairwise_sum(const Node* a, int64_t n) {
  if (n < 8) {
    double res = -0.0;
    for (int64_t i = 0; i < n; ++i) res += a[i].p;
    return res;
  }
  if (n <= 128) {
    double r[8];
    for (int j = 0; j < 8; ++j) r[j] = a[j].p;
    int64_t i = 8;
    for (; i < n - (n % 8); i += 8)
      for (int j = 0; j < 8; ++j) r[j] += a[i + j].p;
    double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) res += a[i].p;
    return res;
  }
  int64_t n2 = n / 2;
  n2 -= n2 % 8;
  return numpy_pairwise_sum(a, n2) + numpy_pairwise_sum(a + n2, n - n2);
}

// r >= 0, +inf or NaN: its bit pattern orders like the value; every NaN maps after +inf (np.argsort's order).
uint64_t sort_key(double r) {
  if (std::isnan(r)) return 0x7ff8000000000000ULL;
  uint64_t k;
  std::memcpy(&k, &r, sizeof k);
  return k;
}

double key_ratio(uint64_t k) {
  double r;
  std::memcpy(&r, &k, sizeof r);
  return r;
}

// Stable sort by key: one counting-sort pass on the top 20 bits (sign, exponent, 8 mantissa bits), then a stable
// sort inside each bucket (tens of nodes each for realistic ratios; threaded). Stable, so nodes of equal r stay
// in grid order.
void sort_by_key(std::vector<Node>& nodes) {
  constexpr int kShift = 44;
  constexpr size_t kBuckets = size_t{1} << (64 - kShift);
  const size_t n = nodes.size();
  std::vector<uint32_t> start(kBuckets + 1, 0);
  for (const Node& nd : nodes) ++start[(nd.key >> kShift) + 1];
  for (size_t b = 0; b < kBuckets; ++b) start[b + 1] += start[b];
  std::vector<Node> sorted(n);
  {
    std::vector<uint32_t> next(start.begin(), start.end() - 1);
    for (const Node& nd : nodes) sorted[next[nd.key >> kShift]++] = nd;
  }
  const auto by_key = [](const Node& a, const Node& b) { return a.key < b.key; };
  const int64_t buckets = static_cast<int64_t>(kBuckets);
#pragma omp parallel for schedule(dynamic, 256)
  for (int64_t b = 0; b < buckets; ++b) {
    const size_t lo = start[static_cast<size_t>(b)], hi = start[static_cast<size_t>(b) + 1];
    if (hi - lo > 1) std::stable_sort(sorted.data() + lo, sorted.data() + hi, by_key);
  }
  nodes.swap(sorted);
}

void check_finite_inputs(const float* v, int64_t count, const char* what) {
  for (int64_t i = 0; i < count; ++i)
    PIXOOD_CHECK(std::isfinite(v[i]), "N-P fit: {} entry {} is not finite ({})", what, i, v[i]);
}

// The (logit, sim) pairs of class c on the patches labelled c, into `l` and `s`; a class without one is an error.
void class_pairs(const float* logits, const float* sims, const uint8_t* labels, int64_t n, int classes, int c,
                 std::vector<double>& l, std::vector<double>& s) {
  l.clear();
  s.clear();
  for (int64_t i = 0; i < n; ++i) {
    if (labels[i] != c) continue;
    l.push_back(logits[i * classes + c]);
    s.push_back(sims[i * classes + c]);
  }
  PIXOOD_CHECK(!l.empty(), "N-P fit: class {} has no training patches", c);
}

}  // namespace

Gaussian2 fit_gaussian(std::span<const double> logits, std::span<const double> sims) {
  PIXOOD_CHECK(logits.size() == sims.size(), "fit_gaussian: {} logits but {} sims", logits.size(), sims.size());
  const size_t n = logits.size();
  PIXOOD_CHECK(n >= 2, "fit_gaussian: needs at least 2 patches, got {}", n);
  double s0 = 0, s1 = 0;
  for (size_t i = 0; i < n; ++i) {
    s0 += logits[i];
    s1 += sims[i];
  }
  Gaussian2 g;
  g.mean[0] = s0 / static_cast<double>(n);
  g.mean[1] = s1 / static_cast<double>(n);
  double c00 = 0, c01 = 0, c11 = 0;
  for (size_t i = 0; i < n; ++i) {
    const double d0 = logits[i] - g.mean[0], d1 = sims[i] - g.mean[1];
    c00 += d0 * d0;
    c01 += d0 * d1;
    c11 += d1 * d1;
  }
  const double inv = 1.0 / static_cast<double>(n - 1);  // np.cov multiplies by 1 / (N - 1)
  g.cov[0][0] = c00 * inv;
  g.cov[0][1] = g.cov[1][0] = c01 * inv;
  g.cov[1][1] = c11 * inv;
  return g;
}

double quantile_linear(std::vector<double> values, double q) {
  PIXOOD_CHECK(!values.empty(), "quantile of an empty set");
  PIXOOD_CHECK(q >= 0 && q <= 1, "quantile {} is outside [0, 1]", q);
  std::sort(values.begin(), values.end());
  const double h = static_cast<double>(values.size() - 1) * q;
  const double lo = std::floor(h), g = h - lo;
  const size_t i = static_cast<size_t>(lo);
  const double a = values[i], b = values[std::min(i + 1, values.size() - 1)];
  const double d = b - a;
  return g >= 0.5 ? b - d * (1 - g) : a + d * g;
}

OodScales ood_scales(const float* logits, const float* sims, const uint8_t* labels, int64_t n, int classes) {
  OodScales out;
  std::vector<double> l, s;
  for (int c = 0; c < classes; ++c) {
    class_pairs(logits, sims, labels, n, classes, c, l, s);
    out.logit_q90.push_back(quantile_linear(l, 0.9));
    out.sim_q90.push_back(quantile_linear(s, 0.9));
  }
  double ql = 0, qs = 0;
  for (int c = 0; c < classes; ++c) {
    ql += out.logit_q90[static_cast<size_t>(c)];
    qs += out.sim_q90[static_cast<size_t>(c)];
  }
  out.sigma_logit = ql / classes / 4.0;
  out.sigma_sim = qs / classes / 8.0;
  return out;
}

Gaussian2 make_ood_reference(double sigma_logit, double sigma_sim, uint64_t seed) {
  PIXOOD_CHECK(std::isfinite(sigma_logit) && sigma_logit > 0,
               "N-P fit: OOD logit scale must be positive and finite, got {} (mean q90 of the class logits / 4)",
               sigma_logit);
  PIXOOD_CHECK(std::isfinite(sigma_sim) && sigma_sim > 0,
               "N-P fit: OOD sim scale must be positive and finite, got {} (mean q90 of the class sims / 8)",
               sigma_sim);
  Rng rng(seed);
  std::vector<double> l(kOodDraws), s(kOodDraws);
  for (double& v : l) v = sigma_logit * rng.normal();
  for (double& v : s) v = sigma_sim * rng.normal();
  Gaussian2 g = fit_gaussian(l, s);
  g.mean[0] = g.mean[1] = 0;  // the reference is centred at the origin; only its covariance is sampled
  return g;
}

void check_gaussian(const Gaussian2& g, const std::string& what) {
  const double a = g.cov[0][0], b = g.cov[0][1], c = g.cov[1][1];
  PIXOOD_CHECK(std::isfinite(g.mean[0]) && std::isfinite(g.mean[1]) && std::isfinite(a) && std::isfinite(b) &&
                   std::isfinite(c) && std::isfinite(g.cov[1][0]),
               "{}: mean/covariance not finite", what);
  PIXOOD_CHECK(std::abs(b - g.cov[1][0]) <= 1e-12 * std::max(std::abs(b), std::abs(g.cov[1][0])),
               "{}: covariance is not symmetric ({} vs {})", what, b, g.cov[1][0]);
  // Eigenvalues of [[a, b], [b, c]].
  const double mid = 0.5 * (a + c), rad = std::hypot(0.5 * (a - c), b);
  const double lmax = mid + rad, lmin = (a * c - b * b) / lmax;
  const double eps = 1e6 * DBL_EPSILON * std::abs(lmax);
  PIXOOD_CHECK(lmax > 0 && lmin > eps,
               "{}: covariance [[{}, {}], [{}, {}]] is singular or not positive definite (eigenvalues {}, {})", what, a,
               b, b, c, lmin, lmax);
}

void check_table(const CalibrationTable& t, const std::string& what) {
  PIXOOD_CHECK(!t.x.empty(), "{}: calibration table is empty", what);
  PIXOOD_CHECK(t.x.size() == t.y.size(), "{}: calibration table has {} x but {} y", what, t.x.size(), t.y.size());
  for (size_t i = 0; i < t.x.size(); ++i) {
    PIXOOD_CHECK(std::isfinite(t.x[i]) && t.x[i] > 0, "{}: calibration table x[{}] = {} is not finite and > 0", what, i,
                 t.x[i]);
    PIXOOD_CHECK(i == 0 || t.x[i] > t.x[i - 1], "{}: calibration table x is not strictly increasing at {} ({} <= {})",
                 what, i, t.x[i], t.x[i - 1]);
    // The original's y_last can exceed 1 by rounding (~1e-15).
    PIXOOD_CHECK(t.y[i] >= 0 && t.y[i] <= 1 + 1e-9, "{}: calibration table y[{}] = {} is outside [0, 1]", what, i,
                 t.y[i]);
    PIXOOD_CHECK(i == 0 || t.y[i] >= t.y[i - 1], "{}: calibration table y decreases at {} ({} < {})", what, i, t.y[i],
                 t.y[i - 1]);
  }
}

void check_np_model(const NpParams& model) {
  const size_t classes = model.classes.size();
  PIXOOD_CHECK(classes > 0, "N-P model: no classes");
  PIXOOD_CHECK(model.tables.size() == classes, "N-P model: {} classes but {} calibration tables", classes,
               model.tables.size());
  check_gaussian(model.ood, "N-P model: OOD reference");
  for (size_t c = 0; c < classes; ++c) {
    check_gaussian(model.classes[c], fmt::format("N-P model: class {}", c));
    check_table(model.tables[c], fmt::format("N-P model: class {}", c));
  }
  const LutGrid& g = model.lut;
  if (!g.values.empty()) {
    PIXOOD_CHECK(g.n_logit >= 2 && g.n_sim >= 2, "N-P model: LUT grid {}x{} needs at least 2 nodes per axis", g.n_sim,
                 g.n_logit);
    PIXOOD_CHECK(std::isfinite(g.logit_min) && std::isfinite(g.logit_max) && g.logit_max > g.logit_min &&
                     std::isfinite(g.sim_min) && std::isfinite(g.sim_max) && g.sim_max > g.sim_min,
                 "N-P model: LUT range logit [{}, {}], sim [{}, {}] is empty or not finite", g.logit_min, g.logit_max,
                 g.sim_min, g.sim_max);
    const size_t want = classes * static_cast<size_t>(g.n_sim) * static_cast<size_t>(g.n_logit);
    PIXOOD_CHECK(g.values.size() == want, "N-P model: LUT has {} values, expected [{}, {}, {}] = {}", g.values.size(),
                 classes, g.n_sim, g.n_logit, want);
  }
}

CalibrationTable build_calibration_table(const Gaussian2& cls, const Gaussian2& ood, double max_logit, int grid_n) {
  check_gaussian(cls, "calibration table: class Gaussian");
  check_gaussian(ood, "calibration table: OOD Gaussian");
  PIXOOD_CHECK(grid_n >= 2 && grid_n <= 46340, "calibration table: grid_n must be in [2, 46340], got {}", grid_n);
  PIXOOD_CHECK(std::isfinite(max_logit), "calibration table: max logit {} is not finite", max_logit);
  const std::vector<double> la = numpy_linspace(-max_logit - 5, max_logit + 5, grid_n);
  const std::vector<double> sa = numpy_linspace(0.0, 1.0, grid_n);
  const LogDensity2 dc(cls), dood(ood);
  const int64_t n = static_cast<int64_t>(grid_n) * grid_n;
  std::vector<Node> nodes(static_cast<size_t>(n));
#pragma omp parallel for schedule(static)
  for (int i = 0; i < grid_n; ++i) {
    for (int j = 0; j < grid_n; ++j) {
      const size_t idx = static_cast<size_t>(i) * static_cast<size_t>(grid_n) + static_cast<size_t>(j);
      const double l = la[static_cast<size_t>(j)], s = sa[static_cast<size_t>(i)];
      const double pc = std::exp(dc(l, s)), po = std::exp(dood(l, s));
      nodes[idx] = {sort_key(pc / po), pc};
    }
  }
  const double total = numpy_pairwise_sum(nodes.data(), n);  // grid order, as np.sum(p_c)
  // Stable order: equal r keep grid order. The original's np.argsort is not stable, but its choice among tied
  // nodes only changes y where tied nodes differ in p: at r = 0 all have p = 0, at r = +inf the walk stops,
  // and any other exact tie of two float64 ratios is a coincidence of measure zero.
  sort_by_key(nodes);

  CalibrationTable t;
  t.x.reserve(static_cast<size_t>(n));
  t.y.reserve(static_cast<size_t>(n));
  double y = 0;
  for (int64_t i = 1; i < n; ++i) {
    const double r1 = key_ratio(nodes[static_cast<size_t>(i)].key),
                 r0 = key_ratio(nodes[static_cast<size_t>(i - 1)].key);
    if (!std::isfinite(r1)) break;
    if (r1 == r0) continue;
    const double x = 0.5 * (r1 + r0);
    if (!std::isfinite(x)) break;
    y += nodes[static_cast<size_t>(i)].p;
    if (x <= 0) continue;
    if (!t.x.empty() && x <= t.x.back()) {
      t.y.back() = y;
      continue;
    }
    t.x.push_back(x);
    t.y.push_back(y);
  }
  PIXOOD_CHECK(!t.x.empty() && total > 0,
               "calibration table: no finite ratio on the {}x{} grid (class density or OOD density underflows "
               "everywhere)",
               grid_n, grid_n);
  for (double& v : t.y) v /= total;
  return t;
}

CalibrationTable compact_table(const CalibrationTable& full, double max_error) {
  check_table(full, "compact_table");
  PIXOOD_CHECK(std::isfinite(max_error) && max_error >= 0, "compact_table: max_error {} must be >= 0", max_error);
  // Slack for the rounding of the interpolation itself (values <= 1, so ~1e-16 absolute).
  const double e = max_error * (1 - 1e-3);
  const size_t n = full.x.size();
  CalibrationTable out;
  double ax = 0, ay = 0;
  size_t i = 0;
  while (i < n) {
    double lo = -std::numeric_limits<double>::infinity(), hi = std::numeric_limits<double>::infinity();
    size_t best = i;
    for (size_t j = i; j < n; ++j) {
      const double dx = full.x[j] - ax, s = (full.y[j] - ay) / dx;
      if (s >= lo && s <= hi) best = j;
      lo = std::max(lo, (full.y[j] - e - ay) / dx);
      hi = std::min(hi, (full.y[j] + e - ay) / dx);
      if (lo > hi) break;
    }
    out.x.push_back(full.x[best]);
    out.y.push_back(full.y[best]);
    ax = full.x[best];
    ay = full.y[best];
    i = best + 1;
  }
  return out;
}

double table_value(const CalibrationTable& t, double r) {
  if (std::isnan(r)) return r;
  const std::vector<double>& x = t.x;
  const std::vector<double>& y = t.y;
  if (r >= x.back()) return y.back();
  const size_t k = static_cast<size_t>(std::upper_bound(x.begin(), x.end(), r) - x.begin());  // x[k-1] <= r < x[k]
  if (k == 0) {
    if (r <= 0) return 0;  // np.interp: r == xp[0] = 0 -> fp[0]
    return y[0] / x[0] * r;
  }
  if (x[k - 1] == r) return y[k - 1];
  const double slope = (y[k] - y[k - 1]) / (x[k] - x[k - 1]);
  return slope * (r - x[k - 1]) + y[k - 1];
}

NpParams fit_np_model(const float* logits, const float* sims, const uint8_t* labels, int64_t n, int classes,
                     uint64_t seed, int grid_n, std::optional<Gaussian2> ood, double table_max_error) {
  PIXOOD_CHECK(classes > 0 && classes < 255, "N-P fit: classes must be in [1, 254], got {}", classes);
  PIXOOD_CHECK(n > 0, "N-P fit: no training patches");
  PIXOOD_CHECK(logits && sims && labels, "N-P fit: null input");
  PIXOOD_CHECK(std::isfinite(table_max_error) && table_max_error >= 0, "N-P fit: table_max_error {} must be >= 0",
               table_max_error);
  check_finite_inputs(logits, n * classes, "logits");
  check_finite_inputs(sims, n * classes, "sims");
  for (int64_t i = 0; i < n; ++i)
    PIXOOD_CHECK(labels[i] == 255 || labels[i] < classes,
                 "N-P fit: label {} of patch {} is neither a class (0..{}) nor 255 (ignore)", labels[i], i,
                 classes - 1);
  // Whole array, as the original's np.max(logits).
  const double max_logit = *std::max_element(logits, logits + n * classes);

  NpParams model;
  if (ood) {
    model.ood = *ood;
  } else {
    const OodScales sc = ood_scales(logits, sims, labels, n, classes);
    model.ood = make_ood_reference(sc.sigma_logit, sc.sigma_sim, seed);
  }
  check_gaussian(model.ood, "N-P fit: OOD reference");
  std::vector<double> l, s;
  for (int c = 0; c < classes; ++c) {
    class_pairs(logits, sims, labels, n, classes, c, l, s);
    PIXOOD_CHECK(l.size() >= 2, "N-P fit: class {} has only 1 training patch (a covariance needs 2)", c);
    const Gaussian2 g = fit_gaussian(l, s);
    check_gaussian(g, fmt::format("N-P fit: class {} ({} patches)", c, l.size()));
    model.classes.push_back(g);
    CalibrationTable t = build_calibration_table(g, model.ood, max_logit, grid_n);
    model.tables.push_back(table_max_error > 0 ? compact_table(t, table_max_error) : std::move(t));
  }
  model.lut = build_lut(model, -max_logit - 5, max_logit + 5);
  return model;
}

}  // namespace pixood
