// N-P model fitting: Gaussians, quantiles, the OOD reference, calibration tables, compaction, validation errors.
#include "model/np_params.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>

#include "model/np_density.h"
#include "model/np_synthetic.h"
#include "model/random_weights.h"
#include "pixood/error.h"
#include "support/test_support.h"

namespace pixood {
namespace {

Gaussian2 gaussian(double m0, double m1, double a, double b, double c) {
  Gaussian2 g;
  g.mean[0] = m0;
  g.mean[1] = m1;
  g.cov[0][0] = a;
  g.cov[0][1] = g.cov[1][0] = b;
  g.cov[1][1] = c;
  return g;
}

// A class and OOD reference like a trained Cityscapes class (logit ~ N(12, 3^2), sim ~ 0.75 +- 0.1, rho 0.6).
const Gaussian2 kClass = gaussian(12.0, 0.75, 9.0, 0.18, 0.01);
const Gaussian2 kOod = gaussian(0, 0, 15.4, -0.0035, 0.0115);
constexpr double kMaxLogit = 27.0;

using test::expect_error;

double max_table_error(const CalibrationTable& small, const CalibrationTable& full) {
  double worst = 0;
  for (size_t i = 0; i < full.x.size(); ++i)
    worst = std::max(worst, std::abs(table_value(small, full.x[i]) - full.y[i]));
  return worst;
}

TEST(FitGaussian, HandComputed) {
  // Reference: by hand. mean (2, 2); var_l = 1, cov = (2 + 0 + 3) / 2, var_s = (4 + 1 + 9) / 2.
  const std::vector<double> l = {1, 2, 3}, s = {0, 1, 5};
  const Gaussian2 g = fit_gaussian(l, s);
  EXPECT_DOUBLE_EQ(g.mean[0], 2);
  EXPECT_DOUBLE_EQ(g.mean[1], 2);
  EXPECT_DOUBLE_EQ(g.cov[0][0], 1);
  EXPECT_DOUBLE_EQ(g.cov[0][1], 2.5);
  EXPECT_DOUBLE_EQ(g.cov[1][0], 2.5);
  EXPECT_DOUBLE_EQ(g.cov[1][1], 7);
  expect_error([] { fit_gaussian(std::vector<double>{1}, std::vector<double>{2}); }, "at least 2");
  expect_error([&] { fit_gaussian(l, std::vector<double>{1, 2}); }, "3 logits but 2 sims");
}

TEST(QuantileLinear, MatchesNumpy) {
  // Reference values from np.quantile (method "linear").
  EXPECT_DOUBLE_EQ(quantile_linear({5, 1, 4, 2, 3, 10, 7}, 0.9), 8.2);
  EXPECT_DOUBLE_EQ(quantile_linear({1, 2, 3, 4, 5, 6, 7, 8, 9, 10}, 0.9), 9.1);
  EXPECT_DOUBLE_EQ(quantile_linear({3}, 0.9), 3);
  EXPECT_DOUBLE_EQ(quantile_linear({0, 10}, 0.25), 2.5);
  expect_error([] { quantile_linear({}, 0.9); }, "empty");
}

TEST(OodReference, DeterministicCentredNearlyDiagonal) {
  // 10 000 draws: sample variances within 5 % of sigma^2 (their sd is 1.4 %), |correlation| < 0.05.
  const Gaussian2 a = make_ood_reference(3.9, 0.11, 42), b = make_ood_reference(3.9, 0.11, 42);
  const Gaussian2 c = make_ood_reference(3.9, 0.11, 43);
  EXPECT_EQ(a.cov[0][0], b.cov[0][0]);
  EXPECT_EQ(a.cov[0][1], b.cov[0][1]);
  EXPECT_EQ(a.cov[1][1], b.cov[1][1]);
  EXPECT_NE(a.cov[0][0], c.cov[0][0]);
  EXPECT_EQ(a.mean[0], 0);
  EXPECT_EQ(a.mean[1], 0);
  EXPECT_NEAR(a.cov[0][0] / (3.9 * 3.9), 1, 0.05);
  EXPECT_NEAR(a.cov[1][1] / (0.11 * 0.11), 1, 0.05);
  EXPECT_LT(std::abs(a.cov[0][1] / std::sqrt(a.cov[0][0] * a.cov[1][1])), 0.05);
  EXPECT_EQ(a.cov[0][1], a.cov[1][0]);
  expect_error([] { make_ood_reference(0, 0.1, 1); }, "logit scale");
  expect_error([] { make_ood_reference(1, std::nan(""), 1); }, "sim scale");
}

TEST(CheckGaussian, RejectsSingularAndInvalid) {
  EXPECT_NO_THROW(check_gaussian(kClass, "class 0"));
  expect_error([] { check_gaussian(gaussian(0, 0, 1, 2, 4), "class 4"); }, "class 4: covariance");
  expect_error([] { check_gaussian(gaussian(0, 0, 1, 2, 4), "class 4"); }, "singular");
  expect_error([] { check_gaussian(gaussian(0, 0, 1, 0, 0), "class 1"); }, "singular");
  expect_error([] { check_gaussian(gaussian(0, 0, 1, 0, -1), "class 1"); }, "not positive definite");
  expect_error([] { check_gaussian(gaussian(0, std::nan(""), 1, 0, 1), "class 2"); },
               "class 2: mean/covariance not finite");
  Gaussian2 g = kClass;
  g.cov[1][0] = 0.5;
  expect_error([&] { check_gaussian(g, "class 3"); }, "not symmetric");
}

TEST(CheckTable, RejectsBrokenTables) {
  EXPECT_NO_THROW(check_table({{1, 2, 3}, {0.1, 0.5, 1.0}}, "class 0"));
  expect_error(
      [] {
        check_table({{1, 3, 2}, {0.1, 0.5, 1.0}}, "class 5");
      },
      "class 5: calibration table x is not strictly increasing at 2");
  expect_error([] { check_table({{1, 1, 2}, {0.1, 0.5, 1.0}}, "class 5"); }, "not strictly increasing");
  expect_error([] { check_table({{0, 1, 2}, {0.1, 0.5, 1.0}}, "class 5"); }, "x[0] = 0");
  expect_error([] { check_table({{1, 2, 3}, {0.5, 0.1, 1.0}}, "class 5"); }, "y decreases");
  expect_error([] { check_table({{1, 2, 3}, {0.1, 0.5, 1.5}}, "class 5"); }, "outside [0, 1]");
  expect_error([] { check_table({{1, 2}, {0.1}}, "class 5"); }, "2 x but 1 y");
  expect_error([] { check_table({}, "class 5"); }, "empty");
}

TEST(TableValue, LinearInRThroughOriginFlatBeyond) {
  // Reference: np.interp on [0, 1, 2, 4, inf] -> [0, .25, .5, .75, 1], except the last y at +inf.
  const CalibrationTable t{{1, 2, 4}, {0.25, 0.5, 0.75}};
  EXPECT_EQ(table_value(t, 0), 0);
  EXPECT_DOUBLE_EQ(table_value(t, 0.5), 0.125);
  EXPECT_EQ(table_value(t, 1), 0.25);
  EXPECT_DOUBLE_EQ(table_value(t, 1.5), 0.375);
  EXPECT_DOUBLE_EQ(table_value(t, 3), 0.625);
  EXPECT_EQ(table_value(t, 4), 0.75);
  EXPECT_EQ(table_value(t, 1e300), 0.75);
  EXPECT_EQ(table_value(t, std::numeric_limits<double>::infinity()), 0.75);
  EXPECT_TRUE(std::isnan(table_value(t, std::nan(""))));
}

TEST(CalibrationTable, MatchesPlainStableSortBuild) {
  // Reference: the original's walk written plainly (std::stable_sort of node indices, same densities, naive
  // sum) on a 60 x 60 grid: x identical, y to 1e-15 (pairwise vs naive total).
  const int n = 60;
  const CalibrationTable t = build_calibration_table(kClass, kOod, kMaxLogit, n);
  const LogDensity2 dc(kClass), dood(kOod);
  std::vector<double> r, p;
  const double lo = -kMaxLogit - 5, hi = kMaxLogit + 5, step = (hi - lo) / (n - 1);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double l = j == n - 1 ? hi : j * step + lo, s = i == n - 1 ? 1.0 : i * (1.0 / (n - 1));
      p.push_back(std::exp(dc(l, s)));
      r.push_back(p.back() / std::exp(dood(l, s)));
    }
  std::vector<size_t> order(r.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return r[a] < r[b]; });
  std::vector<double> x, y;
  for (size_t i = 1; i < order.size(); ++i) {
    if (r[order[i]] == r[order[i - 1]]) continue;
    x.push_back(0.5 * (r[order[i]] + r[order[i - 1]]));
    y.push_back((y.empty() ? 0 : y.back()) + p[order[i]]);
  }
  const double total = std::accumulate(p.begin(), p.end(), 0.0);
  ASSERT_EQ(t.x.size(), x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    EXPECT_EQ(t.x[i], x[i]) << i;
    EXPECT_NEAR(t.y[i], y[i] / total, 1e-15) << i;
  }
}

