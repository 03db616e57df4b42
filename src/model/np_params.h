// The Neyman-Pearson model of the scoring stage: per-class 2-D Gaussians in z_c = (logit_c, sim_c), the shared
// OOD reference Gaussian, the calibration tables F_c(r) and the grid LUT, with the fitting procedure.
#pragma once
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace pixood {

// A 2-D Gaussian over (logit, sim); cov is symmetric.
struct Gaussian2 {
  double mean[2] = {0, 0};
  double cov[2][2] = {{1, 0}, {0, 1}};
};

// F_c as its finite breakpoints: x strictly increasing, > 0, finite; y nondecreasing in [0, 1] (up to the
// ~1e-15 by which the original's running sum over the normalising total can pass 1). The function is linear in
// r through (0, 0) and the points, and flat at the last y from the last x up to +inf (the original's last
// segment, to (+inf, 1), has slope 0).
struct CalibrationTable {
  std::vector<double> x, y;
};

// F_c(r_c(z)) sampled on a uniform grid, read by bilinear interpolation. align_corners = true: node (i, j) sits
// at logit = logit_min + j (logit_max - logit_min) / (n_logit - 1), sim = sim_min + i (sim_max - sim_min) /
// (n_sim - 1); outside the range the coordinates are clamped to the border (grid_sample padding "border").
struct LutGrid {
  double logit_min = 0, logit_max = 0, sim_min = 0, sim_max = 1;
  int n_logit = 200, n_sim = 200;
  std::vector<float> values;  // [C, n_sim, n_logit] f32
};

struct NpParams {
  std::vector<Gaussian2> classes;
  Gaussian2 ood;  // mean (0, 0)
  std::vector<CalibrationTable> tables;
  LutGrid lut;
};

// The grid LUT of a model's classes and tables: values[c, i, j] = baseline score (float64, rounded to float32)
// at node (i, j), logit axis [logit_min, logit_max], sim axis [0, 1], n x n nodes (model/np_lut.cpp).
LutGrid build_lut(const NpParams& model, double logit_min, double logit_max, int n = 200);

// Mean and unbiased (N - 1) covariance of the pairs (logits[i], sims[i]), as np.mean / np.cov compute them (in
// float64; the original's np.mean over its float32 pairs accumulates in float32, ~1e-7 relative away). Needs
// at least 2 pairs.
Gaussian2 fit_gaussian(std::span<const double> logits, std::span<const double> sims);

// NumPy's default ("linear") quantile: sorted[h] interpolated at h = q (n - 1).
double quantile_linear(std::vector<double> values, double q);

// The OOD reference scales: sigma_logit = mean_c q90(logit_c | c) / 4, sigma_sim = mean_c q90(sim_c | c) / 8,
// q90 over each class's own patches. Throws naming a class with no patches.
struct OodScales {
  double sigma_logit = 0, sigma_sim = 0;
  std::vector<double> logit_q90, sim_q90;  // per class
};
OodScales ood_scales(const float* logits, const float* sims, const uint8_t* labels, int64_t n, int classes);

// Mean (0, 0), covariance = the sample covariance (np.cov) of 10 000 draws (N(0, sigma_logit), N(0, sigma_sim)),
// all logit draws first, from pixood::Rng(seed) (splitmix64 + Box-Muller: the same on every platform).
Gaussian2 make_ood_reference(double sigma_logit, double sigma_sim, uint64_t seed);

// Throws pixood::Error naming `what` unless g is finite, symmetric and positive definite by SciPy's rule (the
// smaller eigenvalue must exceed 1e6 * DBL_EPSILON * the larger; SciPy's evaluation refuses singular ones).
void check_gaussian(const Gaussian2& g, const std::string& what);
// Throws naming `what` unless the table satisfies the CalibrationTable invariants (non-empty).
void check_table(const CalibrationTable& t, const std::string& what);
// Classes, tables and the LUT (when present) consistent and valid; errors name the class.
void check_np_model(const NpParams& model);

// The original's table: on the grid_n x grid_n grid (logit axis linspace(-M - 5, M + 5), sim axis
// linspace(0, 1), nodes sim-major) p = N(z; cls) and r = p / N(z; ood) (SciPy's pdf: logpdf then exp, float64);
// nodes sorted by r ascending; from the second node on, a node whose r equals the previous one is skipped,
// otherwise x = (r_i + r_{i-1}) / 2 and y += p_i are appended; y /= sum p (NumPy's pairwise sum). Kept
// finite: the walk stops at the first r = +inf or NaN (p_ood underflow; the original's points there only affect
// r = +inf lookups); an x == 0 (only if 0.5 * the smallest positive r underflows) is dropped and equal x are
// merged, keeping the later y (the value right of the point, as np.interp uses it).
CalibrationTable build_calibration_table(const Gaussian2& cls, const Gaussian2& ood, double max_logit, int grid_n);

// A subset of full's breakpoints (the last always kept) whose linear interpolation, through (0, 0), deviates
// from full by at most max_error at every original breakpoint, hence everywhere (between two original
// breakpoints both are linear; beyond the last both are flat). Greedy cone ("swing door") algorithm: from the
// current anchor, scan forward keeping the cone of slopes that stay within max_error of every point passed;
// the farthest point whose own slope lies in the cone becomes the next anchor.
CalibrationTable compact_table(const CalibrationTable& full, double max_error);

// F evaluated as the original's interp1d (np.interp) on [0, x..., +inf] -> [0, y..., 1], except at r = +inf,
// where it returns the last y (the limit) instead of 1. NaN for NaN.
double table_value(const CalibrationTable& t, double r);

// Fits the model on training patches: logits, sims [n, classes] f32, labels [n] (255 = ignore; other values
// must be < classes). M = the largest logit of the whole array (as np.max(logits) in the original). The OOD
// reference is make_ood_reference(ood_scales(...), seed) unless given. Tables are built at grid_n and then
// compacted at table_max_error (0 keeps the full tables). The LUT covers logit [-M - 5, M + 5], sim [0, 1].
NpParams fit_np_model(const float* logits, const float* sims, const uint8_t* labels, int64_t n, int classes,
                     uint64_t seed, int grid_n = 2000, std::optional<Gaussian2> ood = {},
                     double table_max_error = 1e-6);

}  // namespace pixood
