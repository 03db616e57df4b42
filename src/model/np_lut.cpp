// The grid LUT of an N–P model: the baseline reference score (SciPy's densities, float64) at every node.
#include <cmath>

#include "core/check.h"
#include "core/thread_pool.h"
#include "model/np_density.h"
#include "model/np_params.h"

namespace pixood {

LutGrid build_lut(const NpParams& model, double logit_min, double logit_max, int n) {
  PIXOOD_CHECK(n >= 2, "LUT: needs at least 2 nodes per axis, got {}", n);
  PIXOOD_CHECK(std::isfinite(logit_min) && std::isfinite(logit_max) && logit_max > logit_min,
               "LUT: logit range [{}, {}] is empty or not finite", logit_min, logit_max);
  PIXOOD_CHECK(model.tables.size() == model.classes.size(), "LUT: {} classes but {} tables", model.classes.size(),
               model.tables.size());
  check_gaussian(model.ood, "LUT: OOD reference");
  const int classes = static_cast<int>(model.classes.size());
  std::vector<ScipyGaussian> gc;
  for (int c = 0; c < classes; ++c) {
    check_gaussian(model.classes[static_cast<size_t>(c)], fmt::format("LUT: class {}", c));
    check_table(model.tables[static_cast<size_t>(c)], fmt::format("LUT: class {}", c));
    gc.emplace_back(model.classes[static_cast<size_t>(c)]);
  }
  const ScipyGaussian go(model.ood);
  LutGrid g;
  g.logit_min = logit_min;
  g.logit_max = logit_max;
  g.sim_min = 0;
  g.sim_max = 1;
  g.n_logit = g.n_sim = n;
  g.values.resize(static_cast<size_t>(classes) * static_cast<size_t>(n) * static_cast<size_t>(n));
  const double dl = (logit_max - logit_min) / (n - 1), ds = 1.0 / (n - 1);
  parallel_for(static_cast<int64_t>(classes) * n, [&](int64_t ci) {
    const int c = static_cast<int>(ci / n), i = static_cast<int>(ci % n);
    const double s = i == n - 1 ? 1.0 : i * ds;
    float* row = g.values.data() + (static_cast<size_t>(c) * n + i) * n;
    for (int j = 0; j < n; ++j) {
      const double l = j == n - 1 ? logit_max : logit_min + j * dl;
      row[j] = static_cast<float>(
          baseline_ref_value(gc[static_cast<size_t>(c)], go, model.tables[static_cast<size_t>(c)], l, s));
    }
  });
  return g;
}

}  // namespace pixood