TEST(CalibrationTable, UnderflowingDensitiesGiveAValidFiniteTable) {
  // A narrow OOD reference underflows on most of the grid (r = +inf there: the walk stops); a narrow class
  // underflows too (r = 0 ties, skipped). The table stays finite, increasing, and ends below 1.
  const Gaussian2 narrow_ood = gaussian(0, 0, 0.05, 0, 1e-4), narrow_class = gaussian(12, 0.75, 0.01, 0, 1e-5);
  for (const auto& [cls, ood] : {std::pair{kClass, narrow_ood}, std::pair{narrow_class, kOod}}) {
    const CalibrationTable t = build_calibration_table(cls, ood, kMaxLogit, 300);
    EXPECT_NO_THROW(check_table(t, "underflow case"));
    EXPECT_GT(t.x.size(), 10u);
  }
  const CalibrationTable t = build_calibration_table(kClass, narrow_ood, kMaxLogit, 300);
  EXPECT_LT(t.y.back(), 0.5);  // the class mass where p_ood underflows is never reached by finite r
}

TEST(CalibrationTable, FullGridAndCompaction) {
  // The original's 2000 x 2000 grid (4e6 nodes) for a realistic class, then compact_table at 1e-6, 1e-5, 1e-4:
  // every original breakpoint within max_error, sizes shrinking. Prints the build time and the compact sizes.
  // (The full table's y wanders around the smooth CDF by ~1e-5 from the grid discretisation, which is why 1e-6
  // keeps ~7 % of the points and 1e-4 a few hundred.)
  const auto t0 = std::chrono::steady_clock::now();
  const CalibrationTable full = build_calibration_table(kClass, kOod, kMaxLogit, 2000);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  check_table(full, "2000^2 table");
  EXPECT_GT(full.x.size(), 3'000'000u);
  EXPECT_NEAR(full.y.back(), 1.0, 1e-9);
  std::printf("2000^2 table: %zu points built in %.3f s\n", full.x.size(), secs);
  size_t prev = full.x.size();
  for (double e : {1e-6, 1e-5, 1e-4}) {
    const CalibrationTable small = compact_table(full, e);
    const double err = max_table_error(small, full);
    std::printf("  compact at %.0e: %zu points (%.2f %%), max error at the original breakpoints %.3e\n", e,
                small.x.size(), 100.0 * small.x.size() / full.x.size(), err);
    EXPECT_LE(err, e);
    EXPECT_LT(small.x.size(), prev / 5);
    prev = small.x.size();
    EXPECT_EQ(small.x.back(), full.x.back());
    EXPECT_EQ(small.y.back(), full.y.back());
  }
}

