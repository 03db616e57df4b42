// The CPU backend's two bf16 paths (backend/cpu/bf16_path.h) against the reference backend: the native oneDNN bf16
// path where this CPU has it, and the fp32 kernels on bf16-rounded operands (what runs where it has none, forced
// elsewhere), each named in the test output. Both are held to the bf16 bound of kernels_test.cpp (2e-2 of the
// largest output, against the fp32 reference on the unrounded inputs); the rounded-operand path also to fp32
// tolerances against the reference on the same rounded operands (the same math). Also: the softmax's fast exp
// against double exp, and the attention kernel on every Highway target this CPU runs.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <hwy/targets.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "backend/backend.h"
#include "backend/cpu/cpu_kernels.h"
#include "backend/cpu/onednn_context.h"
#include "core/half.h"
#include "model/random_weights.h"
#include "support/test_support.h"

namespace pixood {
namespace {

void expect_close(const std::vector<float>& actual, const std::vector<float>& ref, double rel, const char* what) {
  const test::Diff d = test::compare(actual, ref);
  EXPECT_LE(d.max_abs, rel * d.ref_max_abs) << what << ": max abs err " << d.max_abs << " vs ref max " << d.ref_max_abs;
}

std::vector<float> rounded_bf16(std::vector<float> x) {
  for (float& v : x) v = bf16_to_f32(f32_to_bf16(v));
  return x;
}

// The bf16 paths to test on this CPU: the native one where oneDNN has a bf16 matmul, and the fp32 kernels on
// rounded operands (what runs where it has none, forced elsewhere). Says which in the output.
std::vector<cpu::Bf16Path> bf16_paths() {
  static const bool said = [] {
    if (!cpu::bf16_native_available()) {
      std::printf("[ bf16     ] native oneDNN bf16 matmul not available on this CPU: not tested here\n");
    }
    return true;
  }();
  (void)said;
  std::vector<cpu::Bf16Path> paths;
  if (cpu::bf16_native_available()) paths.push_back(cpu::Bf16Path::Native);
  paths.push_back(cpu::Bf16Path::Fp32Kernels);
  return paths;
}

// Forces a bf16 path for its lifetime and names it in the test output (nullopt: leaves the path alone).
class ScopedBf16Path {
 public:
  explicit ScopedBf16Path(std::optional<cpu::Bf16Path> path) : active_(path.has_value()) {
    if (!active_) return;
    cpu::set_bf16_path_for_testing(path);
    std::printf("[ bf16     ] path: %s\n", std::string(cpu::bf16_path_name(*path)).c_str());
  }
  ~ScopedBf16Path() {
    if (active_) cpu::set_bf16_path_for_testing(std::nullopt);
  }
  ScopedBf16Path(const ScopedBf16Path&) = delete;
  ScopedBf16Path& operator=(const ScopedBf16Path&) = delete;

