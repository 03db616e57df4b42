// Every kernel of every registered backend against the reference backend on fresh random inputs (reference: the ref
// backend, plain loops with double accumulation). Tolerances relative to the reference's largest magnitude, by
// precision (support/backends.h): fp32 1e-5, bf16 2e-2, fp16 1e-2, int8 4e-2; exceptions are stated at the test.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "backend/backend.h"
#include "model/random_weights.h"
#include "pixood/error.h"
#include "pixood/runtime.h"
#include "support/backends.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using test::BackendCase;
using test::DeviceArray;

void expect_close(const std::vector<float>& actual, const std::vector<float>& ref, double rel, const std::string& what) {
  const test::Diff d = test::compare(actual, ref);
  EXPECT_LE(d.max_abs, rel * d.ref_max_abs) << what << ": max abs err " << d.max_abs << " vs ref max " << d.ref_max_abs;
}

std::shared_ptr<Backend> ref_backend() { return get_backend(BackendKind::Ref); }

struct LinearShape {
  int64_t rows, in, out;
  Epilogue::Kind kind;
};

class LinearKernel : public test::OnBackend<std::tuple<LinearShape, BackendCase>> {};

TEST_P(LinearKernel, MatchesReference) {
  const auto [c, bc] = GetParam();
  auto ref = ref_backend();
  auto be = get_backend(bc.kind);
  const uint64_t seed = static_cast<uint64_t>(c.rows * 131 + c.in * 7 + c.out);
  Tensor w = Tensor::from_f32({c.out, c.in}, normal_floats(static_cast<size_t>(c.out * c.in), seed, 0.1));
  Tensor b = Tensor::from_f32({c.out}, normal_floats(static_cast<size_t>(c.out), seed + 1));
  const auto x = normal_floats(static_cast<size_t>(c.rows * c.in), seed + 2);
  const auto gamma = normal_floats(static_cast<size_t>(c.out), seed + 3);
  const auto residual = normal_floats(static_cast<size_t>(c.rows * c.out), seed + 4);
  const bool scaled = c.kind == Epilogue::Kind::ScaledResidual;
  // Low precisions' reference is the fp32 reference on the same (unrounded) inputs: the bound covers the rounding.
  auto lr = ref->prepare_linear(w, b, Precision::FP32);
  auto lc = be->prepare_linear(w, b, bc.precision);
  EXPECT_EQ(lc->precision, bc.precision);
  auto rctx = ref->create_context();
  auto ctx = be->create_context();
  std::vector<float> yr = residual;
  ref->linear(*rctx, *lr, x.data(), c.rows, yr.data(), Epilogue{c.kind, scaled ? gamma.data() : nullptr});
  DeviceArray dx(*be, x), dg(*be, gamma), dy(*be, residual), dy2(*be, residual);
  const Epilogue e{c.kind, scaled ? dg.get() : nullptr};
  be->linear(*ctx, *lc, dx.get(), c.rows, dy.get(), e);
  // Running a second time reuses the context's cached primitive: same answer.
  be->linear(*ctx, *lc, dx.get(), c.rows, dy2.get(), e);
  expect_close(dy.host(), yr, test::kernel_tolerance(bc.precision), "linear");
  EXPECT_EQ(dy.host(), dy2.host());
}

INSTANTIATE_TEST_SUITE_P(
    Shapes, LinearKernel,
    ::testing::Combine(::testing::Values(LinearShape{1, 64, 32, Epilogue::Kind::None},
                                         LinearShape{7, 384, 1152, Epilogue::Kind::None},
                                         LinearShape{991, 384, 1536, Epilogue::Kind::Gelu},
                                         LinearShape{991, 1536, 384, Epilogue::Kind::ScaledResidual},
                                         LinearShape{805, 588, 384, Epilogue::Kind::None},
                                         LinearShape{33, 100, 19, Epilogue::Kind::Gelu},
                                         LinearShape{64, 384, 384, Epilogue::Kind::ScaledResidual},
                                         LinearShape{13, 96, 40, Epilogue::Kind::Gelu}),
                       ::testing::ValuesIn(test::backend_params(false))),
    [](const auto& info) {
      const LinearShape& c = std::get<0>(info.param);
      return "m" + std::to_string(c.rows) + "_k" + std::to_string(c.in) + "_n" + std::to_string(c.out) + "_e" +
             std::to_string(static_cast<int>(c.kind)) + "_" + test::backend_case_name(std::get<1>(info.param));
    });

// Precision-independent kernels run once per backend (its fp32 case).
class HostKernels : public test::OnBackend<BackendCase> {};

