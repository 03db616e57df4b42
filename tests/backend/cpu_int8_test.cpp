// The CPU backend's int8 linear layers (backend/int8.h, backend/cpu/linear_int8.cpp) against the reference's int8
// arithmetic in plain loops (ref::linear_int8): the quantized tokens bit for bit on every Highway target this CPU
// runs, the int32 products exactly on every int8 path this CPU runs (backend/cpu/int8_path.h; the paths of other
// ISAs by ONEDNN_MAX_CPU_ISA in CTest's backend.int8_isa_* entries), and the outputs after dequantization within
// 1e-5 of the largest (float against double rounding of the scales, the bias and the epilogue). Also the weight
// quantization's round trip.
#include <gtest/gtest.h>
#include <hwy/targets.h>

#include <dnnl.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <vector>

#include "backend/backend.h"
#include "backend/cpu/cpu_context.h"
#include "backend/cpu/cpu_kernels.h"
#include "backend/cpu/int8_path.h"
#include "backend/int8.h"
#include "backend/ref/ref_kernels.h"
#include "model/random_weights.h"
#include "support/test_support.h"

namespace pixood {
namespace {

// The int8 paths this CPU runs: Pairs16 (7-bit weights) runs wherever int8 does, Exact8 where probed.
std::vector<cpu::Int8Path> int8_paths() {
  std::vector<cpu::Int8Path> paths;
  if (cpu::probed_int8_path() == cpu::Int8Path::Exact8) paths.push_back(cpu::Int8Path::Exact8);
  if (cpu::probed_int8_path() != cpu::Int8Path::None) paths.push_back(cpu::Int8Path::Pairs16);
  return paths;
}

class ScopedInt8Path {
 public:
  explicit ScopedInt8Path(cpu::Int8Path path) {
    cpu::set_int8_path_for_testing(path);
    std::printf("[ int8     ] path: %s\n", std::string(cpu::int8_path_name(path)).c_str());
  }
  ~ScopedInt8Path() { cpu::set_int8_path_for_testing(std::nullopt); }
  ScopedInt8Path(const ScopedInt8Path&) = delete;
  ScopedInt8Path& operator=(const ScopedInt8Path&) = delete;
};

// Activations that hit the quantization's corners: a few entries at ±max per row (q = ±127), exact ties of
// x · 127 / max (rows whose max is 127, so the factor is 1), zeros, and normal values between.
std::vector<float> corner_rows(int64_t rows, int64_t k, uint64_t seed) {
  std::vector<float> x = normal_floats(static_cast<size_t>(rows * k), seed, 1.0);
  Rng rng(seed + 7);
  for (int64_t m = 0; m < rows; ++m) {
    float* r = x.data() + m * k;
    if (m % 3 == 0) {
      for (int64_t i = 0; i < k; ++i) r[i] = std::round(r[i] * 20.0f) + (i % 2 ? 0.5f : -0.5f);
      r[rng.uniform() < 0.5 ? 0 : k - 1] = 127.0f;
    }
    for (int64_t i = 0; i < k; i += 5) r[i] = (rng.uniform() < 0.5 ? -1.0f : 1.0f) * 4.0f * (m % 3 == 0 ? 31.75f : 1.0f);
  }
  return x;
}

// Weights with ±max in every channel (q = ±Q_w) and random signs elsewhere.
Tensor corner_weights(int64_t n, int64_t k, uint64_t seed) {
  std::vector<float> w = normal_floats(static_cast<size_t>(n * k), seed, 0.1);
  for (int64_t j = 0; j < n; ++j)
    for (int64_t i = j % 3; i < k; i += 3) w[static_cast<size_t>(j * k + i)] = (i + j) % 2 ? 0.35f : -0.35f;
  return Tensor::from_f32({n, k}, w);
}

TEST(Int8Quantization, WeightsRoundTripWithinHalfAStep) {
  const int64_t n = 40, k = 97;
  std::vector<float> w = normal_floats(static_cast<size_t>(n * k), 3, 0.2);
  std::fill(w.begin() + 5 * k, w.begin() + 6 * k, 0.0f);  // an all-zero channel
  for (int64_t i = 0; i < k; ++i) w[static_cast<size_t>(7 * k + i)] = 0.01f * static_cast<float>(i % 11 - 5);
  for (const int max_q : {127, 64}) {
    const Int8Weights q = quantize_weights(w.data(), n, k, max_q);
    ASSERT_EQ(q.scale.size(), static_cast<size_t>(n));
    for (int64_t j = 0; j < n; ++j) {
      const float s = q.scale[static_cast<size_t>(j)];
      const float* row = w.data() + j * k;
      float amax = 0;
      int qmax = 0;
      for (int64_t i = 0; i < k; ++i) amax = std::max(amax, std::abs(row[i]));
      EXPECT_EQ(s, amax / static_cast<float>(max_q)) << "channel " << j;
      for (int64_t i = 0; i < k; ++i) {
        const int v = q.q[static_cast<size_t>(j * k + i)];
        qmax = std::max(qmax, std::abs(v));
        EXPECT_LE(std::abs(static_cast<double>(v) * s - row[i]), 0.5 * s * (1 + 1e-6)) << j << "," << i;
      }
      EXPECT_EQ(qmax, j == 5 ? 0 : max_q) << "channel " << j;
    }
    // Channel 7 holds multiples of 0.01 with max 0.05: the values on the grid of its scale come back exactly.
    const float s7 = q.scale[7];
    for (int64_t i = 0; i < k; ++i) {
      const int v = q.q[static_cast<size_t>(7 * k + i)];
      if (max_q == 127 && (i % 11 == 0 || i % 11 == 10)) {
        EXPECT_EQ(std::abs(v), 127);
      }
      EXPECT_NEAR(v * s7, w[static_cast<size_t>(7 * k + i)], 0.5 * s7 * (1 + 1e-6));
    }
  }
  w[static_cast<size_t>(9 * k + 4)] = std::numeric_limits<float>::quiet_NaN();
  test::expect_error([&] { quantize_weights(w.data(), n, k, 127); }, "output channel 9");
}

// cpu::quantize_rows on every Highway target this CPU runs, against quantize_row_reference: the same int8 values
// and the same scales, bit for bit, on rows of every length (vector tails), with ties, zeros, a tiny row and
// non-finite rows.
TEST(Int8Quantization, RowsBitExactOnEveryTarget) {
  std::vector<std::vector<float>> rows;
  for (const int64_t k : {1, 7, 13, 64, 97, 384, 588}) {
    const auto x = corner_rows(4, k, static_cast<uint64_t>(k));
    for (int64_t m = 0; m < 4; ++m) rows.emplace_back(x.begin() + m * k, x.begin() + (m + 1) * k);
    rows.push_back(std::vector<float>(static_cast<size_t>(k), 0.0f));
    rows.push_back(std::vector<float>(static_cast<size_t>(k), 1e-35f));
    std::vector<float> nan_row = x;
    nan_row.resize(static_cast<size_t>(k));
    nan_row[static_cast<size_t>(k / 2)] = std::numeric_limits<float>::quiet_NaN();
    rows.push_back(nan_row);
    nan_row[static_cast<size_t>(k / 2)] = -std::numeric_limits<float>::infinity();
    rows.push_back(nan_row);
  }
  const int64_t supported = hwy::SupportedTargets();
  int ties = 0;
  for (int64_t bits = HWY_TARGETS; bits != 0; bits &= bits - 1) {
    const int64_t target = bits & -bits;
    if ((supported & target) == 0) {
      std::printf("[ target   ] %s: not run (this CPU lacks it)\n", hwy::TargetName(target));
      continue;
    }
    hwy::SetSupportedTargetsForTest(target);
    std::printf("[ target   ] %s\n", hwy::TargetName(target));
    for (size_t r = 0; r < rows.size(); ++r) {
      const auto& x = rows[r];
      const auto k = static_cast<int64_t>(x.size());
      std::vector<int8_t> qr(x.size()), qc(x.size(), 99);
      const float sr = quantize_row_reference(x.data(), k, qr.data());
      float sc = -1;
      cpu::quantize_rows(x.data(), 1, k, qc.data(), &sc);
      ASSERT_EQ(qc, qr) << hwy::TargetName(target) << " row " << r << " k " << k;
      if (std::isnan(sr)) {
        EXPECT_TRUE(std::isnan(sc)) << r;
      } else {
        EXPECT_EQ(sc, sr) << r;
      }
      for (size_t i = 0; i < x.size(); ++i) ties += sr == 1.0f && x[i] - std::floor(x[i]) == 0.5f;
    }
  }
  hwy::SetSupportedTargetsForTest(0);
  EXPECT_GT(ties, 100) << "the rows must hold exact ties";
  // Two rows at once: the second's scale and values land in their own slots.
  const auto two = corner_rows(2, 33, 5);
  std::vector<int8_t> q(66), q1(33);
  float s[2];
  cpu::quantize_rows(two.data(), 2, 33, q.data(), s);
  EXPECT_EQ(s[1], quantize_row_reference(two.data() + 33, 33, q1.data()));
  EXPECT_TRUE(std::equal(q1.begin(), q1.end(), q.begin() + 33));
}

// How many of the pair sums (q_x[2i] + 128)·q_w[2i] + (q_x[2i+1] + 128)·q_w[2i+1] (vpmaddubsw's, on oneDNN's
// offset activations) leave int16.
int64_t saturating_pairs(const Int8Weights& w, const std::vector<float>& x, int64_t rows) {
  const int64_t k = w.in_features;
  std::vector<int8_t> q(static_cast<size_t>(k));
  int64_t count = 0;
  for (int64_t m = 0; m < rows; ++m) {
    quantize_row_reference(x.data() + m * k, k, q.data());
    for (int64_t n = 0; n < w.out_features; ++n)
      for (int64_t i = 0; i + 1 < k; i += 2) {
        const int8_t* qw = w.q.data() + n * k;
        const int s = (q[static_cast<size_t>(i)] + 128) * qw[i] + (q[static_cast<size_t>(i + 1)] + 128) * qw[i + 1];
        count += s > 32767 || s < -32768;
      }
  }
  return count;
}

struct Int8Case {
  int64_t rows, in, out;
  Epilogue::Kind kind;
};

class Int8Linear : public ::testing::TestWithParam<Int8Case> {};

// The integer products exactly, then the dequantized outputs, on every int8 path this CPU runs.
TEST_P(Int8Linear, ProductsExactOutputsWithinRounding) {
  const Int8Case c = GetParam();
  auto cpu = get_backend(BackendKind::Cpu);
  const uint64_t seed = static_cast<uint64_t>(c.rows * 131 + c.in * 7 + c.out);
  const Tensor w = corner_weights(c.out, c.in, seed);
  const std::vector<float> b = normal_floats(static_cast<size_t>(c.out), seed + 1);
  const Tensor bias = Tensor::from_f32({c.out}, b);
  const auto x = corner_rows(c.rows, c.in, seed + 2);
  const auto gamma = normal_floats(static_cast<size_t>(c.out), seed + 3);
  const auto residual = normal_floats(static_cast<size_t>(c.rows * c.out), seed + 4);
  const Epilogue e{c.kind, c.kind == Epilogue::Kind::ScaledResidual ? gamma.data() : nullptr};
  const auto size = static_cast<size_t>(c.rows * c.out);
  for (const cpu::Int8Path path : int8_paths()) {
    ScopedInt8Path scoped(path);
    auto layer = cpu->prepare_linear(w, bias, Precision::INT8);
    ASSERT_EQ(cpu::int8_weight_max_of(*layer), cpu::int8_weight_max(path));
    const Int8Weights qw = quantize_weights(w.data_as<float>(), c.out, c.in, cpu::int8_weight_max(path));
    std::vector<float> yr = residual;
    std::vector<int32_t> acc_ref(size), acc(size, -1);
    ref::linear_int8(qw, b.data(), x.data(), c.rows, yr.data(), e, acc_ref.data());
    auto ctx = cpu->create_context();
    auto& cctx = static_cast<cpu::CpuContext&>(*ctx);
    cpu::int8_products(cctx, *layer, x.data(), c.rows, acc.data());
    ASSERT_EQ(acc, acc_ref) << "int32 products";
    if (path == cpu::Int8Path::Exact8) {
      // The inputs must reach what Pairs16 exists for: pair sums (q_x + 128)·q_w + … beyond int16.
      EXPECT_GT(saturating_pairs(qw, x, c.rows), 0);
    }
    std::vector<float> y = residual;
    cpu->linear(*ctx, *layer, x.data(), c.rows, y.data(), e);
    const test::Diff d = test::compare(y, yr);
    EXPECT_LE(d.max_abs, 1e-5 * d.ref_max_abs) << "after dequantization: max abs err " << d.max_abs;
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, Int8Linear,
                         ::testing::Values(Int8Case{1, 64, 32, Epilogue::Kind::None},
                                           Int8Case{130, 384, 1152, Epilogue::Kind::None},
                                           Int8Case{200, 1536, 384, Epilogue::Kind::ScaledResidual},
                                           Int8Case{64, 588, 384, Epilogue::Kind::None},
                                           Int8Case{97, 384, 1536, Epilogue::Kind::Gelu},
                                           Int8Case{13, 100, 19, Epilogue::Kind::Gelu}),
                         [](const auto& info) {
                           const Int8Case& c = info.param;
                           return "m" + std::to_string(c.rows) + "_k" + std::to_string(c.in) + "_n" +
                                  std::to_string(c.out) + "_e" + std::to_string(static_cast<int>(c.kind));
                         });

// The dequantizing epilogue on every Highway target against double arithmetic (GELU: exact erf).
TEST(Int8Dequantize, EveryTargetWithinRounding) {
  const int64_t rows = 5, n = 37;
  std::vector<int32_t> acc(static_cast<size_t>(rows * n));
  Rng rng(11);
  for (int32_t& a : acc) a = static_cast<int32_t>((rng.uniform() - 0.5) * 4e5);
  const auto rs = normal_floats(static_cast<size_t>(rows), 12, 1e-4);
  const auto cs = normal_floats(static_cast<size_t>(n), 13, 1e-4);
  const auto bias = normal_floats(static_cast<size_t>(n), 14);
  const auto gamma = normal_floats(static_cast<size_t>(n), 15);
  const auto residual = normal_floats(static_cast<size_t>(rows * n), 16);
  const int64_t supported = hwy::SupportedTargets();
  for (const auto kind : {Epilogue::Kind::None, Epilogue::Kind::Gelu, Epilogue::Kind::ScaledResidual}) {
    std::vector<double> want(acc.size());
    for (int64_t m = 0; m < rows; ++m)
      for (int64_t j = 0; j < n; ++j) {
        const size_t i = static_cast<size_t>(m * n + j);
        const double v = acc[i] * static_cast<double>(rs[static_cast<size_t>(m)]) * cs[static_cast<size_t>(j)] +
                         bias[static_cast<size_t>(j)];
        want[i] = kind == Epilogue::Kind::Gelu             ? ref::gelu_erf(v)
                  : kind == Epilogue::Kind::ScaledResidual ? residual[i] + gamma[static_cast<size_t>(j)] * v
                                                           : v;
      }
    for (int64_t bits = HWY_TARGETS; bits != 0; bits &= bits - 1) {
      const int64_t target = bits & -bits;
      if ((supported & target) == 0) continue;
      hwy::SetSupportedTargetsForTest(target);
      std::vector<float> y = residual;
      cpu::dequantize_rows(acc.data(), rows, n, rs.data(), cs.data(), bias.data(), Epilogue{kind, gamma.data()},
                           y.data());
      double worst = 0, scale = 0;
      for (size_t i = 0; i < y.size(); ++i) {
        worst = std::max(worst, std::abs(y[i] - want[i]));
        scale = std::max(scale, std::abs(want[i]));
      }
      EXPECT_LE(worst, 2e-6 * scale) << hwy::TargetName(target) << " epilogue " << static_cast<int>(kind);
    }
    hwy::SetSupportedTargetsForTest(0);
  }
}

// The probe agrees with oneDNN's ISA: VNNI (AVX2 VNNI, AVX-512 VNNI and above, AMX) → 8-bit weights, else 7-bit.
// CTest runs this under ONEDNN_MAX_CPU_ISA = AVX2, AVX2_VNNI, AVX512_CORE and AVX512_CORE_VNNI as well
// (backend.int8_isa_*), so each path a CPU can run is chosen at run time and tested here.
TEST(Int8Path, ProbeMatchesTheIsa) {
  const auto isa = dnnl::get_effective_cpu_isa();
  const bool vnni = isa == dnnl::cpu_isa::avx2_vnni || isa == dnnl::cpu_isa::avx512_core_vnni ||
                    isa == dnnl::cpu_isa::avx512_core_bf16 || isa == dnnl::cpu_isa::avx512_core_amx;
  const char* max_isa = std::getenv("ONEDNN_MAX_CPU_ISA");
  std::printf("[ int8     ] ONEDNN_MAX_CPU_ISA=%s, oneDNN ISA %d: %s\n", max_isa ? max_isa : "(unset)",
              static_cast<int>(isa), std::string(cpu::int8_path_name(cpu::probed_int8_path())).c_str());
  if (isa == dnnl::cpu_isa::avx || isa == dnnl::cpu_isa::sse41) {
    EXPECT_EQ(cpu::probed_int8_path(), cpu::Int8Path::None);
    return;
  }
  EXPECT_EQ(cpu::probed_int8_path(), vnni ? cpu::Int8Path::Exact8 : cpu::Int8Path::Pairs16);
  EXPECT_TRUE(get_backend(BackendKind::Cpu)->supports(Precision::INT8));
}

}  // namespace
}  // namespace pixood