TEST(CompactTable, RandomTablesWithinMaxErrorAndSubset) {
  // Random monotone tables (x spread over decades, irregular y steps): every breakpoint within max_error, the
  // kept points are original points, the last is kept, sizes shrink as max_error grows.
  Rng rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    CalibrationTable full;
    double x = 1e-30 * (1 + rng.uniform()), y = 0;
    const int n = 500 + static_cast<int>(rng.uniform() * 3000);
    for (int i = 0; i < n; ++i) {
      x *= 1 + 0.01 * rng.uniform() * (trial % 3 == 0 ? 20 : 1);
      y += rng.uniform() * rng.uniform() / n;
      full.x.push_back(x);
      full.y.push_back(y);
    }
    for (double& v : full.y) v /= y;
    size_t prev = full.x.size() + 1;
    for (double e : {0.0, 1e-8, 1e-6, 1e-4, 1e-2}) {
      const CalibrationTable small = compact_table(full, e);
      EXPECT_LE(max_table_error(small, full), e) << "trial " << trial << " e " << e;
      EXPECT_LE(small.x.size(), prev);
      prev = small.x.size();
      EXPECT_EQ(small.x.back(), full.x.back());
      size_t k = 0;
      for (size_t i = 0; i < small.x.size(); ++i) {
        while (k < full.x.size() && full.x[k] < small.x[i]) ++k;
        ASSERT_LT(k, full.x.size());
        EXPECT_EQ(full.x[k], small.x[i]);
        EXPECT_EQ(full.y[k], small.y[i]);
      }
    }
  }
}