TEST_P(HostKernels, LayerNormMatchesReference) {
  auto ref = ref_backend();
  auto be = get_backend(GetParam().kind);
  auto rctx = ref->create_context();
  auto ctx = be->create_context();
  for (int64_t dim : {384, 64, 100, 7}) {
    const int64_t rows = 37;
    auto x = normal_floats(static_cast<size_t>(rows * dim), static_cast<uint64_t>(dim), 3.0);
    for (float& v : x) v += 5.0f;  // an offset the variance must survive
    const auto w = normal_floats(static_cast<size_t>(dim), 11), b = normal_floats(static_cast<size_t>(dim), 12);
    std::vector<float> yr(x.size());
    ref->layer_norm(*rctx, {.x = x.data(), .rows = rows, .dim = dim, .weight = w.data(), .bias = b.data(),
                            .eps = 1e-6f, .y = yr.data(), .y_stride = dim});
    DeviceArray dx(*be, x), dw(*be, w), db(*be, b), dy(*be, x.size()), dp(*be, x.size());
    LayerNormArgs a{.x = dx.get(), .rows = rows, .dim = dim, .weight = dw.get(), .bias = db.get(), .eps = 1e-6f,
                    .y = dy.get(), .y_stride = dim};
    be->layer_norm(*ctx, a);
    expect_close(dy.host(), yr, 1e-5, "layer_norm");
    // y_stride 0: packed rows, the same.
    a.y = dp.get();
    a.y_stride = 0;
    be->layer_norm(*ctx, a);
    EXPECT_EQ(dp.host(), dy.host());
    // In place.
    a.y = dx.get();
    a.y_stride = dim;
    be->layer_norm(*ctx, a);
    EXPECT_EQ(dx.host(), dy.host());
    // A row stride: rows written into every other D-wide slot.
    DeviceArray ds(*be, x.size() * 2);
    a.x = dy.get();
    a.y = ds.get();
    a.y_stride = 2 * dim;
    be->layer_norm(*ctx, a);
    const std::vector<float> strided = ds.host();
    std::vector<float> again(static_cast<size_t>(rows * dim));
    ref->layer_norm(*rctx, {.x = yr.data(), .rows = rows, .dim = dim, .weight = w.data(), .bias = b.data(),
                            .eps = 1e-6f, .y = again.data(), .y_stride = dim});
    for (int64_t r = 0; r < rows; ++r)
      for (int64_t i = 0; i < dim; ++i)
        ASSERT_NEAR(strided[static_cast<size_t>(r * 2 * dim + i)], again[static_cast<size_t>(r * dim + i)], 1e-4);
  }
}

TEST_P(HostKernels, SwigluMatchesReference) {
  auto ref = ref_backend();
  auto be = get_backend(GetParam().kind);
  auto rctx = ref->create_context();
  auto ctx = be->create_context();
  const int64_t rows = 9, hidden = 37;
  const auto x = normal_floats(static_cast<size_t>(rows * 2 * hidden), 5, 2.0);
  std::vector<float> yr(static_cast<size_t>(rows * hidden));
  ref->swiglu(*rctx, x.data(), rows, hidden, yr.data());
  DeviceArray dx(*be, x), dy(*be, yr.size());
  be->swiglu(*ctx, dx.get(), rows, hidden, dy.get());
  expect_close(dy.host(), yr, 1e-5, "swiglu");
}

