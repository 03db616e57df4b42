// Precomputed float64 log-density of a Gaussian2 (shared by the table builder, the LUT builder and the scorers).
#pragma once
#include <cmath>
#include <numbers>

#include "model/np_model.h"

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

}  // namespace pixood
