// N-P fitting and the three scoring variants against the original NumPy/SciPy algorithm (tests/fixtures/scoring,
// made by scripts/make_np_fixtures.py: 3 classes, 150 x 150 calibration grid, 350 x 3 test points).
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

#include "backend/scoring.h"
#include "model/np_params.h"
#include "support/test_support.h"

namespace pixood {
namespace {

class Fixture {
 public:
  Fixture() {
    std::ifstream f(test::fixture("scoring/index.json"));
    index_ = nlohmann::json::parse(f);
  }
  const nlohmann::json& index() const { return index_; }
  template <class T>
  std::vector<T> read(const std::string& name) const {
    const auto& meta = index_.at("files").at(name);
    const std::string want = sizeof(T) == 8 ? "f64" : sizeof(T) == 4 ? "f32" : "u8";
    EXPECT_EQ(meta.at("dtype").get<std::string>(), want) << name;
    size_t count = 1;
    for (const auto& d : meta.at("shape")) count *= d.get<size_t>();
    const std::vector<unsigned char> bytes = test::read_file(test::fixture("scoring/" + name));
    EXPECT_EQ(bytes.size(), count * sizeof(T)) << name;
    std::vector<T> v(count);
    std::memcpy(v.data(), bytes.data(), std::min(bytes.size(), count * sizeof(T)));
    return v;  // little-endian files, little-endian hosts
  }
  int classes() const { return index_.at("classes").get<int>(); }

  // The original's fitted model with its full tables.
  NpParams model() const {
    NpParams m;
    const auto means = read<double>("class_means.f64"), covs = read<double>("class_covs.f64");
    for (int c = 0; c < classes(); ++c) m.classes.push_back(gaussian(&means[2 * c], &covs[4 * c]));
    const double zero[2] = {0, 0};
    m.ood = gaussian(zero, read<double>("ood_cov.f64").data());
    for (int c = 0; c < classes(); ++c)
      m.tables.push_back(
          {read<double>(fmt::format("table{}_x.f64", c)), read<double>(fmt::format("table{}_y.f64", c))});
    return m;
  }
  static Gaussian2 gaussian(const double* mean, const double* cov) {
    Gaussian2 g;
    g.mean[0] = mean[0];
    g.mean[1] = mean[1];
    g.cov[0][0] = cov[0];
    g.cov[0][1] = cov[1];
    g.cov[1][0] = cov[2];
    g.cov[1][1] = cov[3];
    return g;
  }

