// Scoring variants: fast vs reference, saturation, LUT geometry, variant agreement in AP, bad input.
#include "backend/scoring.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <limits>

#include "model/np_density.h"
#include "model/np_synthetic.h"
#include "model/random_weights.h"
#include "pixood/error.h"
#include "support/test_support.h"

namespace pixood {
namespace {

constexpr Scoring kVariants[] = {Scoring::Baseline, Scoring::Exact, Scoring::Lut};

using test::expect_error;

// 4 synthetic classes, 400 x 400 calibration grid, tables compacted at 1e-6, 200 x 200 LUT.
const NpParams& test_model() {
  static const NpParams m = [] {
    const NpTrainingData d = make_synthetic_np_training(4, 3000, 21);
    return fit_np_model(d.logits.data(), d.sims.data(), d.labels.data(), d.n, 4, 9, 400);
  }();
  return m;
}

// One draw from a class Gaussian.
void sample(const Gaussian2& g, Rng& rng, float& l, float& s) {
  const double a = g.cov[0][0], b = g.cov[0][1], c = g.cov[1][1];
  const double l00 = std::sqrt(a), l10 = b / l00, l11 = std::sqrt(c - l10 * l10);
  const double z0 = rng.normal(), z1 = rng.normal();
  l = static_cast<float>(g.mean[0] + l00 * z0);
  s = static_cast<float>(g.mean[1] + l10 * z0 + l11 * z1);
}

// Mixed inputs [P, C]: class clouds, the calibration range and beyond, extremes, and LUT nodes / borders.
void random_inputs(const NpParams& m, int64_t patches, uint64_t seed, std::vector<float>& l, std::vector<float>& s) {
  Rng rng(seed);
  const int classes = static_cast<int>(m.classes.size());
  const double lo = m.lut.logit_min, hi = m.lut.logit_max;
  l.resize(static_cast<size_t>(patches * classes));
  s.resize(l.size());
  for (size_t i = 0; i < l.size(); ++i) {
    const double u = rng.uniform();
    if (u < 0.4) {
      sample(m.classes[i % classes], rng, l[i], s[i]);
    } else if (u < 0.7) {
      l[i] = static_cast<float>(lo - 5 + (hi - lo + 10) * rng.uniform());
      s[i] = static_cast<float>(-0.2 + 1.4 * rng.uniform());
    } else if (u < 0.85) {
      l[i] = static_cast<float>((rng.uniform() < 0.5 ? -1 : 1) * (50 + 2000 * rng.uniform()));
      s[i] = static_cast<float>(-5 + 15 * rng.uniform());
    } else {
      const int j = static_cast<int>(rng.uniform() * m.lut.n_logit), k = static_cast<int>(rng.uniform() * m.lut.n_sim);
      l[i] = static_cast<float>(lo + j * (hi - lo) / (m.lut.n_logit - 1));
      s[i] = static_cast<float>(static_cast<double>(k) / (m.lut.n_sim - 1));
    }
  }
}

double max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  double d = 0;
  for (size_t i = 0; i < a.size(); ++i) d = std::max(d, static_cast<double>(std::abs(a[i] - b[i])));
  return d;
}

TEST(Scoring, NamesRoundTrip) {
  for (Scoring v : kVariants) EXPECT_EQ(parse_scoring(name(v)), v);
  EXPECT_EQ(name(Scoring::Lut), "lut");
  expect_error([] { parse_scoring("LUT"); }, "expected baseline, exact or lut");
}

TEST(Scoring, FastMatchesReferenceOnRandomInputs) {
  // Reference: score_reference / score_baseline_reference. Baseline: float64 outputs to 1e-12 (different but
  // exact density factorisations); exact: same float32 formulas, 1e-6; lut: float32 vs float64 bilinear, 1e-6.
  const NpParams& m = test_model();
  const NpScorer scorer(m);
  std::vector<float> l, s;
  const int64_t patches = 6000;
  random_inputs(m, patches, 5, l, s);
  std::vector<double> b_ref(l.size()), b_fast(l.size());
  score_baseline_reference(m, l.data(), s.data(), patches, b_ref.data());
  scorer.score_baseline(l.data(), s.data(), patches, b_fast.data());
  double worst = 0;
  for (size_t i = 0; i < l.size(); ++i) {
    ASSERT_TRUE(std::isfinite(b_fast[i])) << i;
    worst = std::max(worst, std::abs(b_ref[i] - b_fast[i]));
  }
  std::printf("baseline fast vs reference: %.3e\n", worst);
  EXPECT_LE(worst, 1e-12);
  for (Scoring v : kVariants) {
    std::vector<float> ref(l.size()), fast(l.size());
    score_reference(m, v, l.data(), s.data(), patches, ref.data());
    scorer.score(v, l.data(), s.data(), patches, fast.data());
    const double d = max_abs_diff(ref, fast);
    std::printf("%s fast vs reference: %.3e\n", std::string(name(v)).c_str(), d);
    EXPECT_LE(d, v == Scoring::Baseline ? 1e-7 : 1e-6) << name(v);
    for (float x : fast) {
      ASSERT_TRUE(std::isfinite(x));
      ASSERT_GE(x, 0.0f);
      ASSERT_LE(x, 1.0f + 1e-6f);
    }
  }
}

TEST(Scoring, FastMatchesReferenceOnTablesOfEverySize) {
  // Tables cut to 1 .. 129 points (around the search stride of 64, where the padded two-level search changes
  // shape). Reference: score_reference; baseline 1e-12 (float64), exact 1e-6.
  for (size_t n : {1, 2, 3, 63, 64, 65, 128, 129}) {
    NpParams m = test_model();
    for (CalibrationTable& t : m.tables) {
      const size_t start = t.x.size() / 3;  // a middle stretch, so inputs fall below, inside and above it
      t.x = std::vector<double>(t.x.begin() + static_cast<std::ptrdiff_t>(start),
                                t.x.begin() + static_cast<std::ptrdiff_t>(start + n));
      t.y = std::vector<double>(t.y.begin() + static_cast<std::ptrdiff_t>(start),
                                t.y.begin() + static_cast<std::ptrdiff_t>(start + n));
    }
    const NpScorer scorer(m);
    std::vector<float> l, s;
    random_inputs(m, 700, 40 + n, l, s);
    std::vector<double> b_ref(l.size()), b_fast(l.size());
    score_baseline_reference(m, l.data(), s.data(), 700, b_ref.data());
    scorer.score_baseline(l.data(), s.data(), 700, b_fast.data());
    double worst = 0;
    for (size_t i = 0; i < l.size(); ++i) worst = std::max(worst, std::abs(b_ref[i] - b_fast[i]));
    EXPECT_LE(worst, 1e-12) << n << " points";
    std::vector<float> e_ref(l.size()), e_fast(l.size());
    score_reference(m, Scoring::Exact, l.data(), s.data(), 700, e_ref.data());
    scorer.score(Scoring::Exact, l.data(), s.data(), 700, e_fast.data());
    EXPECT_LE(max_abs_diff(e_ref, e_fast), 1e-6) << n << " points";
  }
}

TEST(Scoring, ExactAgreesWithBaselineOnRandomInputs) {
  // Reference: the fast baseline. Exact within 3e-5 (measured 9.8e-6) on the mixed inputs (the parity test holds it to
  // 1e-5 against the original on its points): float32 log r carries ~2e-6 absolute error (ulps of terms ~30-100 off the
  // clouds), and the discretised table has local slopes dF/dlog r up to ~5 where one grid node's mass sits in a
  // narrow gap of r.
  const NpParams& m = test_model();
  const NpScorer scorer(m);
  std::vector<float> l, s;
  random_inputs(m, 6000, 6, l, s);
  std::vector<double> base(l.size());
  std::vector<float> exact(l.size());
  scorer.score_baseline(l.data(), s.data(), 6000, base.data());
  scorer.score(Scoring::Exact, l.data(), s.data(), 6000, exact.data());
  double worst = 0;
  for (size_t i = 0; i < l.size(); ++i) worst = std::max(worst, std::abs(exact[i] - base[i]));
  std::printf("exact vs baseline: %.3e\n", worst);
  EXPECT_LE(worst, 3e-5);
}

TEST(Scoring, ExactSaturatesWithoutNaN) {
  // Along a sweep of (logit, sim) far beyond the data, log r (float64 here) runs from far below log x_0 to far
  // above log x_last. Reference: the table's own limits: y_last (as float32) above, y_0 r / x_0 below (0 once
  // it underflows; relative tolerance from float32 log r: a few ulps of the squared distances), never NaN/inf;
  // extreme finite inputs (1e30, FLT_MAX) stay finite too.
  const NpParams& m = test_model();
  const NpScorer scorer(m);
  const int classes = scorer.classes();
  std::vector<float> l, s;
  for (double lv = -3000; lv <= 3000; lv += 7.3)
    for (double sv : {-20.0, -1.0, 0.0, 0.5, 1.0, 3.0, 20.0}) {
      l.insert(l.end(), classes, static_cast<float>(lv));
      s.insert(s.end(), classes, static_cast<float>(sv));
    }
  for (float big : {1e30f, -1e30f, FLT_MAX, -FLT_MAX, 1e9f, -1e9f})
    for (float sv : {0.5f, big}) {
      l.insert(l.end(), classes, big);
      s.insert(s.end(), classes, sv);
    }
  const int64_t patches = static_cast<int64_t>(l.size()) / classes;
  std::vector<float> fast(l.size()), ref(l.size());
  scorer.score(Scoring::Exact, l.data(), s.data(), patches, fast.data());
  score_reference(m, Scoring::Exact, l.data(), s.data(), patches, ref.data());
  int above = 0, below = 0;
  const LogDensity2 dood(m.ood);
  for (size_t i = 0; i < l.size(); ++i) {
    ASSERT_TRUE(std::isfinite(fast[i]) && std::isfinite(ref[i])) << "entry " << i << " logit " << l[i];
    EXPECT_EQ(fast[i], ref[i]);
    const int c = static_cast<int>(i % classes);
    const CalibrationTable& t = m.tables[c];
    const LogDensity2 dc(m.classes[c]);
    const double lr = dc(l[i], s[i]) - dood(l[i], s[i]);
    if (!std::isfinite(lr)) continue;
    if (lr > std::log(t.x.back()) + 1) {
      ++above;
      EXPECT_EQ(fast[i], static_cast<float>(t.y.back())) << "entry " << i;
    } else if (lr < std::log(t.x.front()) - 1) {
      ++below;
      const double want = t.y.front() * std::exp(lr - std::log(t.x.front()));
      const double mag = dc.maha(l[i], s[i]) + dood.maha(l[i], s[i]) + std::abs(lr);
      const double rel_tol = std::min(1.0, std::expm1(8 * FLT_EPSILON * mag));
      EXPECT_NEAR(fast[i], want, want * rel_tol + 1e-37) << "entry " << i;
    }
  }
  EXPECT_GT(above, 100);
  EXPECT_GT(below, 100);
}

TEST(Scoring, NonFiniteInputsGiveNaNInEveryVariant) {
  const NpParams& m = test_model();
  const NpScorer scorer(m);
  const int classes = scorer.classes();
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  std::vector<float> l = {nan, 1.0f, inf, -inf}, s = {0.5f, nan, 0.5f, 0.5f};
  std::vector<float> ll, ss;
  for (size_t k = 0; k < l.size(); ++k) {
    ll.insert(ll.end(), classes, l[k]);
    ss.insert(ss.end(), classes, s[k]);
  }
  const int64_t patches = static_cast<int64_t>(l.size());
  for (Scoring v : kVariants) {
    std::vector<float> fast(ll.size()), ref(ll.size());
    scorer.score(v, ll.data(), ss.data(), patches, fast.data());
    score_reference(m, v, ll.data(), ss.data(), patches, ref.data());
    for (size_t i = 0; i < ll.size(); ++i) {
      EXPECT_TRUE(std::isnan(fast[i])) << name(v) << " " << i;
      EXPECT_TRUE(std::isnan(ref[i])) << name(v) << " " << i;
    }
  }
}

TEST(Scoring, LutNodesBordersAndMidpoints) {
  // A 65 x 65 LUT over logit [-32, 32] (step 1) and sim [0, 1] (step 1/64): every node is exact in float32.
  // Reference: the node values themselves (= the float64 baseline at the node, to float32 rounding); beyond
  // the range the border value; at a cell centre the mean of its 4 nodes.
  NpParams m = test_model();
  m.lut = build_lut(m, -32, 32, 65);
  const NpScorer scorer(m);
  const int classes = scorer.classes(), n = 65;
  std::vector<float> l, s;
  std::vector<double> want;
  auto node = [&](int c, int i, int j) {
    return static_cast<double>(m.lut.values[(static_cast<size_t>(c) * n + i) * n + j]);
  };
  auto add = [&](float lv, float sv, auto&& f) {
    l.insert(l.end(), classes, lv);
    s.insert(s.end(), classes, sv);
    for (int c = 0; c < classes; ++c) want.push_back(f(c));
  };
  for (int i = 0; i < n; i += 4)
    for (int j = 0; j < n; j += 3) {
      add(-32.0f + j, i / 64.0f, [&](int c) { return node(c, i, j); });
      if (i + 1 < n && j + 1 < n)
        add(-32.0f + j + 0.5f, (i + 0.5f) / 64.0f, [&](int c) {
          return 0.25 * (node(c, i, j) + node(c, i, j + 1) + node(c, i + 1, j) + node(c, i + 1, j + 1));
        });
    }
  add(100.0f, 1.0f / 64, [&](int c) { return node(c, 1, n - 1); });
  add(-1e6f, 2.0f / 64, [&](int c) { return node(c, 2, 0); });
  add(-31.0f, -3.0f, [&](int c) { return node(c, 0, 1); });
  add(5.0f, 7.0f, [&](int c) { return node(c, n - 1, 37); });
  add(1e30f, -1e30f, [&](int c) { return node(c, 0, n - 1); });
  const int64_t patches = static_cast<int64_t>(l.size()) / classes;
  std::vector<float> fast(l.size()), ref(l.size());
  scorer.score(Scoring::Lut, l.data(), s.data(), patches, fast.data());
  score_reference(m, Scoring::Lut, l.data(), s.data(), patches, ref.data());
  for (size_t i = 0; i < l.size(); ++i) {
    EXPECT_NEAR(fast[i], want[i], 1e-7) << "entry " << i;
    EXPECT_NEAR(ref[i], want[i], 1e-7) << "entry " << i;
  }
  // Node values are the baseline at the node.
  std::vector<float> nl, ns;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      nl.insert(nl.end(), classes, -32.0f + j);
      ns.insert(ns.end(), classes, i / 64.0f);
    }
  std::vector<double> base(nl.size());
  score_baseline_reference(m, nl.data(), ns.data(), n * n, base.data());
  double worst = 0;
  for (int c = 0; c < classes; ++c)
    for (int k = 0; k < n * n; ++k)
      worst = std::max(worst, std::abs(node(c, k / n, k % n) - base[static_cast<size_t>(k) * classes + c]));
  EXPECT_LE(worst, 6e-8);
}