TEST_P(HostKernels, PrototypesMatchReference) {
  // The CPU kernel expands ‖e‖² + ‖μ‖² − 2e·μ (as torch.cdist's matmul path), the reference sums (e − μ)² in
  // double; the bound is fp32 cancellation: 1e-5 × (‖e‖² + ‖μ‖²) ≈ 1e-5 × 4·dim.
  auto ref = ref_backend();
  auto be = get_backend(GetParam().kind);
  auto rctx = ref->create_context();
  auto ctx = be->create_context();
  // dim 96: one dimension slice; 300: two full 128-slices and a short one (partial sums across slices).
  for (const int64_t dim : {96, 300}) {
    SCOPED_TRACE(dim);
    const int64_t rows = 37;
    std::vector<Tensor> classes;
    std::vector<std::vector<float>> raw;
    for (int64_t k : {1, 31, 32, 33, 300}) {
      raw.push_back(normal_floats(static_cast<size_t>(k * dim), static_cast<uint64_t>(k)));
      classes.push_back(Tensor::from_f32({k, dim}, raw.back()));
    }
    auto e = normal_floats(static_cast<size_t>(rows * dim), 77);
    // Row 0 sits exactly on a prototype: distance 0 after the clamp.
    std::copy_n(raw[4].begin() + 5 * dim, dim, e.begin());
    auto pr = ref->prepare_prototypes(classes, Precision::FP32);
    auto pc = be->prepare_prototypes(classes, Precision::FP32);
    const size_t C = classes.size();
    std::vector<float> dr(static_cast<size_t>(rows) * C);
    ref->min_sq_distance(*rctx, *pr, {.e = e.data(), .rows = rows, .e_stride = dim, .out = dr.data()});
    DeviceArray de(*be, e), dd(*be, dr.size());
    be->min_sq_distance(*ctx, *pc, {.e = de.get(), .rows = rows, .e_stride = dim, .out = dd.get()});
    const std::vector<float> dc = dd.host();
    for (size_t i = 0; i < dr.size(); ++i) {
      EXPECT_NEAR(dc[i], dr[i], 1e-5 * 4 * dim) << i;
      EXPECT_GE(dc[i], 0.0f);
    }
    EXPECT_EQ(dr[4], 0.0f);
    EXPECT_LE(dc[4], 1e-5 * 4 * dim);
    // One row: with two or more threads, a thread has no rows and must leave the output alone.
    DeviceArray one(*be, std::vector<float>(C, -1.0f));
    be->min_sq_distance(*ctx, *pc, {.e = de.get() + dim, .rows = 1, .e_stride = dim, .out = one.get()});
    const std::vector<float> o = one.host();
    for (size_t c = 0; c < C; ++c) EXPECT_NEAR(o[c], dr[C + c], 1e-5 * 4 * dim) << c;
    // e_stride 0: packed rows of the prototypes' dimension, the same.
    DeviceArray packed(*be, dr.size());
    be->min_sq_distance(*ctx, *pc, {.e = de.get(), .rows = rows, .out = packed.get()});
    EXPECT_EQ(packed.host(), dc);
  }
}

INSTANTIATE_TEST_SUITE_P(Backends, HostKernels, ::testing::ValuesIn(test::backend_params(false, true)),
                         test::backend_param_name);

struct AttentionShapeCase {
  int64_t tokens;
  int heads, head_dim;
  bool rope;
  int64_t prefix;
};

class AttentionKernel : public test::OnBackend<std::tuple<AttentionShapeCase, BackendCase>> {};

TEST_P(AttentionKernel, MatchesReference) {
  const auto [c, bc] = GetParam();
  auto ref = ref_backend();
  auto be = get_backend(bc.kind);
  const int64_t D = static_cast<int64_t>(c.heads) * c.head_dim;
  // Scale 1.5 gives peaked (non-uniform) attention rows.
  const auto qkv = normal_floats(static_cast<size_t>(c.tokens * 3 * D), static_cast<uint64_t>(c.tokens), 1.5);
  std::vector<float> cs, sn;
  if (c.rope) {
    const int64_t P = c.tokens - c.prefix;
    Rng rng(99);
    for (int64_t i = 0; i < P * c.head_dim; ++i) {
      const double a = 6.283 * rng.uniform();
      cs.push_back(static_cast<float>(std::cos(a)));
      sn.push_back(static_cast<float>(std::sin(a)));
    }
  }
  AttentionShape s{c.tokens, c.heads, c.head_dim, c.rope ? cs.data() : nullptr, c.rope ? sn.data() : nullptr, c.prefix,
                   Precision::FP32};
  std::vector<float> yr(static_cast<size_t>(c.tokens * D));
  auto rctx = ref->create_context();
  ref->attention(*rctx, qkv.data(), s, yr.data());
  DeviceArray dq(*be, qkv), dcos(*be, cs), dsin(*be, sn), dy(*be, yr.size());
  AttentionShape sd = s;
  sd.precision = bc.precision;
  if (c.rope) {
    sd.rope_cos = dcos.get();
    sd.rope_sin = dsin.get();
  }
  auto ctx = be->create_context();
  be->attention(*ctx, dq.get(), sd, dy.get());
  // Low precisions: q, k, v and the probabilities rounded (2^-9 relative each in bf16).
  expect_close(dy.host(), yr, test::kernel_tolerance(bc.precision), "attention");
}