 private:
  nlohmann::json index_;
};

double rel(double a, double b) { return std::abs(a - b) / std::max(std::abs(b), 1e-300); }

struct TestPoints {
  std::vector<float> logits, sims;
  std::vector<double> orig, limit;
  std::vector<uint8_t> kind, ratio_class;  // ratio_class: 0 finite, 1 +inf, 2 NaN (0/0) in the original
  int64_t rows = 0;
};

TestPoints test_points(const Fixture& fx) {
  TestPoints t;
  t.logits = fx.read<float>("test_logits.f32");
  t.sims = fx.read<float>("test_sims.f32");
  t.orig = fx.read<double>("orig_scores.f64");
  t.limit = fx.read<double>("limit_scores.f64");
  t.kind = fx.read<uint8_t>("test_kind.u8");
  t.ratio_class = fx.read<uint8_t>("orig_ratio_class.u8");
  t.rows = static_cast<int64_t>(t.kind.size());
  return t;
}

// Max |score - reference| over all test entries; also checks the original's own finite scores.
template <class T>
void expect_scores(const TestPoints& t, const std::vector<T>& got, double tol, const std::string& what) {
  const Fixture fx;
  const int classes = fx.classes();
  double max_limit = 0, max_orig = 0;
  std::vector<double> per_kind(fx.index().at("kinds").size(), 0.0);
  for (int64_t i = 0; i < t.rows * classes; ++i) {
    const size_t k = static_cast<size_t>(i);
    ASSERT_TRUE(std::isfinite(static_cast<double>(got[k]))) << what << " entry " << i;
    const double d = std::abs(static_cast<double>(got[k]) - t.limit[k]);
    max_limit = std::max(max_limit, d);
    per_kind[t.kind[static_cast<size_t>(i / classes)]] =
        std::max(per_kind[t.kind[static_cast<size_t>(i / classes)]], d);
    EXPECT_LE(d, tol) << what << " entry " << i << " (row " << i / classes << ", class " << i % classes << ", kind "
                      << fx.index()["kinds"][t.kind[static_cast<size_t>(i / classes)]] << "): " << got[k] << " vs "
                      << t.limit[k];
    if (std::isfinite(t.orig[k])) max_orig = std::max(max_orig, std::abs(static_cast<double>(got[k]) - t.orig[k]));
  }
  EXPECT_LE(max_orig, tol) << what;
  std::string kinds;
  for (size_t k = 0; k < per_kind.size(); ++k)
    kinds += fmt::format(" {}={:.2e}", fx.index()["kinds"][k].get<std::string>(), per_kind[k]);
  std::printf("[%s] max |score - original| %.3e over finite originals, %.3e incl. limits; per kind:%s\n", what.c_str(),
              max_orig, max_limit, kinds.c_str());
}

TEST(NpParity, FitGaussianMatchesNumpy) {
  // Reference: the fixture's np.cov (float64) and float64 mean at 1e-12 relative; the original's np.mean of its
  // float32 pairs (sequential float32 accumulation over ~1500 patches; measured 1.0e-6) at 5e-6 relative.
  const Fixture fx;
  const auto labels = fx.read<uint8_t>("train_labels.u8");
  const auto logits = fx.read<float>("train_logits.f32"), sims = fx.read<float>("train_sims.f32");
  const auto m32 = fx.read<double>("class_means.f64"), m64 = fx.read<double>("class_means_f64.f64");
  const auto covs = fx.read<double>("class_covs.f64");
  const int classes = fx.classes();
  double worst64 = 0, worst32 = 0, worst_cov = 0;
  for (int c = 0; c < classes; ++c) {
    std::vector<double> l, s;
    for (size_t i = 0; i < labels.size(); ++i)
      if (labels[i] == c) {
        l.push_back(logits[i * classes + c]);
        s.push_back(sims[i * classes + c]);
      }
    const Gaussian2 g = fit_gaussian(l, s);
    for (int k = 0; k < 2; ++k) {
      worst64 = std::max(worst64, rel(g.mean[k], m64[2 * c + k]));
      worst32 = std::max(worst32, rel(g.mean[k], m32[2 * c + k]));
    }
    for (int k = 0; k < 4; ++k) worst_cov = std::max(worst_cov, rel(g.cov[k / 2][k % 2], covs[4 * c + k]));
  }
  std::printf("fit_gaussian: mean rel err %.2e (float64 mean), %.2e (original float32 mean); cov rel err %.2e\n",
              worst64, worst32, worst_cov);
  EXPECT_LE(worst64, 1e-12);
  EXPECT_LE(worst32, 5e-6);
  EXPECT_LE(worst_cov, 1e-12);
}

TEST(NpParity, OodScalesMatchNumpyQuantiles) {
  // Reference: np.quantile(..., 0.9) on the original's float32 arrays (computed in float32): 1e-6 relative.
  const Fixture fx;
  const auto labels = fx.read<uint8_t>("train_labels.u8");
  const auto logits = fx.read<float>("train_logits.f32"), sims = fx.read<float>("train_sims.f32");
  const OodScales sc =
      ood_scales(logits.data(), sims.data(), labels.data(), static_cast<int64_t>(labels.size()), fx.classes());
  double worst = 0;
  for (int c = 0; c < fx.classes(); ++c) {
    worst = std::max(worst, rel(sc.logit_q90[c], fx.index()["logit_q90"][c].get<double>()));
    worst = std::max(worst, rel(sc.sim_q90[c], fx.index()["sim_q90"][c].get<double>()));
  }
  worst = std::max(worst, rel(sc.sigma_logit, fx.index()["sigma_logit"].get<double>()));
  worst = std::max(worst, rel(sc.sigma_sim, fx.index()["sigma_sim"].get<double>()));
  std::printf("ood_scales: max rel err %.2e\n", worst);
  EXPECT_LE(worst, 1e-6);
}

TEST(NpParity, CalibrationTablesMatchOriginal) {
  // Reference: the original's loop (np.argsort + midpoints + running sum / np.sum). Same length; x to 1e-12
  // relative, y to 1e-12 absolute (densities differ from SciPy's eigh-based ones in the last bits only).
  const Fixture fx;
  const NpParams m = fx.model();
  const double max_logit = fx.index()["max_logit"].get<double>();
  const int grid_n = fx.index()["grid_n"].get<int>();
  for (int c = 0; c < fx.classes(); ++c) {
    const CalibrationTable t = build_calibration_table(m.classes[c], m.ood, max_logit, grid_n);
    const CalibrationTable& want = m.tables[c];
    ASSERT_EQ(t.x.size(), want.x.size()) << "class " << c;
    double ex = 0, ey = 0;
    for (size_t i = 0; i < t.x.size(); ++i) {
      ex = std::max(ex, rel(t.x[i], want.x[i]));
      ey = std::max(ey, std::abs(t.y[i] - want.y[i]));
    }
    std::printf("class %d: %zu points, max rel err x %.2e, max abs err y %.2e\n", c, t.x.size(), ex, ey);
    EXPECT_LE(ex, 1e-12) << "class " << c;
    EXPECT_LE(ey, 1e-12) << "class " << c;
  }
}

TEST(NpParity, BaselineMatchesOriginal) {
  // Reference: the original's scores, 1e-9 absolute; where its r is +inf (score 1) or 0/0 (NaN), the log-space
  // limit from the fixture (limit_scores).
  const Fixture fx;
  const NpParams m = fx.model();
  const TestPoints t = test_points(fx);
  std::vector<double> ref(t.orig.size()), fast(t.orig.size());
  score_baseline_reference(m, t.logits.data(), t.sims.data(), t.rows, ref.data());
  NpScorer(m).score_baseline(t.logits.data(), t.sims.data(), t.rows, fast.data());
  expect_scores(t, ref, 1e-9, "baseline reference");
  expect_scores(t, fast, 1e-9, "baseline fast");
  int inf_ratios = 0, nan_scores = 0;
  for (size_t i = 0; i < t.ratio_class.size(); ++i) {
    inf_ratios += t.ratio_class[i] == 1;
    nan_scores += t.ratio_class[i] == 2;
    if (t.ratio_class[i] == 2) {
      EXPECT_TRUE(std::isnan(t.orig[i]));
    }
  }
  EXPECT_GT(inf_ratios, 0);
  EXPECT_GT(nan_scores, 0);
}

TEST(NpParity, ExactMatchesOriginal) {
  // Reference: as above, 1e-5 absolute (float32 log-space densities and table).
  const Fixture fx;
  const NpParams m = fx.model();
  const TestPoints t = test_points(fx);
  std::vector<float> ref(t.orig.size()), fast(t.orig.size());
  score_reference(m, Scoring::Exact, t.logits.data(), t.sims.data(), t.rows, ref.data());
  NpScorer(m).score(Scoring::Exact, t.logits.data(), t.sims.data(), t.rows, fast.data());
  expect_scores(t, ref, 1e-5, "exact reference");
  expect_scores(t, fast, 1e-5, "exact fast");
}

TEST(NpParity, LutWithinItsInterpolationError) {
  // The LUT (200 x 200 over logit [-M-5, M+5], sim [0, 1]) is, by construction, the bilinear interpolation of
  // the baseline at its nodes: checked against that interpolation recomputed here in float64 (1e-6: float32
  // node values and weights). Its deviation from the original is then interpolation error: bounded per point by
  // the spread of the baseline over the point's cell (sampled 9 x 9), and measured (max/mean) on the in-range
  // test points (measured 4.9e-3 max, 6.2e-4 mean): asserted below 1e-2 max, 2e-3 mean.
  const Fixture fx;
  NpParams m = fx.model();
  const double M = fx.index()["max_logit"].get<double>();
  m.lut = build_lut(m, -M - 5, M + 5);
  const TestPoints t = test_points(fx);
  const int classes = fx.classes();
  std::vector<float> lut(t.orig.size());
  NpScorer(m).score(Scoring::Lut, t.logits.data(), t.sims.data(), t.rows, lut.data());
  const LutGrid& g = m.lut;
  const double dl = (g.logit_max - g.logit_min) / (g.n_logit - 1), ds = 1.0 / (g.n_sim - 1);
  struct Cell {
    int64_t entry;
    int j0, i0;
  };
  std::vector<Cell> cells;
  double max_interp = 0, max_dev = 0, sum_dev = 0;
  int in_range = 0;
  for (int64_t i = 0; i < t.rows * classes; ++i) {
    const int c = static_cast<int>(i % classes);
    const double l = std::clamp<double>(t.logits[i], g.logit_min, g.logit_max);
    const double s = std::clamp<double>(t.sims[i], 0.0, 1.0);
    const double u = (l - g.logit_min) / dl, v = s / ds;
    const int j0 = std::min(static_cast<int>(u), g.n_logit - 2), i0 = std::min(static_cast<int>(v), g.n_sim - 2);
    const double fu = u - j0, fv = v - i0;
    const float* plane = g.values.data() + static_cast<size_t>(c) * g.n_sim * g.n_logit;
    auto node = [&](int ii, int jj) { return static_cast<double>(plane[ii * g.n_logit + jj]); };
    const double want = (1 - fv) * ((1 - fu) * node(i0, j0) + fu * node(i0, j0 + 1)) +
                        fv * ((1 - fu) * node(i0 + 1, j0) + fu * node(i0 + 1, j0 + 1));
    max_interp = std::max(max_interp, std::abs(lut[i] - want));
    const bool inside = t.logits[i] >= g.logit_min && t.logits[i] <= g.logit_max && t.sims[i] >= 0 && t.sims[i] <= 1;
    if (!inside) continue;
    ++in_range;
    const double dev = std::abs(lut[i] - t.limit[i]);
    max_dev = std::max(max_dev, dev);
    sum_dev += dev;
    cells.push_back({i, j0, i0});
  }
  // Bilinear interpolation stays within the node values' range, which lies in the cell's range of F.
  std::vector<float> cl, cs;
  for (const Cell& cell : cells)
    for (int a = 0; a <= 8; ++a)
      for (int b = 0; b <= 8; ++b) {
        cl.insert(cl.end(), classes, static_cast<float>(g.logit_min + (cell.j0 + a / 8.0) * dl));
        cs.insert(cs.end(), classes, static_cast<float>((cell.i0 + b / 8.0) * ds));
      }
  std::vector<double> cf(cl.size());
  NpScorer(m).score_baseline(cl.data(), cs.data(), static_cast<int64_t>(cl.size()) / classes, cf.data());
  for (size_t k = 0; k < cells.size(); ++k) {
    const int64_t i = cells[k].entry;
    const int c = static_cast<int>(i % classes);
    double lo = 2, hi = -1;
    for (size_t q = 0; q < 81; ++q) {
      const double f = cf[(k * 81 + q) * classes + c];
      lo = std::min(lo, f);
      hi = std::max(hi, f);
    }
    EXPECT_LE(std::abs(lut[i] - t.limit[i]), hi - lo + 1e-6) << "entry " << i;
  }
  std::printf("lut: vs bilinear of nodes %.2e; vs original on %d in-range points: max %.3e, mean %.3e\n", max_interp,
              in_range, max_dev, sum_dev / in_range);
  EXPECT_LE(max_interp, 1e-6);
  EXPECT_LE(max_dev, 1e-2);
  EXPECT_LE(sum_dev / in_range, 2e-3);
}

TEST(NpParity, CompactTablesStayWithinMaxError) {
  // Reference: the original's full tables; the compact tables at 1e-6 deviate by <= 1e-6 at every original
  // breakpoint, and baseline scores with them stay within 1e-6 + 1e-9 of the original. On this coarse 150^2
  // grid each step of y is ~1/22500 >> 1e-6, so only about 4x fewer points remain (2000^2: see np_model_test).
  const Fixture fx;
  NpParams m = fx.model();
  for (int c = 0; c < fx.classes(); ++c) {
    const CalibrationTable& full = m.tables[c];
    const CalibrationTable small = compact_table(full, 1e-6);
    double worst = 0;
    for (size_t i = 0; i < full.x.size(); ++i)
      worst = std::max(worst, std::abs(table_value(small, full.x[i]) - full.y[i]));
    std::printf("class %d: %zu -> %zu points, max error %.3e\n", c, full.x.size(), small.x.size(), worst);
    EXPECT_LE(worst, 1e-6);
    EXPECT_LT(small.x.size(), full.x.size() / 3);
    EXPECT_EQ(small.x.back(), full.x.back());
    m.tables[c] = small;
  }
  const TestPoints t = test_points(fx);
  std::vector<double> got(t.orig.size());
  NpScorer(m).score_baseline(t.logits.data(), t.sims.data(), t.rows, got.data());
  expect_scores(t, got, 1e-6 + 1e-9, "baseline, compact tables");
}

TEST(NpParity, FitNpModelReproducesOriginalFit) {
  // fit_np_model on the fixture's training data with the fixture's OOD covariance (the original draws it with
  // NumPy's RNG): classes as fit_gaussian (float32-mean 5e-6, cov 1e-12), tables identical to
  // build_calibration_table of its own Gaussians, and baseline scores within 1e-4 of the original (the only
  // difference: the original's float32-accumulated class means; measured 3.4e-5).
  const Fixture fx;
  const NpParams want = fx.model();
  const auto labels = fx.read<uint8_t>("train_labels.u8");
  const auto logits = fx.read<float>("train_logits.f32"), sims = fx.read<float>("train_sims.f32");
  const int grid_n = fx.index()["grid_n"].get<int>();
  const NpParams m = fit_np_model(logits.data(), sims.data(), labels.data(), static_cast<int64_t>(labels.size()),
                                 fx.classes(), 1, grid_n, want.ood, 0.0);
  const double M = fx.index()["max_logit"].get<double>();
  ASSERT_EQ(m.classes.size(), 3u);
  EXPECT_DOUBLE_EQ(m.lut.logit_max, M + 5);
  EXPECT_DOUBLE_EQ(m.lut.logit_min, -M - 5);
  for (int c = 0; c < fx.classes(); ++c) {
    for (int k = 0; k < 2; ++k) EXPECT_LE(rel(m.classes[c].mean[k], want.classes[c].mean[k]), 5e-6);
    for (int k = 0; k < 4; ++k)
      EXPECT_LE(rel(m.classes[c].cov[k / 2][k % 2], want.classes[c].cov[k / 2][k % 2]), 1e-12);
    const CalibrationTable t = build_calibration_table(m.classes[c], m.ood, M, grid_n);
    EXPECT_EQ(t.x, m.tables[c].x);
    EXPECT_EQ(t.y, m.tables[c].y);
  }
  const TestPoints t = test_points(fx);
  std::vector<double> got(t.orig.size());
  NpScorer(m).score_baseline(t.logits.data(), t.sims.data(), t.rows, got.data());
  expect_scores(t, got, 1e-4, "baseline, model fitted by pixood");
}

}  // namespace
}  // namespace pixood