TEST(Scoring, TensorInterfaceChecksShapes) {
  const NpParams& m = test_model();
  const NpScorer scorer(m);
  std::vector<float> l, s;
  random_inputs(m, 10, 3, l, s);
  const Tensor tl = Tensor::from_f32({10, 4}, l), ts = Tensor::from_f32({10, 4}, s);
  const Tensor out = scorer.score(Scoring::Exact, tl, ts);
  std::vector<float> want(l.size());
  scorer.score(Scoring::Exact, l.data(), s.data(), 10, want.data());
  ASSERT_EQ(out.shape(), (Shape{10, 4}));
  for (size_t i = 0; i < want.size(); ++i) EXPECT_EQ(out.data_as<float>()[i], want[i]);
  expect_error([&] { scorer.score(Scoring::Lut, tl.reshaped({20, 2}), ts); }, "tensor 'logits' must be [P, 4]");
  expect_error([&] { scorer.score(Scoring::Lut, tl, ts.slice_rows(0, 5)); }, "differ in patches");
  expect_error(
      [&] {
        scorer.score(Scoring::Lut, tl, Tensor::zeros(DType::F64, {10, 4}));
      },
      "tensor 'sims' must be F32");
}

TEST(Scoring, InvalidModelsAreRejected) {
  NpParams m = test_model();
  m.tables[1].x[5] = m.tables[1].x[4];
  expect_error([&] { NpScorer{m}; }, "class 1: calibration table x is not strictly increasing");
  float z[4] = {1, 1, 1, 1}, out[4];
  expect_error([&] { score_reference(m, Scoring::Baseline, z, z, 1, out); }, "class 1");
  m = test_model();
  m.tables.pop_back();
  expect_error([&] { NpScorer{m}; }, "4 classes but 3 calibration tables");
  m = test_model();
  m.classes[2].cov[1][1] = m.classes[2].cov[0][1] * m.classes[2].cov[0][1] / m.classes[2].cov[0][0];
  expect_error([&] { NpScorer{m}; }, "class 2: covariance");
  m = test_model();
  m.lut.values.pop_back();
  expect_error([&] { NpScorer{m}; }, "LUT has");
  m = test_model();
  m.lut.values.clear();
  const NpScorer no_lut(m);
  expect_error([&] { no_lut.score(Scoring::Lut, z, z, 1, out); }, "no LUT");
}