 private:
  bool active_;
};

// Attention as both bf16 paths define it: q (RoPE-rotated, scaled), k (rotated) and v rounded to bf16, scores
// and softmax in double, the normalised probabilities rounded to bf16, p·v in double.
std::vector<float> attention_on_rounded(const std::vector<float>& qkv, const AttentionShape& s) {
  const int64_t n = s.tokens, d = s.head_dim, dim = s.heads * d, half = d / 2;
  const float scale = 1.0f / std::sqrt(static_cast<float>(d));
  const auto rnd = [](float v) { return bf16_to_f32(f32_to_bf16(v)); };
  std::vector<float> out(static_cast<size_t>(n * dim));
  for (int64_t h = 0; h < s.heads; ++h) {
    std::vector<float> q(static_cast<size_t>(n * d)), k(q.size()), v(q.size());
    for (int64_t t = 0; t < n; ++t) {
      const float* sq = qkv.data() + t * 3 * dim + h * d;
      const float* sk = sq + dim;
      for (int64_t c = 0; c < d; ++c) {
        float qc = sq[c], kc = sk[c];
        if (s.rope_cos && t >= s.prefix) {
          const float* cs = s.rope_cos + (t - s.prefix) * d;
          const float* sn = s.rope_sin + (t - s.prefix) * d;
          const int64_t o = c < half ? c + half : c - half;
          const float sign = c < half ? -1.0f : 1.0f;
          qc = sq[c] * cs[c] + sign * sq[o] * sn[c];
          kc = sk[c] * cs[c] + sign * sk[o] * sn[c];
        }
        q[t * d + c] = rnd(qc * scale);
        k[t * d + c] = rnd(kc);
        v[t * d + c] = rnd(sk[dim + c]);
      }
    }
    std::vector<double> p(static_cast<size_t>(n));
    for (int64_t i = 0; i < n; ++i) {
      double mx = -HUGE_VAL, sum = 0;
      for (int64_t j = 0; j < n; ++j) {
        double dot = 0;
        for (int64_t c = 0; c < d; ++c) dot += static_cast<double>(q[i * d + c]) * k[j * d + c];
        p[j] = dot;
        mx = std::max(mx, dot);
      }
      for (double& e : p) sum += (e = std::exp(e - mx));
      for (double& e : p) e = rnd(static_cast<float>(e / sum));
      for (int64_t c = 0; c < d; ++c) {
        double acc = 0;
        for (int64_t j = 0; j < n; ++j) acc += p[j] * v[j * d + c];
        out[i * dim + h * d + c] = static_cast<float>(acc);
      }
    }
  }
  return out;
}

struct LinearCase {
  int64_t rows, in, out;
  Epilogue::Kind kind;
};

class Bf16Linear : public ::testing::TestWithParam<LinearCase> {};

TEST_P(Bf16Linear, EveryPathMatchesReference) {
  const LinearCase c = GetParam();
  auto ref = get_backend(BackendKind::Ref);
  auto cpu = get_backend(BackendKind::Cpu);
  const uint64_t seed = static_cast<uint64_t>(c.rows * 131 + c.in * 7 + c.out);
  Tensor w = Tensor::from_f32({c.out, c.in}, normal_floats(static_cast<size_t>(c.out * c.in), seed, 0.1));
  Tensor b = Tensor::from_f32({c.out}, normal_floats(static_cast<size_t>(c.out), seed + 1));
  const auto x = normal_floats(static_cast<size_t>(c.rows * c.in), seed + 2);
  const auto gamma = normal_floats(static_cast<size_t>(c.out), seed + 3);
  const auto residual = normal_floats(static_cast<size_t>(c.rows * c.out), seed + 4);
  const Epilogue e{c.kind, c.kind == Epilogue::Kind::ScaledResidual ? gamma.data() : nullptr};
  auto rctx = ref->create_context();
  auto lr = ref->prepare_linear(w, b, Precision::FP32);
  std::vector<float> yr = residual;
  ref->linear(*rctx, *lr, x.data(), c.rows, yr.data(), e);
  for (const cpu::Bf16Path path : bf16_paths()) {
    ScopedBf16Path scoped(path);
    auto lc = cpu->prepare_linear(w, b, Precision::BF16);
    auto ctx = cpu->create_context();
    std::vector<float> yc = residual;
    cpu->linear(*ctx, *lc, x.data(), c.rows, yc.data(), e);
    expect_close(yc, yr, 2e-2, "linear");
    if (path == cpu::Bf16Path::Fp32Kernels) {
      // The same math as the reference on bf16-rounded weights and activations (bias, gamma, residual f32).
      auto lrr = ref->prepare_linear(Tensor::from_f32({c.out, c.in}, rounded_bf16(w.to_f32_vector())), b,
                                     Precision::FP32);
      const auto xr = rounded_bf16(x);
      std::vector<float> yrr = residual;
      ref->linear(*rctx, *lrr, xr.data(), c.rows, yrr.data(), e);
      expect_close(yc, yrr, 1e-5, "linear, reference on rounded operands");
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, Bf16Linear,
                         ::testing::Values(LinearCase{991, 384, 1152, Epilogue::Kind::None},
                                           LinearCase{64, 384, 384, Epilogue::Kind::ScaledResidual},
                                           LinearCase{13, 96, 40, Epilogue::Kind::Gelu}),
                         [](const auto& info) {
                           const LinearCase& c = info.param;
                           // fmt, not "m" + std::string&&: GCC 12's -Wrestrict false positive (PR 105329).
                           return fmt::format("m{}_k{}_n{}_e{}", c.rows, c.in, c.out, static_cast<int>(c.kind));
                         });

struct AttentionCase {
  int64_t tokens;
  int heads, head_dim;
  bool rope;
  int64_t prefix;
};

class Bf16Attention : public ::testing::TestWithParam<AttentionCase> {};

TEST_P(Bf16Attention, EveryPathMatchesReference) {
  const AttentionCase c = GetParam();
  auto ref = get_backend(BackendKind::Ref);
  auto cpu = get_backend(BackendKind::Cpu);
  const int64_t D = static_cast<int64_t>(c.heads) * c.head_dim;
  const auto qkv = normal_floats(static_cast<size_t>(c.tokens * 3 * D), static_cast<uint64_t>(c.tokens), 1.5);
  std::vector<float> cs, sn;
  AttentionShape s{c.tokens, c.heads, c.head_dim, nullptr, nullptr, c.prefix, Precision::FP32};
  if (c.rope) {
    Rng rng(99);
    for (int64_t i = 0; i < (c.tokens - c.prefix) * c.head_dim; ++i) {
      const double a = 6.283 * rng.uniform();
      cs.push_back(static_cast<float>(std::cos(a)));
      sn.push_back(static_cast<float>(std::sin(a)));
    }
    s.rope_cos = cs.data();
    s.rope_sin = sn.data();
  }
  std::vector<float> yr(static_cast<size_t>(c.tokens * D));
  auto rctx = ref->create_context();
  ref->attention(*rctx, qkv.data(), s, yr.data());
  AttentionShape sb = s;
  sb.precision = Precision::BF16;
  for (const cpu::Bf16Path path : bf16_paths()) {
    ScopedBf16Path scoped(path);
    auto ctx = cpu->create_context();
    std::vector<float> yc(yr.size());
    cpu->attention(*ctx, qkv.data(), sb, yc.data());
    // q, k, v and the probabilities rounded to bf16 (2^-9 relative each): 2e-2 of the largest output.
    expect_close(yc, yr, 2e-2, "attention");
    if (path == cpu::Bf16Path::Fp32Kernels) {
      // Against the same rounding in double. A probability whose f32 and double values fall on either side of a
      // bf16 rounding boundary moves its output by 2^-8·p·v, as large as the bf16 bound itself, but rarely: the
      // check is on the mean: ≤ 2e-6 of the largest output (measured 1e-8 to 7e-8; the unrounded fp32 kernel
      // is 3e-4 to 5e-4 away from this reference).
      const auto yb = attention_on_rounded(qkv, s);
      double sum = 0, ref_max = 0;
      for (size_t i = 0; i < yc.size(); ++i) {
        sum += std::abs(static_cast<double>(yc[i]) - yb[i]);
        ref_max = std::max(ref_max, std::abs(static_cast<double>(yb[i])));
      }
      EXPECT_LE(sum / static_cast<double>(yc.size()), 2e-6 * ref_max) << "attention, reference on rounded operands";
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, Bf16Attention,
                         ::testing::Values(AttentionCase{130, 2, 64, true, 5}, AttentionCase{991, 6, 64, false, 1},
                                           AttentionCase{64, 1, 32, false, 0}),
                         [](const auto& info) {
                           const AttentionCase& c = info.param;
                           return fmt::format("n{}_h{}_d{}{}", c.tokens, c.heads, c.head_dim, c.rope ? "_rope" : "");
                         });

// bf16 prototype distances on every path within the rounding bound (kernels_test.cpp: 2^-8 (‖e‖ + ‖μ‖) on d); the
// rounded-operand path also within the fp32 kernel's bound of the reference on the rounded vectors.
TEST(Bf16Prototypes, EveryPathWithinRoundingBound) {
  auto ref = get_backend(BackendKind::Ref);
  auto cpu = get_backend(BackendKind::Cpu);
  const int64_t dim = 64, rows = 300;
  std::vector<Tensor> classes;
  for (int64_t k : {1, 50, 1000}) {
    classes.push_back(Tensor::from_f32({k, dim}, normal_floats(static_cast<size_t>(k * dim), static_cast<uint64_t>(k))));
  }
  const auto e = normal_floats(static_cast<size_t>(rows * dim), 78);
  auto rctx = ref->create_context();
  auto pr = ref->prepare_prototypes(classes, Precision::FP32);
  std::vector<float> dr(static_cast<size_t>(rows * 3));
  ref->min_sq_distance(*rctx, *pr, {.e = e.data(), .rows = rows, .e_stride = dim, .out = dr.data()});
  const double norm = 2.0 * std::sqrt(static_cast<double>(dim)) * 1.5;  // ‖e‖ + ‖μ‖ for unit normals, with margin
  for (const cpu::Bf16Path path : bf16_paths()) {
    ScopedBf16Path scoped(path);
    auto pc = cpu->prepare_prototypes(classes, Precision::BF16);
    EXPECT_EQ(pc->precision, Precision::BF16);
    auto ctx = cpu->create_context();
    std::vector<float> dc(dr.size());
    cpu->min_sq_distance(*ctx, *pc, {.e = e.data(), .rows = rows, .e_stride = dim, .out = dc.data()});
    for (size_t i = 0; i < dr.size(); ++i) ASSERT_NEAR(std::sqrt(dc[i]), std::sqrt(dr[i]), norm / 256.0) << i;
    if (path == cpu::Bf16Path::Fp32Kernels) {
      std::vector<Tensor> rounded;
      for (const Tensor& t : classes) rounded.push_back(Tensor::from_f32(t.shape(), rounded_bf16(t.to_f32_vector())));
      auto prr = ref->prepare_prototypes(rounded, Precision::FP32);
      const auto er = rounded_bf16(e);
      std::vector<float> drr(dr.size());
      ref->min_sq_distance(*rctx, *prr, {.e = er.data(), .rows = rows, .e_stride = dim, .out = drr.data()});
      for (size_t i = 0; i < drr.size(); ++i) ASSERT_NEAR(dc[i], drr[i], 1e-5 * 4 * dim) << i;
    }
  }
}

// The softmax's fast exp (fast_exp-inl.h) against double std::exp: relative error ≤ 2e-7 on [−87, 0] (a dense
// sweep of 2·10⁶ points plus the range ends and short remainder lengths; measured 8.3e-8), exactly 0 below −87.
TEST(ExpKernel, FastExpWithinStatedBound) {
  std::vector<float> x;
  for (int i = 0; i <= 2'000'000; ++i) x.push_back(-87.0f * static_cast<float>(i) / 2'000'000.0f);
  for (float v : {0.0f, -0.0f, -1e-30f, -1e-7f, -0.3465736f, -0.6931472f, -86.99999f}) x.push_back(v);
  std::vector<float> out(x.size());
  for (const size_t n : {x.size(), size_t{1}, size_t{7}, size_t{13}}) {  // masked tails of every length
    std::fill(out.begin(), out.end(), -1.0f);
    cpu::exp_nonpositive(x.data(), out.data(), static_cast<int64_t>(n));
    double worst = 0;
    for (size_t i = 0; i < n; ++i) {
      const double ref = std::exp(static_cast<double>(x[i]));
      worst = std::max(worst, std::abs(out[i] - ref) / ref);
    }
    EXPECT_LE(worst, 2e-7) << n;
    if (n < x.size()) {
      EXPECT_EQ(out[n], -1.0f) << "wrote past n = " << n;
    }
  }
  const std::vector<float> low = {-87.01f, -100.0f, -1e30f, -INFINITY};
  std::vector<float> lo(low.size(), -1.0f);
  cpu::exp_nonpositive(low.data(), lo.data(), static_cast<int64_t>(low.size()));
  for (float v : lo) EXPECT_EQ(v, 0.0f);
}

// The attention kernel on every Highway target compiled in that this CPU runs (SSE4, SSSE3 and scalar as well as
// the best one): their register blocking differs. Targets this CPU lacks (AVX-512 on an AVX2
// machine) are named in the output as not run.
TEST(AttentionKernel, EveryRunnableTargetMatchesReference) {
  auto ref = get_backend(BackendKind::Ref);
  auto cpu = get_backend(BackendKind::Cpu);
  auto rctx = ref->create_context();
  auto ctx = cpu->create_context();
  const int64_t n = 130, heads = 2, d = 64;
  const auto qkv = normal_floats(static_cast<size_t>(n * 3 * heads * d), 17, 1.5);
  const AttentionShape s{n, heads, static_cast<int>(d), nullptr, nullptr, 0};
  std::vector<float> yr(static_cast<size_t>(n * heads * d));
  ref->attention(*rctx, qkv.data(), s, yr.data());
  const int64_t supported = hwy::SupportedTargets();  // before the mock below narrows it
  for (int64_t bits = HWY_TARGETS; bits != 0; bits &= bits - 1) {
    const int64_t target = bits & -bits;
    if ((supported & target) == 0) {
      std::printf("[ target   ] %s: not run (this CPU lacks it)\n", hwy::TargetName(target));
      continue;
    }
    hwy::SetSupportedTargetsForTest(target);
    std::printf("[ target   ] %s\n", hwy::TargetName(target));
    std::vector<float> yc(yr.size());
    cpu->attention(*ctx, qkv.data(), s, yc.data());
    expect_close(yc, yr, 1e-5, hwy::TargetName(target));
  }
  hwy::SetSupportedTargetsForTest(0);
}

}  // namespace
}  // namespace pixood