INSTANTIATE_TEST_SUITE_P(
    Shapes, AttentionKernel,
    ::testing::Combine(::testing::Values(AttentionShapeCase{1, 1, 64, false, 0}, AttentionShapeCase{17, 2, 32, false, 0},
                                         AttentionShapeCase{100, 2, 64, true, 5}, AttentionShapeCase{201, 3, 64, false, 1},
                                         AttentionShapeCase{50, 2, 24, false, 0}, AttentionShapeCase{65, 1, 128, true, 1},
                                         AttentionShapeCase{995, 2, 64, false, 5}, AttentionShapeCase{130, 2, 64, true, 5},
                                         AttentionShapeCase{991, 6, 64, false, 1}),
                       ::testing::ValuesIn(test::backend_params(false))),
    [](const auto& info) {
      const AttentionShapeCase& c = std::get<0>(info.param);
      return "n" + std::to_string(c.tokens) + "_h" + std::to_string(c.heads) + "_d" + std::to_string(c.head_dim) +
             (c.rope ? "_rope" : "") + "_" + test::backend_case_name(std::get<1>(info.param));
    });

// Low-precision prototype distances: with ê, μ̂ the rounded vectors, |‖ê − μ̂‖ − ‖e − μ‖| ≤ u (‖e‖ + ‖μ‖) (triangle
// inequality, u the precision's relative rounding: 2^-9 bf16, 2^-12 fp16); tested with 2u on d against the ref.
class LowPrecisionPrototypes : public ::testing::TestWithParam<BackendCase> {};

TEST_P(LowPrecisionPrototypes, WithinRoundingBound) {
  const BackendCase bc = GetParam();
  auto ref = ref_backend();
  auto be = get_backend(bc.kind);
  const int64_t dim = 64, rows = 300;
  std::vector<Tensor> classes;
  for (int64_t k : {1, 50, 1000}) {
    classes.push_back(Tensor::from_f32({k, dim}, normal_floats(static_cast<size_t>(k * dim), static_cast<uint64_t>(k))));
  }
  const auto e = normal_floats(static_cast<size_t>(rows * dim), 78);
  auto pr = ref->prepare_prototypes(classes, Precision::FP32);
  auto pc = be->prepare_prototypes(classes, bc.precision);
  EXPECT_EQ(pc->precision, bc.precision);
  std::vector<float> dr(static_cast<size_t>(rows * 3));
  auto rctx = ref->create_context();
  auto ctx = be->create_context();
  ref->min_sq_distance(*rctx, *pr, {.e = e.data(), .rows = rows, .e_stride = dim, .out = dr.data()});
  DeviceArray de(*be, e), dd(*be, dr.size());
  be->min_sq_distance(*ctx, *pc, {.e = de.get(), .rows = rows, .e_stride = dim, .out = dd.get()});
  const std::vector<float> dc = dd.host();
  // int8 computes the prototype distances in bf16.
  const double u = bc.precision == Precision::BF16 || bc.precision == Precision::INT8 ? 1.0 / 512 : 1.0 / 4096;
  const double norm = 2.0 * std::sqrt(static_cast<double>(dim)) * 1.5;  // ‖e‖ + ‖μ‖ for unit normals, with margin
  for (size_t i = 0; i < dr.size(); ++i) ASSERT_NEAR(std::sqrt(dc[i]), std::sqrt(dr[i]), 2 * u * norm) << i;
}

std::vector<BackendCase> low_precision_cases() {
  std::vector<BackendCase> out;
  for (const BackendCase& c : test::backend_cases(false))
    if (c.precision != Precision::FP32) out.push_back(c);
  return out;
}

INSTANTIATE_TEST_SUITE_P(Backends, LowPrecisionPrototypes, ::testing::ValuesIn(low_precision_cases()),
                         test::backend_param_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(LowPrecisionPrototypes);

TEST(Backends, RegistryHasTheBuiltIns) {
  const std::vector<BackendKind> b = available_backends();
  EXPECT_NE(std::find(b.begin(), b.end(), BackendKind::Ref), b.end());
  EXPECT_NE(std::find(b.begin(), b.end(), BackendKind::Cpu), b.end());
  EXPECT_EQ(get_backend(BackendKind::Cpu).get(), get_backend(BackendKind::Cpu).get());  // one instance per process
  EXPECT_EQ(backend_precisions(BackendKind::Ref), (std::vector<Precision>{Precision::FP32, Precision::INT8}));
}

TEST(Backends, UnknownNamesAndMissingBackendsAreErrors) {
  EXPECT_THROW(parse_backend("gpu9000"), Error);
  if (!backend_available(BackendKind::Cuda)) test::expect_error([] { get_backend(BackendKind::Cuda); }, "not available");
}

}  // namespace
}  // namespace pixood