TEST(CompactTable, CollinearPointsCollapseAndBadInputIsRejected) {
  // y = x / 8 at x = 1..8 (exact in binary): a single segment from (0, 0) reproduces all of them.
  CalibrationTable t;
  for (int i = 1; i <= 8; ++i) {
    t.x.push_back(i);
    t.y.push_back(i / 8.0);
  }
  const CalibrationTable c = compact_table(t, 0);
  ASSERT_EQ(c.x.size(), 1u);
  EXPECT_EQ(c.x[0], 8);
  expect_error([&] { compact_table(t, -1); }, "max_error");
  expect_error([] { compact_table({{2, 1}, {0.5, 1}}, 1e-6); }, "not strictly increasing");
}

TEST(FitNpModel, SyntheticModelIsConsistent) {
  // 3 synthetic classes, grid 400: valid model, compact tables within 1e-6 of the full ones, OOD scales from the
  // quantiles, LUT over [-M-5, M+5] x [0, 1] whose nodes are the table scores.
  const NpTrainingData d = make_synthetic_np_training(3, 2000, 11);
  const NpParams m = fit_np_model(d.logits.data(), d.sims.data(), d.labels.data(), d.n, 3, 5, 400);
  EXPECT_NO_THROW(check_np_model(m));
  const OodScales sc = ood_scales(d.logits.data(), d.sims.data(), d.labels.data(), d.n, 3);
  EXPECT_NEAR(m.ood.cov[0][0] / (sc.sigma_logit * sc.sigma_logit), 1, 0.05);
  EXPECT_NEAR(m.ood.cov[1][1] / (sc.sigma_sim * sc.sigma_sim), 1, 0.05);
  const double M = *std::max_element(d.logits.begin(), d.logits.end());
  EXPECT_EQ(m.lut.logit_min, -M - 5);
  EXPECT_EQ(m.lut.logit_max, M + 5);
  EXPECT_EQ(m.lut.values.size(), 3u * 200 * 200);
  for (int c = 0; c < 3; ++c) {
    const CalibrationTable full = build_calibration_table(m.classes[c], m.ood, M, 400);
    EXPECT_LT(m.tables[c].x.size(), full.x.size());
    EXPECT_LE(max_table_error(m.tables[c], full), 1e-6);
    // LUT node (i = 150, j = 120) against the table at that node's ratio.
    const double l = -M - 5 + 120 * (2 * M + 10) / 199, s = 150.0 / 199;
    const LogDensity2 dc(m.classes[c]), dood(m.ood);
    const double want = table_value(m.tables[c], std::exp(dc(l, s)) / std::exp(dood(l, s)));
    EXPECT_NEAR(m.lut.values[(static_cast<size_t>(c) * 200 + 150) * 200 + 120], want, 1e-7);
  }
}

TEST(FitNpModel, BadInputNamesTheCulprit) {
  NpTrainingData d = make_synthetic_np_training(3, 50, 3);
  auto fit = [&](int classes) { fit_np_model(d.logits.data(), d.sims.data(), d.labels.data(), d.n, classes, 1, 50); };
  // Class 2 has no patches.
  std::vector<uint8_t> saved = d.labels;
  for (auto& v : d.labels)
    if (v == 2) v = 255;
  expect_error([&] { fit(3); }, "class 2 has no training patches");
  d.labels = saved;
  // Class 1 has constant similarity: singular covariance.
  for (int64_t i = 0; i < d.n; ++i)
    if (d.labels[i] == 1) d.sims[i * 3 + 1] = 0.5f;
  expect_error([&] { fit(3); }, "class 1");
  expect_error([&] { fit(3); }, "singular");
  d = make_synthetic_np_training(3, 50, 3);
  // A single patch of class 0.
  bool first = true;
  for (auto& v : d.labels)
    if (v == 0) {
      if (!first) v = 255;
      first = false;
    }
  expect_error([&] { fit(3); }, "class 0 has only 1 training patch");
  d = make_synthetic_np_training(3, 50, 3);
  d.labels[7] = 3;
  expect_error([&] { fit(3); }, "label 3 of patch 7");
  d = make_synthetic_np_training(3, 50, 3);
  d.logits[5] = std::numeric_limits<float>::infinity();
  expect_error([&] { fit(3); }, "logits entry 5");
  expect_error([&] { fit(0); }, "classes");
}

}  // namespace
}  // namespace pixood
