// Float64 densities of a Gaussian2 (shared by the table builder, the LUT builder and the scorers): the LDL^T
// log-density, and SciPy's eigendecomposition form that the baseline reference follows.
#pragma once
#include <cmath>
#include <numbers>

#include "model/np_params.h"

namespace pixood {

// log N(z; m, S) = -0.5 (2 log 2pi + log|S| + d_M^2), d_M^2 from the LDL^T factors of S^-1 (two squares,
// no cancellation): d_M^2 = w0 (dl - k ds)^2 + w1 ds^2 with S = [[a, b], [b, c]], k = b / c,
// w0 = c / |S| (1 / the conditional variance of the logit), w1 = 1 / c.
struct LogDensity2 {
  double m0 = 0, m1 = 0, k = 0, w0 = 0, w1 = 0, log_norm = 0;

  LogDensity2() = default;
  explicit LogDensity2(const Gaussian2& g) {
    const double a = g.cov[0][0], b = g.cov[0][1], c = g.cov[1][1];
    const double det = a * c - b * b;
    m0 = g.mean[0];
    m1 = g.mean[1];
    k = b / c;
    w0 = c / det;
    w1 = 1.0 / c;
    // SciPy: rank * log(2 pi) + log_pdet, then + maha.
    log_norm = 2.0 * std::log(2.0 * std::numbers::pi) + std::log(det);
  }
  double maha(double l, double s) const {
    const double ds = s - m1, u = (l - m0) - k * ds;
    return w0 * u * u + w1 * ds * ds;
  }
  double operator()(double l, double s) const { return -0.5 * (log_norm + maha(l, s)); }
};

inline constexpr double kLog2Pi = 1.8378770664093453;  // np.log(2 * np.pi)

// SciPy's multivariate_normal density: eigendecomposition S = u diag(s) u^T, dev whitened by u / sqrt(s),
// logpdf = -0.5 (rank log 2pi + sum log s + |whitened dev|^2).
struct ScipyGaussian {
  double m0, m1, u00, u01, u10, u11, log_pdet;  // U = u / sqrt(s), column-wise

  explicit ScipyGaussian(const Gaussian2& g) : m0(g.mean[0]), m1(g.mean[1]) {
    const double a = g.cov[0][0], b = g.cov[0][1], c = g.cov[1][1];
    const double mid = 0.5 * (a + c), rad = std::hypot(0.5 * (a - c), b);
    const double s1 = mid + rad, s0 = (a * c - b * b) / s1;  // ascending, as eigh returns them
    double v0[2], v1[2];
    if (b == 0) {
      // Diagonal: the eigenvectors are the axes.
      const bool swap = a > c;
      v0[0] = swap ? 0 : 1, v0[1] = swap ? 1 : 0;
      v1[0] = swap ? 1 : 0, v1[1] = swap ? 0 : 1;
    } else {
      // (S - s0 I) v = 0 by either row; the row with the larger diagonal gap cancels least.
      const bool row2 = (c - s0) >= (a - s0);
      const double x0 = row2 ? s0 - c : b, x1 = row2 ? b : s0 - a, n0 = std::hypot(x0, x1);
      v0[0] = x0 / n0, v0[1] = x1 / n0;
      v1[0] = -v0[1], v1[1] = v0[0];
    }
    const double r0 = std::sqrt(1.0 / s0), r1 = std::sqrt(1.0 / s1);
    u00 = v0[0] * r0, u10 = v0[1] * r0;
    u01 = v1[0] * r1, u11 = v1[1] * r1;
    log_pdet = std::log(s0) + std::log(s1);
  }
  double logpdf(double l, double s) const {
    const double d0 = l - m0, d1 = s - m1;
    const double w0 = d0 * u00 + d1 * u10, w1 = d0 * u01 + d1 * u11;
    return -0.5 * (2 * kLog2Pi + log_pdet + (w0 * w0 + w1 * w1));
  }
};

// The original's r = p_c / p_ood; where p_ood underflows, the same ratio from the log densities.
inline double density_ratio(double lpc, double lpo) {
  const double pc = std::exp(lpc), po = std::exp(lpo);
  return po > 0 ? pc / po : std::exp(lpc - lpo);
}

// The baseline reference score at (l, s): F_c(r) with r from SciPy's densities.
inline double baseline_ref_value(const ScipyGaussian& gc, const ScipyGaussian& go, const CalibrationTable& t,
                                 double l, double s) {
  return table_value(t, density_ratio(gc.logpdf(l, s), go.logpdf(l, s)));
}

}  // namespace pixood