// AP = sum_k (R_k - R_{k-1}) P_k over distinct thresholds, scores sorted descending; positives = anomalies.
double average_precision(const std::vector<double>& score, const std::vector<uint8_t>& positive) {
  std::vector<size_t> order(score.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return score[a] > score[b]; });
  const double total = static_cast<double>(std::count(positive.begin(), positive.end(), 1));
  double tp = 0, fp = 0, prev_recall = 0, ap = 0;
  for (size_t k = 0; k < order.size(); ++k) {
    (positive[order[k]] ? tp : fp) += 1;
    if (k + 1 < order.size() && score[order[k + 1]] == score[order[k]]) continue;
    const double recall = tp / total;
    ap += (recall - prev_recall) * (tp / (tp + fp));
    prev_recall = recall;
  }
  return ap;
}

TEST(AveragePrecision, StepSum) {
  // Hand-computed: ranks + - + -: P = 1, 2/3 at R = 1/2, 1 -> AP = 0.5 + 0.5 * 2/3; a tie merges thresholds.
  EXPECT_DOUBLE_EQ(average_precision({0.9, 0.8, 0.7, 0.6}, {1, 0, 1, 0}), 0.5 + 0.5 * 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(average_precision({0.9, 0.9, 0.7}, {1, 0, 1}), 0.5 * 0.5 + 0.5 * 2.0 / 3.0);
}

TEST(Scoring, VariantsAgreeInAveragePrecision) {
  // Synthetic evaluation: normal patches from 5 trained classes (held out from the fit) and 10 % anomalies: a
  // normal patch whose own class's (logit, sim) is pushed toward the OOD region. Anomaly score = 1 - max_c
  // score_c. The baseline's AP must lie in [0.3, 0.9] (a non-trivial task), and exact and lut must match it
  // within 0.05 AP points (5e-4).
  const int classes = 5;
  const NpTrainingData d = make_synthetic_np_training(classes, 8000, 77);
  const int64_t n_fit = d.n / 2;
  const NpParams m = fit_np_model(d.logits.data(), d.sims.data(), d.labels.data(), n_fit, classes, 4, 1000);
  std::vector<float> l, s;
  std::vector<uint8_t> positive;
  Rng rng(99);
  for (int64_t i = n_fit; i < d.n; ++i) {
    const int label = d.labels[static_cast<size_t>(i)];
    if (label == 255) continue;
    const bool anomaly = rng.uniform() < 0.1;
    for (int c = 0; c < classes; ++c) {
      float lv = d.logits[static_cast<size_t>(i * classes + c)], sv = d.sims[static_cast<size_t>(i * classes + c)];
      if (anomaly && c == label) {
        lv -= static_cast<float>(4.0 + 4.0 * rng.uniform());
        sv -= static_cast<float>(0.1 + 0.15 * rng.uniform());
      }
      l.push_back(lv);
      s.push_back(sv);
    }
    positive.push_back(anomaly ? 1 : 0);
  }
  const int64_t patches = static_cast<int64_t>(positive.size());
  const NpScorer scorer(m);
  double ap[3];
  for (int v = 0; v < 3; ++v) {
    std::vector<float> out(l.size());
    scorer.score(kVariants[v], l.data(), s.data(), patches, out.data());
    std::vector<double> anomaly(static_cast<size_t>(patches));
    for (int64_t p = 0; p < patches; ++p) {
      const float* row = out.data() + p * classes;
      anomaly[static_cast<size_t>(p)] = 1.0 - *std::max_element(row, row + classes);
    }
    ap[v] = average_precision(anomaly, positive);
  }
  std::printf("AP on %lld patches (%lld anomalies): baseline %.5f, exact %.5f, lut %.5f\n",
              static_cast<long long>(patches), static_cast<long long>(std::count(positive.begin(), positive.end(), 1)),
              ap[0], ap[1], ap[2]);
  EXPECT_GE(ap[0], 0.3);
  EXPECT_LE(ap[0], 0.9);
  EXPECT_LE(std::abs(ap[1] - ap[0]), 5e-4);
  EXPECT_LE(std::abs(ap[2] - ap[0]), 5e-4);
}

}  // namespace
}  // namespace pixood
