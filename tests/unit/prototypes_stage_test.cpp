// The prototype stage: sim = 1 / (1 + 0.5·d) of the nearest prototype (reference: direct double-precision
// distances), and with eval_scale_factor the features and logits bilinearly upsampled first (reference: the
// PyTorch-exact resampler applied plane by plane). Tolerance 1e-5.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "model/random_weights.h"
#include "stages/prototypes.h"

namespace pixood {
namespace {

// sims[p, c] from plain loops.
std::vector<float> direct_sims(const std::vector<float>& e, int64_t P, int64_t D, const std::vector<std::vector<float>>& protos) {
  std::vector<float> out;
  for (int64_t p = 0; p < P; ++p) {
    for (const auto& mu : protos) {
      double best = std::numeric_limits<double>::infinity();
      for (size_t k = 0; k < mu.size() / static_cast<size_t>(D); ++k) {
        double s = 0;
        for (int64_t i = 0; i < D; ++i) {
          const double diff = e[static_cast<size_t>(p * D + i)] - mu[k * static_cast<size_t>(D) + static_cast<size_t>(i)];
          s += diff * diff;
        }
        best = std::min(best, s);
      }
      out.push_back(static_cast<float>(1.0 / (1.0 + 0.5 * std::sqrt(best))));
    }
  }
  return out;
}

TEST(PrototypeStage, SimilarityOfNearestPrototype) {
  const int64_t D = 16, gh = 3, gw = 5, P = gh * gw;
  std::vector<std::vector<float>> raw = {normal_floats(7 * D, 1), normal_floats(40 * D, 2)};
  std::vector<Tensor> protos = {Tensor::from_f32({7, D}, raw[0]), Tensor::from_f32({40, D}, raw[1])};
  const auto e = normal_floats(static_cast<size_t>(P * D), 3);
  const auto logits = normal_floats(static_cast<size_t>(P * 2), 4);
  for (BackendKind name : {BackendKind::Ref, BackendKind::Cpu}) {
    auto be = get_backend(name);
    auto ctx = be->create_context();
    const PreparedPrototypeStage stage = prepare_prototype_stage(*be, protos, 0.5, 1, Precision::FP32);
    PrototypePlan plan = plan_prototypes(*be, stage, gh, gw);
    const auto out = prototypes_forward(*be, *ctx, stage, plan, e.data(), D, logits.data());
    EXPECT_EQ(plan.out_h, gh);
    EXPECT_EQ(out.logits, logits.data());  // no copy without upsampling
    const auto expect = direct_sims(e, P, D, raw);
    for (size_t i = 0; i < expect.size(); ++i) ASSERT_NEAR(out.sims[i], expect[i], 1e-5) << pixood::name(name) << " " << i;
  }
}

TEST(PrototypeStage, ScaleFactorUpsamplesFeaturesAndLogits) {
  const int64_t D = 8, C = 3, gh = 2, gw = 3, f = 4;
  std::vector<std::vector<float>> raw = {normal_floats(5 * D, 5), normal_floats(5 * D, 6), normal_floats(9 * D, 7)};
  std::vector<Tensor> protos;
  for (const auto& r : raw) protos.push_back(Tensor::from_f32({static_cast<int64_t>(r.size()) / D, D}, r));
  const auto e = normal_floats(static_cast<size_t>(gh * gw * D), 8);
  const auto logits = normal_floats(static_cast<size_t>(gh * gw * C), 9);
  auto be = get_backend(BackendKind::Ref);
  auto ctx = be->create_context();
  const PreparedPrototypeStage stage = prepare_prototype_stage(*be, protos, 0.5, static_cast<int>(f), Precision::FP32);
  PrototypePlan plan = plan_prototypes(*be, stage, gh, gw);
  const auto out = prototypes_forward(*be, *ctx, stage, plan, e.data(), D, logits.data());
  ASSERT_EQ(plan.out_h, gh * f);
  ASSERT_EQ(plan.out_w, gw * f);
  const int64_t Po = gh * gw * f * f;
  // Reference: planes through resize_by_scale, back to rows.
  auto upsample = [&](const std::vector<float>& rows, int64_t channels) {
    std::vector<float> planes(rows.size());
    for (int64_t p = 0; p < gh * gw; ++p)
      for (int64_t c = 0; c < channels; ++c) planes[static_cast<size_t>(c * gh * gw + p)] = rows[static_cast<size_t>(p * channels + c)];
    const auto big = resize_by_scale(ResampleMode::Bilinear, planes, {static_cast<int>(channels), gh, gw}, f, f);
    std::vector<float> out_rows(big.size());
    for (int64_t p = 0; p < Po; ++p)
      for (int64_t c = 0; c < channels; ++c) out_rows[static_cast<size_t>(p * channels + c)] = big[static_cast<size_t>(c * Po + p)];
    return out_rows;
  };
  const auto up_logits = upsample(logits, C);
  for (size_t i = 0; i < up_logits.size(); ++i) ASSERT_NEAR(out.logits[i], up_logits[i], 1e-6);
  const auto expect = direct_sims(upsample(e, D), Po, D, raw);
  for (size_t i = 0; i < expect.size(); ++i) ASSERT_NEAR(out.sims[i], expect[i], 1e-5) << i;
}

}  // namespace
}  // namespace pixood
