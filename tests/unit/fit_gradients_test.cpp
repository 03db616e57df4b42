// The fit's backward passes against double-precision central differences (step 1e-6, |analytic − numeric| ≤
// 1e-6 · max(1, |numeric|)), the float paths against the double ones, AdamW against hand-computed steps.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <vector>

#include "backend/resample.h"
#include "fit/adamw.h"
#include "fit/decoder_fit.h"
#include "fit/prototype_fit.h"
#include "fit/train_ops.h"
#include "model/random_weights.h"
#include "pixood/error.h"

namespace pixood {
namespace {

constexpr double kStep = 1e-6, kTol = 1e-6;

std::vector<double> random_vec(size_t n, uint64_t seed, double sd = 1.0) {
  Rng rng(seed);
  std::vector<double> v(n);
  for (double& x : v) x = sd * rng.normal();
  return v;
}

// Checks analytic[i] against the central difference of loss() in p[i], for every i in `which` (all when empty).
// Returns the largest error seen, relative to max(1, |numeric|).
double check_gradient(std::vector<double>& p, const std::vector<double>& analytic, const std::function<double()>& loss,
                      std::vector<size_t> which = {}) {
  if (which.empty())
    for (size_t i = 0; i < p.size(); ++i) which.push_back(i);
  double worst = 0;
  for (size_t i : which) {
    const double keep = p[i];
    p[i] = keep + kStep;
    const double up = loss();
    p[i] = keep - kStep;
    const double down = loss();
    p[i] = keep;
    const double numeric = (up - down) / (2 * kStep);
    const double err = std::abs(analytic[i] - numeric) / std::max(1.0, std::abs(numeric));
    EXPECT_LE(err, kTol) << "entry " << i << ": analytic " << analytic[i] << ", numeric " << numeric;
    worst = std::max(worst, err);
  }
  return worst;
}

std::vector<float> to_float(const std::vector<double>& v) { return {v.begin(), v.end()}; }

TEST(FitGradients, Linear) {
  const int64_t rows = 5, in = 7, out = 4;
  std::vector<double> x = random_vec(rows * in, 1), w = random_vec(out * in, 2), b = random_vec(out, 3);
  const std::vector<double> r = random_vec(rows * out, 4);  // L = Σ r ⊙ y, so ∂L/∂y = r
  const auto loss = [&] {
    std::vector<double> y(rows * out);
    linear_forward<double>(x.data(), rows, in, w.data(), b.data(), out, y.data());
    double s = 0;
    for (size_t i = 0; i < y.size(); ++i) s += r[i] * y[i];
    return s;
  };
  std::vector<double> dw(w.size()), db(b.size()), dx(x.size());
  linear_backward<double>(x.data(), r.data(), rows, in, w.data(), out, dw.data(), db.data(), dx.data());
  check_gradient(x, dx, loss);
  check_gradient(w, dw, loss);
  check_gradient(b, db, loss);

  // The float path (oneDNN sgemm) computes the same.
  std::vector<float> xf = to_float(x), wf = to_float(w), bf = to_float(b), rf = to_float(r), yf(rows * out),
                     dwf(w.size()), dbf(b.size()), dxf(x.size());
  std::vector<double> y(rows * out);
  linear_forward<double>(x.data(), rows, in, w.data(), b.data(), out, y.data());
  linear_forward<float>(xf.data(), rows, in, wf.data(), bf.data(), out, yf.data());
  linear_backward<float>(xf.data(), rf.data(), rows, in, wf.data(), out, dwf.data(), dbf.data(), dxf.data());
  for (size_t i = 0; i < y.size(); ++i) EXPECT_NEAR(yf[i], y[i], 1e-5);
  for (size_t i = 0; i < dw.size(); ++i) EXPECT_NEAR(dwf[i], dw[i], 1e-5);
  for (size_t i = 0; i < db.size(); ++i) EXPECT_NEAR(dbf[i], db[i], 1e-5);
  for (size_t i = 0; i < dx.size(); ++i) EXPECT_NEAR(dxf[i], dx[i], 1e-5);
}

TEST(FitGradients, Gelu) {
  std::vector<double> x = random_vec(40, 5, 2.0);
  x[0] = 0;
  x[1] = -6;
  const std::vector<double> r = random_vec(40, 6);
  const auto loss = [&] {
    std::vector<double> y(x.size());
    gelu_forward<double>(x.data(), static_cast<int64_t>(x.size()), y.data());
    double s = 0;
    for (size_t i = 0; i < y.size(); ++i) s += r[i] * y[i];
    return s;
  };
  std::vector<double> dx(x.size());
  gelu_backward<double>(x.data(), r.data(), static_cast<int64_t>(x.size()), dx.data());
  check_gradient(x, dx, loss);
  // Known values: gelu(1) = Φ(1) = 0.8413447460685429, gelu'(1) = Φ(1) + φ(1) = 1.0833154705876864.
  const double one = 1.0, g = 1.0;
  double y = 0, d = 0;
  gelu_forward<double>(&one, 1, &y);
  gelu_backward<double>(&one, &g, 1, &d);
  EXPECT_NEAR(y, 0.8413447460685429, 1e-15);
  EXPECT_NEAR(d, 1.0833154705876864, 1e-15);
}

TEST(FitGradients, BilinearUpsamplingAndItsTranspose) {
  for (auto [ih, iw, oh, ow] : {std::array<int, 4>{3, 4, 42, 56}, {2, 5, 7, 11}, {4, 4, 4, 9}, {1, 3, 5, 6}}) {
    const int C = 3;
    std::vector<double> x = random_vec(static_cast<size_t>(ih * iw * C), 7);
    const std::vector<double> r = random_vec(static_cast<size_t>(oh * ow * C), 8);
    const BilinearUpsampler up(ih, iw, oh, ow);
    std::vector<double> scratch;
    const auto loss = [&] {
      std::vector<double> y(r.size());
      up.forward<double>(x.data(), C, y.data(), scratch);
      double s = 0;
      for (size_t i = 0; i < y.size(); ++i) s += r[i] * y[i];
      return s;
    };
    std::vector<double> dx(x.size());
    up.backward<double>(r.data(), C, dx.data(), scratch);
    check_gradient(x, dx, loss);

    // Forward in float equals the planar PyTorch-exact resampler.
    std::vector<float> xf = to_float(x), yf(r.size()), planes(x.size()), sf;
    up.forward<float>(xf.data(), C, yf.data(), sf);
    for (int c = 0; c < C; ++c)
      for (int i = 0; i < ih * iw; ++i) planes[static_cast<size_t>(c * ih * iw + i)] = xf[static_cast<size_t>(i * C + c)];
    const std::vector<float> ref = resize_bilinear(planes, {C, ih, iw}, oh, ow);
    for (int c = 0; c < C; ++c)
      for (int i = 0; i < oh * ow; ++i)
        ASSERT_EQ(yf[static_cast<size_t>(i * C + c)], ref[static_cast<size_t>(c * oh * ow + i)]) << ih << "x" << iw;
  }
}

TEST(FitGradients, CrossEntropyWithIgnore) {
  const int C = 4;
  const int64_t n = 9;
  std::vector<double> z = random_vec(static_cast<size_t>(n * C), 9, 2.0);
  const std::vector<uint8_t> labels = {0, 3, 255, 1, 2, 255, 3, 0, 1};
  const auto loss = [&] {
    const CrossEntropySum s = cross_entropy<double>(z.data(), labels.data(), n, C, nullptr, 0);
    return s.loss / static_cast<double>(s.valid);
  };
  std::vector<double> g(z.size());
  const CrossEntropySum s = cross_entropy<double>(z.data(), labels.data(), n, C, g.data(), 1.0 / 7);
  EXPECT_EQ(s.valid, 7);
  check_gradient(z, g, loss);
  for (int c = 0; c < C; ++c) EXPECT_EQ(g[static_cast<size_t>(2 * C + c)], 0.0);  // ignored rows: no gradient

  // log(e + e² + e³) − 3, as torch.nn.CrossEntropyLoss([[1, 2, 3], [0, 0, 0]], [2, 255]).
  const std::vector<float> zf = {1, 2, 3, 0, 0, 0};
  const std::vector<uint8_t> lf = {2, 255};
  const CrossEntropySum sf = cross_entropy<float>(zf.data(), lf.data(), 2, 3, nullptr, 0);
  EXPECT_EQ(sf.valid, 1);
  EXPECT_NEAR(sf.loss, 0.40760596444438, 1e-6);
  const std::vector<uint8_t> bad = {2, 7};
  EXPECT_THROW(cross_entropy<float>(zf.data(), bad.data(), 2, 3, nullptr, 0), Error);
}

TEST(FitGradients, DecoderChainThroughUpsamplingAndLoss) {
  const int64_t in = 6;
  const int C = 3;
  Mlp<double> net({{in, 5, true}, {5, 4, true}, {4, C, false}});
  uint64_t seed = 20;
  for (size_t l = 0; l < net.shapes.size(); ++l) {
    net.weight[l] = random_vec(net.weight[l].size(), seed++, 0.7);
    net.bias[l] = random_vec(net.bias[l].size(), seed++, 0.3);
  }
  // Two frames of different grids; labels at 3 pixels per patch, some ignored.
  const std::vector<double> f0 = random_vec(2 * 3 * in, 30), f1 = random_vec(1 * 2 * in, 31);
  std::vector<uint8_t> l0(6 * 9), l1(3 * 6);
  Rng rng(32);
  for (uint8_t& v : l0) v = rng.uniform() < 0.2 ? 255 : static_cast<uint8_t>(rng.next() % C);
  for (uint8_t& v : l1) v = rng.uniform() < 0.2 ? 255 : static_cast<uint8_t>(rng.next() % C);
  const std::vector<SegFrame<double>> frames = {{f0.data(), 2, 3, l0.data(), 6, 9}, {f1.data(), 1, 2, l1.data(), 3, 6}};
  MlpWorkspace<double> ws, probe;
  const CrossEntropySum s = mlp_batch_loss<double>(net, frames, ws, true);
  EXPECT_GT(s.valid, 0);
  for (size_t l = 0; l < net.shapes.size(); ++l) {
    const auto loss = [&] { return mlp_batch_loss<double>(net, frames, probe, false).loss; };
    check_gradient(net.weight[l], ws.grad_w[l], loss);
    check_gradient(net.bias[l], ws.grad_b[l], loss);
  }
  // The float path agrees with the double one.
  Mlp<float> nf(net.shapes);
  for (size_t l = 0; l < net.shapes.size(); ++l) {
    nf.weight[l] = to_float(net.weight[l]);
    nf.bias[l] = to_float(net.bias[l]);
  }
  const std::vector<float> g0 = to_float(f0), g1 = to_float(f1);
  const std::vector<SegFrame<float>> ff = {{g0.data(), 2, 3, l0.data(), 6, 9}, {g1.data(), 1, 2, l1.data(), 3, 6}};
  MlpWorkspace<float> wf;
  const CrossEntropySum sf = mlp_batch_loss<float>(nf, ff, wf, true);
  EXPECT_NEAR(sf.loss, s.loss, 1e-5);
  for (size_t l = 0; l < net.shapes.size(); ++l)
    for (size_t i = 0; i < ws.grad_w[l].size(); ++i) EXPECT_NEAR(wf.grad_w[l][i], ws.grad_w[l][i], 1e-5);
}

void check_cluster_objective(KnnType type) {
  const int64_t n = 11, dim = 5, K = 4;
  std::vector<double> x = random_vec(static_cast<size_t>(n * dim), 40), mu = random_vec(static_cast<size_t>(K * dim), 41);
  std::vector<double> theta = {-4.0, -3.0, 0.5, -2.0};
  const std::vector<uint8_t> valid = {1, 1, 0, 1};
  const double temperature = 0.7;
  // Scaled distances are ~100 here: shrink the data so the softmax is not saturated and every term matters.
  for (double& v : x) v *= 0.02;
  for (double& v : mu) v *= 0.02;
  const auto loss = [&] {
    return cluster_class_loss<double>(type, x.data(), n, dim, mu.data(), theta.data(), valid.data(), K, temperature,
                                      nullptr, nullptr, nullptr);
  };
  std::vector<double> gmu(mu.size(), 0.0), gth(theta.size(), 0.0), asum(K, 0.0);
  const double l = cluster_class_loss<double>(type, x.data(), n, dim, mu.data(), theta.data(), valid.data(), K,
                                              temperature, gmu.data(), gth.data(), asum.data());
  EXPECT_NEAR(l, loss(), 1e-15);
  check_gradient(mu, gmu, loss);
  if (type == KnnType::Condensation) check_gradient(theta, gth, loss);
  for (int64_t d = 0; d < dim; ++d) EXPECT_EQ(gmu[static_cast<size_t>(2 * dim + d)], 0.0);  // invalid centre
  EXPECT_EQ(asum[2], 0.0);
  EXPECT_NEAR(asum[0] + asum[1] + asum[3], static_cast<double>(n), 1e-12);  // responsibilities sum to 1 per patch

  std::vector<float> xf = to_float(x), mf = to_float(mu), tf = to_float(theta), gmf(mu.size(), 0.0f),
                     gtf(theta.size(), 0.0f);
  const float lf = cluster_class_loss<float>(type, xf.data(), n, dim, mf.data(), tf.data(), valid.data(), K,
                                             static_cast<float>(temperature), gmf.data(), gtf.data(), nullptr);
  EXPECT_NEAR(lf, l, 1e-4 * std::max(1.0, std::abs(l)));
  for (size_t i = 0; i < gmu.size(); ++i) EXPECT_NEAR(gmf[i], gmu[i], 1e-3 * std::max(1.0, std::abs(gmu[i])));
}

TEST(FitGradients, CondensationObjective) { check_cluster_objective(KnnType::Condensation); }
TEST(FitGradients, SoftKMeansObjective) { check_cluster_objective(KnnType::SoftKMeans); }

TEST(FitGradients, TauParametrisation) {
  // init_tau 10 → θ = −2 log 9, τ(θ) = 10.01 (the original adds 1/100).
  EXPECT_NEAR(theta_from_tau(10), -2 * std::log(9.0), 1e-12);
  EXPECT_NEAR(tau_from_theta(theta_from_tau(10)), 10.01, 1e-12);
  EXPECT_NEAR(tau_from_theta(-1e3), 0.01, 1e-12);
  EXPECT_NEAR(tau_from_theta(1e3), 100.01, 1e-12);
}

TEST(AdamW, MatchesHandComputedSteps) {
  // One step by hand: p = 1, g = 0.5, lr = 0.1, wd = 0.01: p ← 0.999; m = 0.05, v = 0.00025; m̂ = 0.5, v̂ = 0.25;
  // p ← 0.999 − 0.1 · 0.5 / (0.5 + 1e-8).
  AdamWConfig cfg;
  cfg.weight_decay = 0.01;
  AdamW opt(cfg, {1});
  float p = 1.0f;
  const float g = 0.5f;
  float* params[] = {&p};
  const float* grads[] = {&g};
  opt.step(params, grads, 0.1);
  EXPECT_NEAR(p, 0.999 - 0.1 * 0.5 / (0.5 + 1e-8), 1e-7);

  // Three steps of several parameters against the formulas in double.
  const std::vector<double> g1 = {0.3, -1.2, 0.0, 4.0}, g2 = {-0.1, 0.5, 0.0, 3.0}, g3 = {0.2, 0.2, 0.0, -2.0};
  std::vector<double> pd = {0.5, -0.25, 2.0, 1.0}, m(4, 0), v(4, 0);
  std::vector<float> pf(pd.begin(), pd.end());
  AdamWConfig c2;
  c2.beta1 = 0.8;
  c2.beta2 = 0.99;
  c2.eps = 1e-6;
  c2.weight_decay = 0.1;
  AdamW opt2(c2, {4});
  const double lrs[] = {0.05, 0.03, 0.01};
  const std::vector<double>* gs[] = {&g1, &g2, &g3};
  for (int t = 1; t <= 3; ++t) {
    const std::vector<float> gf(gs[t - 1]->begin(), gs[t - 1]->end());
    float* pp[] = {pf.data()};
    const float* gp[] = {gf.data()};
    opt2.step(pp, gp, lrs[t - 1]);
    for (size_t i = 0; i < 4; ++i) {
      const double gi = (*gs[t - 1])[i], lr = lrs[t - 1];
      pd[i] *= 1 - lr * c2.weight_decay;
      m[i] = c2.beta1 * m[i] + (1 - c2.beta1) * gi;
      v[i] = c2.beta2 * v[i] + (1 - c2.beta2) * gi * gi;
      const double mh = m[i] / (1 - std::pow(c2.beta1, t)), vh_root = std::sqrt(v[i]) / std::sqrt(1 - std::pow(c2.beta2, t));
      pd[i] -= lr * mh / (vh_root + c2.eps);
    }
    for (size_t i = 0; i < 4; ++i) EXPECT_NEAR(pf[i], pd[i], 2e-7) << "step " << t << " entry " << i;
  }
  // A parameter with zero gradient only decays.
  EXPECT_NEAR(pf[2], 2.0 * (1 - 0.005) * (1 - 0.003) * (1 - 0.001), 1e-7);
  EXPECT_EQ(opt2.steps(), 3);
}

TEST(AdamW, Schedules) {
  EXPECT_DOUBLE_EQ(cosine_lr(0.1, 0, 100), 0.1);
  EXPECT_NEAR(cosine_lr(0.1, 50, 100), 0.05, 1e-15);
  EXPECT_NEAR(cosine_lr(0.1, 99, 100), 0.1 * (1 + std::cos(M_PI * 0.99)) / 2, 1e-15);
  EXPECT_DOUBLE_EQ(cosine_ramp(0.5, 2.0, 0, 100), 0.5);
  EXPECT_NEAR(cosine_ramp(0.5, 2.0, 50, 100), 1.25, 1e-15);
  EXPECT_NEAR(cosine_ramp(0.5, 2.0, 100, 100), 2.0, 1e-15);
}

}  // namespace
}  // namespace pixood
