// Prototype training: the condensation / soft k-means objective with its gradient, running assignments,
// re-seeding and the final valid-centre selection, restated from the original's DiffKMeansMultiClassv2.
#include "fit/prototype_fit.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "core/check.h"
#include "fit/adamw.h"
#include "fit/train_ops.h"

namespace pixood {

namespace {

constexpr double kTauMax = 100.0, kTauMin = 0.01, kSigmoidTemp = 2.0;
constexpr double kAssignmentDecay = 0.001;  // decay_assign
constexpr int64_t kRowChunk = 4096;         // patches per GEMM block of the objective
constexpr int64_t kParallelMin = 16384;     // elements below which a pass runs on one thread

// The whitened patches of each class of a batch, gathered contiguously.
struct ClassGroups {
  std::vector<std::vector<float>> x;  // per class [n_c, D]
};

void whiten(std::vector<float>& x, int64_t dim, const std::vector<float>& median, const std::vector<float>& sd) {
  const int64_t n = static_cast<int64_t>(x.size()) / dim;
#pragma omp parallel for schedule(static) if (n * dim > kParallelMin)
  for (int64_t i = 0; i < n; ++i) {
    float* row = x.data() + i * dim;
    for (int64_t d = 0; d < dim; ++d) row[d] = (row[d] - median[static_cast<size_t>(d)]) / sd[static_cast<size_t>(d)];
  }
}

void check_batch(const PatchBatch& pb, size_t b, int classes, int64_t dim) {
  PIXOOD_CHECK(pb.x.size() == pb.labels.size() * static_cast<size_t>(dim),
               "prototype batch {}: {} values for {} patches of width {}", b, pb.x.size(), pb.labels.size(), dim);
  for (uint8_t l : pb.labels)
    PIXOOD_CHECK(l < classes, "prototype batch {}: label {} is not a class (0..{})", b, l, classes - 1);
}

void group(const PatchBatch& pb, int classes, int64_t dim, ClassGroups& g) {
  g.x.assign(static_cast<size_t>(classes), {});
  for (size_t i = 0; i < pb.labels.size(); ++i) {
    auto& dst = g.x[pb.labels[i]];
    dst.insert(dst.end(), pb.x.begin() + static_cast<int64_t>(i) * dim, pb.x.begin() + static_cast<int64_t>(i + 1) * dim);
  }
}

// Index of the nearest valid centre of each row (ties: the lower index).
void nearest_valid(const float* x, int64_t n, int64_t dim, const float* mu, const uint8_t* valid, int64_t K,
                   std::vector<int64_t>& out) {
  out.assign(static_cast<size_t>(n), -1);
  std::vector<float> mm(static_cast<size_t>(K)), dot(static_cast<size_t>(std::min(n, kRowChunk) * K));
  for (int64_t k = 0; k < K; ++k) {
    float s = 0;
    for (int64_t d = 0; d < dim; ++d) s += mu[k * dim + d] * mu[k * dim + d];
    mm[static_cast<size_t>(k)] = s;
  }
  for (int64_t c0 = 0; c0 < n; c0 += kRowChunk) {
    const int64_t m = std::min(kRowChunk, n - c0);
    gemm<float>(false, true, m, K, dim, 1.0f, x + c0 * dim, dim, mu, dim, 0.0f, dot.data(), K);
#pragma omp parallel for schedule(static) if (m * K > kParallelMin)
    for (int64_t i = 0; i < m; ++i) {
      float best = 0;
      int64_t arg = -1;
      for (int64_t k = 0; k < K; ++k) {
        if (!valid[k]) continue;
        const float v = mm[static_cast<size_t>(k)] - 2 * dot[static_cast<size_t>(i * K + k)];
        if (arg < 0 || v < best) {
          best = v;
          arg = k;
        }
      }
      out[static_cast<size_t>(c0 + i)] = arg;
    }
  }
}

}  // namespace

KnnType parse_knn_type(std::string_view name) {
  if (name == "condensation") return KnnType::Condensation;
  if (name == "softkmeans") return KnnType::SoftKMeans;
  fail("unknown option knn_type '{}' (expected condensation or softkmeans)", name);
}

std::string_view knn_type_name(KnnType type) {
  return type == KnnType::Condensation ? "condensation" : "softkmeans";
}

double tau_from_theta(double theta) {
  return kTauMax / (1.0 + std::exp(-theta / kSigmoidTemp)) + kTauMin;
}

double theta_from_tau(double tau) {
  const double q = tau / kTauMax;
  return -kSigmoidTemp * std::log((1.0 - q) / q);
}

template <class T>
T cluster_class_loss(KnnType type, const T* x, int64_t n, int64_t dim, const T* mu, const T* theta,
                     const uint8_t* valid, int64_t K, T temperature, T* grad_mu, T* grad_theta, T* assign_sum) {
  const bool cond = type == KnnType::Condensation;
  PIXOOD_CHECK(!cond || theta, "condensation objective needs the spreads");
  std::vector<int64_t> vk;
  for (int64_t k = 0; k < K; ++k)
    if (valid[k]) vk.push_back(k);
  if (vk.empty() || n == 0) return T(0);
  const T scale = static_cast<T>(100.0 / std::sqrt(static_cast<double>(dim)));
  const T inv_n = static_cast<T>(1.0 / static_cast<double>(n));
  std::vector<T> tau(static_cast<size_t>(K), T(1)), log_tau(static_cast<size_t>(K), T(0)), mm(static_cast<size_t>(K));
  for (int64_t k = 0; k < K; ++k) {
    if (cond) {
      tau[static_cast<size_t>(k)] = static_cast<T>(tau_from_theta(static_cast<double>(theta[k])));
      log_tau[static_cast<size_t>(k)] = std::log(tau[static_cast<size_t>(k)]);
    }
    T s = 0;
    for (int64_t d = 0; d < dim; ++d) s += mu[k * dim + d] * mu[k * dim + d];
    mm[static_cast<size_t>(k)] = s;
  }
  const int64_t rows_max = std::min(n, kRowChunk);
  std::vector<T> w(static_cast<size_t>(rows_max * K)), r(w.size()), dist(w.size());
  std::vector<T> loss_rows(static_cast<size_t>(rows_max));
  std::vector<T> wsum(static_cast<size_t>(K), T(0)), rsum(static_cast<size_t>(K), T(0)), dtau(static_cast<size_t>(K), T(0));
  double total = 0;
  for (int64_t c0 = 0; c0 < n; c0 += kRowChunk) {
    const int64_t m = std::min(kRowChunk, n - c0);
    const T* xc = x + c0 * dim;
    gemm<T>(false, true, m, K, dim, T(1), xc, dim, mu, dim, T(0), w.data(), K);
#pragma omp parallel for schedule(static) if (m * (K + dim) > kParallelMin)
    for (int64_t i = 0; i < m; ++i) {
      T* wi = w.data() + i * K;
      T* ri = r.data() + i * K;
      T* di = dist.data() + i * K;
      T xx = 0;
      for (int64_t d = 0; d < dim; ++d) xx += xc[i * dim + d] * xc[i * dim + d];
      T mx = 0;
      bool first = true;
      for (int64_t k : vk) {
        const T d2 = xx + mm[static_cast<size_t>(k)] - 2 * wi[k];
        const T d = d2 > 0 ? std::sqrt(d2) : T(0);
        wi[k] = d;  // the Euclidean distance, until it is replaced by the GEMM weight below
        di[k] = scale * d;
        const T s = -temperature * di[k];
        if (first || s > mx) mx = s;
        first = false;
      }
      T z = 0;
      for (int64_t k : vk) {
        ri[k] = std::exp(-temperature * di[k] - mx);
        z += ri[k];
      }
      T li = 0;
      for (int64_t k : vk) {
        ri[k] /= z;
        const T g = cond ? di[k] / tau[static_cast<size_t>(k)] + log_tau[static_cast<size_t>(k)] : di[k] * di[k];
        li += ri[k] * g;
      }
      for (int64_t k = 0; k < K; ++k) {
        if (!valid[k]) {
          wi[k] = 0;
          ri[k] = 0;
          di[k] = 0;
          continue;
        }
        const T g = cond ? di[k] / tau[static_cast<size_t>(k)] + log_tau[static_cast<size_t>(k)] : di[k] * di[k];
        const T g_prime = cond ? T(1) / tau[static_cast<size_t>(k)] : 2 * di[k];
        // ∂ℓ/∂dist_k: the direct term plus the softmax's, r_k (g'_k − T (g_k − ℓ)).
        const T grad_dist = inv_n * ri[k] * (g_prime - temperature * (g - li));
        const T d = wi[k];
        wi[k] = d > 0 ? scale * grad_dist / d : T(0);
      }
      loss_rows[static_cast<size_t>(i)] = li;
    }
    for (int64_t i = 0; i < m; ++i) total += static_cast<double>(loss_rows[static_cast<size_t>(i)]);
#pragma omp parallel for schedule(static) if (m * K > kParallelMin)
    for (int64_t k = 0; k < K; ++k) {
      if (!valid[k]) continue;
      T ws = 0, rs = 0, dt = 0;
      const T t = tau[static_cast<size_t>(k)];
      for (int64_t i = 0; i < m; ++i) {
        const size_t at = static_cast<size_t>(i * K + k);
        ws += w[at];
        rs += r[at];
        if (cond) dt += r[at] * (T(1) / t - dist[at] / (t * t));
      }
      wsum[static_cast<size_t>(k)] += ws;
      rsum[static_cast<size_t>(k)] += rs;
      dtau[static_cast<size_t>(k)] += inv_n * dt;
    }
    // Σ_i W_ik (μ_k − x_i): the x part as one GEMM.
    if (grad_mu) gemm<T>(true, false, K, dim, m, T(-1), w.data(), K, xc, dim, T(1), grad_mu, dim);
  }
  for (int64_t k = 0; k < K; ++k) {
    if (!valid[k]) continue;
    if (grad_mu) {
      const T ws = wsum[static_cast<size_t>(k)];
      for (int64_t d = 0; d < dim; ++d) grad_mu[k * dim + d] += ws * mu[k * dim + d];
    }
    if (cond && grad_theta) {
      const double s = 1.0 / (1.0 + std::exp(-static_cast<double>(theta[k]) / kSigmoidTemp));
      grad_theta[k] += dtau[static_cast<size_t>(k)] * static_cast<T>(kTauMax * s * (1 - s) / kSigmoidTemp);
    }
    if (assign_sum) assign_sum[k] += rsum[static_cast<size_t>(k)];
  }
  return static_cast<T>(total / static_cast<double>(n));
}

template float cluster_class_loss<float>(KnnType, const float*, int64_t, int64_t, const float*, const float*,
                                         const uint8_t*, int64_t, float, float*, float*, float*);
template double cluster_class_loss<double>(KnnType, const double*, int64_t, int64_t, const double*, const double*,
                                           const uint8_t*, int64_t, double, double*, double*, double*);

namespace {

// The whitening statistics of the pooled initialisation data: torch.median (the lower middle value) and the
// unbiased torch.std per channel. A constant channel (std 0) is left unscaled instead of dividing by zero.
void whitening_stats(const std::vector<std::vector<float>>& init, int64_t dim, std::vector<float>& median,
                     std::vector<float>& sd) {
  int64_t n = 0;
  for (const auto& v : init) n += static_cast<int64_t>(v.size()) / dim;
  median.assign(static_cast<size_t>(dim), 0.0f);
  sd.assign(static_cast<size_t>(dim), 1.0f);
#pragma omp parallel for schedule(static) if (n * dim > kParallelMin)
  for (int64_t d = 0; d < dim; ++d) {
    std::vector<float> col;
    col.reserve(static_cast<size_t>(n));
    for (const auto& v : init)
      for (size_t i = static_cast<size_t>(d); i < v.size(); i += static_cast<size_t>(dim)) col.push_back(v[i]);
    double mean = 0;
    for (float f : col) mean += f;
    mean /= static_cast<double>(n);
    double ss = 0;
    for (float f : col) ss += (f - mean) * (f - mean);
    const double s = n > 1 ? std::sqrt(ss / static_cast<double>(n - 1)) : 0.0;
    auto mid = col.begin() + (n - 1) / 2;
    std::nth_element(col.begin(), mid, col.end());
    median[static_cast<size_t>(d)] = *mid;
    sd[static_cast<size_t>(d)] = s > 0 && std::isfinite(s) ? static_cast<float>(s) : 1.0f;
  }
}

}  // namespace

PrototypeFit fit_prototypes(size_t batches, const PatchBatchSource& source, int classes, int64_t dim,
                            const std::vector<std::string>& names, const PrototypeFitOptions& o,
                            const FitProgress& progress) {
  PIXOOD_CHECK(batches > 0, "prototype training: no batches");
  PIXOOD_CHECK(classes > 0 && dim > 0, "prototype training: {} classes of width {}", classes, dim);
  PIXOOD_CHECK(o.prototypes > 0, "--prototypes must be positive, got {}", o.prototypes);
  PIXOOD_CHECK(o.epochs >= 0, "prototype epochs must be >= 0, got {}", o.epochs);
  PIXOOD_CHECK(o.init_tau > 0 && o.init_tau < kTauMax, "init tau must lie in (0, 100), got {}", o.init_tau);
  const int64_t K = o.prototypes, C = classes;
  const auto class_name = [&](int64_t c) {
    return static_cast<size_t>(c) < names.size() ? names[static_cast<size_t>(c)] : fmt::format("class{}", c);
  };
  Rng rng(o.seed ^ 0x6b6d65616e73ULL);
  std::vector<size_t> order(batches);
  std::iota(order.begin(), order.end(), size_t{0});
  PrototypeFit out;

  // Initialisation data: batches in a shuffled order until every class has more than max_init_per_class.
  std::vector<std::vector<float>> init(static_cast<size_t>(C));
  PatchBatch pb;
  seeded_shuffle(order, rng);
  const auto count = [&](int64_t c) { return static_cast<int64_t>(init[static_cast<size_t>(c)].size()) / dim; };
  for (size_t b : order) {
    source(b, pb);
    check_batch(pb, b, classes, dim);
    ClassGroups g;
    group(pb, classes, dim, g);
    for (int64_t c = 0; c < C; ++c) {
      if (g.x[static_cast<size_t>(c)].empty() || count(c) > o.max_init_per_class) continue;
      auto& dst = init[static_cast<size_t>(c)];
      dst.insert(dst.end(), g.x[static_cast<size_t>(c)].begin(), g.x[static_cast<size_t>(c)].end());
    }
    bool full = true;
    for (int64_t c = 0; c < C; ++c) full = full && count(c) > o.max_init_per_class;
    if (full) break;
  }
  for (int64_t c = 0; c < C; ++c) {
    PIXOOD_CHECK(count(c) > 0, "class {} '{}' has no training patches (no patch with >= 90% of its pixels labelled {})",
                 c, class_name(c), c);
    out.init_patches.push_back(count(c));
  }
  whitening_stats(init, dim, out.median, out.stddev);
  for (auto& v : init) whiten(v, dim, out.median, out.stddev);

  // Centres: K distinct patches of the class, or K draws with replacement plus U(−0.05, 0.05) noise.
  std::vector<float> mu(static_cast<size_t>(C * K * dim)), theta(static_cast<size_t>(C * K),
                                                                 static_cast<float>(theta_from_tau(o.init_tau)));
  for (int64_t c = 0; c < C; ++c) {
    const auto& data = init[static_cast<size_t>(c)];
    const int64_t n = count(c);
    float* dst = mu.data() + c * K * dim;
    if (n > K) {
      std::vector<size_t> idx(static_cast<size_t>(n));
      std::iota(idx.begin(), idx.end(), size_t{0});
      for (int64_t k = 0; k < K; ++k) {
        std::swap(idx[static_cast<size_t>(k)], idx[static_cast<size_t>(k) + seeded_index(rng, static_cast<size_t>(n - k))]);
        std::copy_n(data.begin() + static_cast<int64_t>(idx[static_cast<size_t>(k)]) * dim, dim, dst + k * dim);
      }
    } else {
      for (int64_t k = 0; k < K; ++k) {
        const auto i = static_cast<int64_t>(seeded_index(rng, static_cast<size_t>(n)));
        for (int64_t d = 0; d < dim; ++d)
          dst[k * dim + d] = data[static_cast<size_t>(i * dim + d)] + static_cast<float>(0.1 * (rng.uniform() - 0.5));
      }
    }
  }
  init.clear();

  const bool cond = o.type == KnnType::Condensation;
  std::vector<double> ra(static_cast<size_t>(C * K), 1.0), rb(static_cast<size_t>(C), 1.0);
  std::vector<int64_t> class_t(static_cast<size_t>(C), 0);
  const auto thr = [&](int64_t c) { return rb[static_cast<size_t>(c)] / static_cast<double>(K) * o.reset_thr; };
  const auto valid_mask = [&](int64_t c, std::vector<uint8_t>& v) {
    v.resize(static_cast<size_t>(K));
    for (int64_t k = 0; k < K; ++k) v[static_cast<size_t>(k)] = ra[static_cast<size_t>(c * K + k)] > thr(c);
  };
  // The spreads only get a gradient from the condensation objective (soft k-means leaves them out of the graph).
  std::vector<int64_t> sizes = {static_cast<int64_t>(mu.size())};
  if (cond) sizes.push_back(static_cast<int64_t>(theta.size()));
  AdamWConfig cfg;
  cfg.weight_decay = 0.0;
  AdamW opt(cfg, sizes);
  std::vector<float> gmu(mu.size()), gth(theta.size()), asum(static_cast<size_t>(K));
  std::vector<uint8_t> valid;
  ClassGroups g;
  int64_t iteration = 0;
  const int64_t reset_every = std::max<int64_t>(1, static_cast<int64_t>(0.5 * static_cast<double>(batches)));
  const int64_t total_steps = static_cast<int64_t>(batches) * o.epochs;
  for (int epoch = 0; epoch < o.epochs; ++epoch) {
    seeded_shuffle(order, rng);
    const auto temperature = static_cast<float>(cosine_ramp(o.temp_start, o.temp_end, epoch, o.epochs));
    const double lr = cosine_lr(o.lr, epoch, o.epochs);
    double epoch_loss = 0;
    for (size_t bi = 0; bi < batches; ++bi) {
      source(order[bi], pb);
      check_batch(pb, order[bi], classes, dim);
      whiten(pb.x, dim, out.median, out.stddev);
      group(pb, classes, dim, g);
      std::fill(gmu.begin(), gmu.end(), 0.0f);
      std::fill(gth.begin(), gth.end(), 0.0f);
      double loss = 0;
      for (int64_t c = 0; c < C; ++c) {
        const auto& xc = g.x[static_cast<size_t>(c)];
        const int64_t n = static_cast<int64_t>(xc.size()) / dim;
        if (n == 0) continue;
        valid_mask(c, valid);
        std::fill(asum.begin(), asum.end(), 0.0f);
        loss += cluster_class_loss<float>(o.type, xc.data(), n, dim, mu.data() + c * K * dim, theta.data() + c * K,
                                          valid.data(), K, temperature, gmu.data() + c * K * dim,
                                          cond ? gth.data() + c * K : nullptr, asum.data());
        // Bias-corrected exponential averages of the soft assignment counts and of the class's batch size.
        const int64_t t = ++class_t[static_cast<size_t>(c)];
        const double qt = kAssignmentDecay / (1.0 - std::pow(1.0 - kAssignmentDecay, static_cast<double>(t)));
        for (int64_t k = 0; k < K; ++k) {
          double& a = ra[static_cast<size_t>(c * K + k)];
          a = (1.0 - qt) * a + qt * asum[static_cast<size_t>(k)];
        }
        rb[static_cast<size_t>(c)] = (1.0 - qt) * rb[static_cast<size_t>(c)] + qt * static_cast<double>(n);
      }
      std::vector<float*> params = {mu.data()};
      std::vector<const float*> grads = {gmu.data()};
      if (cond) {
        params.push_back(theta.data());
        grads.push_back(gth.data());
      }
      opt.step(params, grads, lr);
      PIXOOD_CHECK(std::isfinite(loss), "prototype training: the loss became {} at epoch {}", loss, epoch);
      epoch_loss += loss;
      ++iteration;
      if (o.reinit && epoch >= 1 && iteration % reset_every == 0 && epoch < 0.9 * o.epochs) {
        const float jitter = static_cast<float>(1e-6 / std::sqrt(static_cast<double>(dim)));
        for (int64_t c = 0; c < C; ++c) {
          const auto& xc = g.x[static_cast<size_t>(c)];
          const int64_t n = static_cast<int64_t>(xc.size()) / dim;
          if (n == 0) continue;
          const double th = thr(c);
          for (int64_t k = 0; k < K; ++k) {
            if (!(ra[static_cast<size_t>(c * K + k)] < th)) continue;
            const auto i = static_cast<int64_t>(seeded_index(rng, static_cast<size_t>(n)));
            float* m = mu.data() + (c * K + k) * dim;
            for (int64_t d = 0; d < dim; ++d)
              m[d] = xc[static_cast<size_t>(i * dim + d)] + jitter * static_cast<float>(rng.uniform());
            ra[static_cast<size_t>(c * K + k)] = 1.1 * th;
            ++out.resets;
          }
        }
      }
      if (progress) {
        progress(static_cast<int64_t>(epoch) * static_cast<int64_t>(batches) + static_cast<int64_t>(bi) + 1,
                 total_steps, fmt::format("epoch {}/{} loss {:.4f}", epoch + 1, o.epochs, loss));
      }
    }
    out.epoch_loss.push_back(epoch_loss / static_cast<double>(batches));
  }

  // Valid centres: running assignment above the threshold and nearest centre of at least one training patch.
  std::vector<int64_t> hits(static_cast<size_t>(C * K), 0), nearest;
  std::vector<std::vector<uint8_t>> valid_train(static_cast<size_t>(C));
  for (int64_t c = 0; c < C; ++c) {
    valid_mask(c, valid_train[static_cast<size_t>(c)]);
    out.valid_after_training.push_back(static_cast<int>(
        std::count(valid_train[static_cast<size_t>(c)].begin(), valid_train[static_cast<size_t>(c)].end(), 1)));
  }
  for (size_t b = 0; b < batches; ++b) {
    source(b, pb);
    check_batch(pb, b, classes, dim);
    whiten(pb.x, dim, out.median, out.stddev);
    group(pb, classes, dim, g);
    for (int64_t c = 0; c < C; ++c) {
      const auto& xc = g.x[static_cast<size_t>(c)];
      const int64_t n = static_cast<int64_t>(xc.size()) / dim;
      if (n == 0 || out.valid_after_training[static_cast<size_t>(c)] == 0) continue;
      nearest_valid(xc.data(), n, dim, mu.data() + c * K * dim, valid_train[static_cast<size_t>(c)].data(), K, nearest);
      for (int64_t k : nearest) ++hits[static_cast<size_t>(c * K + k)];
    }
  }
  for (int64_t c = 0; c < C; ++c) {
    std::vector<int64_t> keep;
    for (int64_t k = 0; k < K; ++k) {
      if (hits[static_cast<size_t>(c * K + k)] == 0) ra[static_cast<size_t>(c * K + k)] = 0;
      if (ra[static_cast<size_t>(c * K + k)] > thr(c)) keep.push_back(k);
    }
    if (keep.empty()) {
      // Never an empty class in a model: keep the centre most patches chose (or the most assigned one).
      int64_t best = 0;
      for (int64_t k = 1; k < K; ++k) {
        const auto at = static_cast<size_t>(c * K + k), bt = static_cast<size_t>(c * K + best);
        if (hits[at] > hits[bt] || (hits[at] == hits[bt] && ra[at] > ra[bt])) best = k;
      }
      keep.push_back(best);
      out.fallbacks.push_back(class_name(c));
    }
    out.valid.push_back(static_cast<int>(keep.size()));
    Tensor p = Tensor::zeros(DType::F32, {static_cast<int64_t>(keep.size()), dim});
    float* dst = p.mutable_data_as<float>();
    for (size_t j = 0; j < keep.size(); ++j) {
      const float* m = mu.data() + (c * K + keep[j]) * dim;
      for (int64_t d = 0; d < dim; ++d)
        dst[static_cast<int64_t>(j) * dim + d] = m[d] * out.stddev[static_cast<size_t>(d)] + out.median[static_cast<size_t>(d)];
    }
    out.prototypes.push_back(std::move(p));
  }
  return out;
}

}  // namespace pixood
