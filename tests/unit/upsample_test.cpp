// The upsample tables and kernels against per-class PyTorch-exact bilinear resampling (stages/resample, itself
// tested against torch) followed by 1 − max; tolerance 1e-6 absolute on scores in [0, 1]. On every host backend.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "backend/backend.h"
#include "backend/upsample_tables.h"
#include "model/random_weights.h"
#include "pixood/error.h"

namespace pixood {
namespace {

TEST(Upsample, MatchesPerClassBilinearThenMax) {
  const int gh = 5, gw = 11, C = 4, H = 77, W = 160;
  Rng rng(3);
  std::vector<float> scores(static_cast<size_t>(gh * gw * C));
  for (float& s : scores) s = static_cast<float>(rng.uniform());
  const std::vector<int> chosen = {3, 1};
  for (BackendKind kind : {BackendKind::Ref, BackendKind::Cpu}) {
  SCOPED_TRACE(name(kind));
  auto be = get_backend(kind);
  auto ctx = be->create_context();
  const UpsampleTables up = make_upsample_tables(gh, gw, H, W);
  std::vector<float> anomaly(static_cast<size_t>(H * W)), per_class(2 * anomaly.size()), scratch(2 * gh * W);
  be->upsample_anomaly(*ctx, up, {.scores = scores.data(), .num_classes = C, .classes = chosen,
                                  .anomaly = anomaly.data(), .per_class = per_class.data(), .scratch = scratch.data()});
  std::vector<float> expected(anomaly.size(), -1.0f);
  for (size_t e = 0; e < chosen.size(); ++e) {
    std::vector<float> plane(static_cast<size_t>(gh * gw));
    for (int p = 0; p < gh * gw; ++p) plane[static_cast<size_t>(p)] = scores[static_cast<size_t>(p * C + chosen[e])];
    const auto big = resize_bilinear(plane, {1, gh, gw}, H, W);
    for (size_t i = 0; i < big.size(); ++i) {
      expected[i] = std::max(expected[i], big[i]);
      ASSERT_NEAR(per_class[e * big.size() + i], big[i], 1e-6);
    }
  }
  for (size_t i = 0; i < anomaly.size(); ++i) ASSERT_NEAR(anomaly[i], 1.0f - expected[i], 1e-6) << i;
  }
}

TEST(Upsample, ClassMapIsNearestArgmax) {
  const int gh = 2, gw = 3, C = 3;
  // Patch p's arg-max is p % 3.
  std::vector<float> logits(static_cast<size_t>(gh * gw * C), 0.0f);
  for (int p = 0; p < gh * gw; ++p) logits[static_cast<size_t>(p * C + p % 3)] = 1.0f;
  auto be = get_backend(BackendKind::Cpu);
  auto ctx = be->create_context();
  const UpsampleTables up = make_upsample_tables(gh, gw, 4, 6);
  std::vector<uint8_t> map(24), scratch(static_cast<size_t>(gh * gw));
  be->class_map(*ctx, up, {.logits = logits.data(), .num_classes = C, .out = map.data(), .scratch = scratch.data()});
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 6; ++x) EXPECT_EQ(map[static_cast<size_t>(y * 6 + x)], ((y / 2) * gw + x / 2) % 3);
}

TEST(Upsample, RejectsBadClasses) {
  const UpsampleTables up = make_upsample_tables(2, 2, 4, 4);
  std::vector<float> scores(8), out(16), scratch(8);
  const std::vector<int> bad = {2};
  for (BackendKind kind : {BackendKind::Ref, BackendKind::Cpu}) {
    auto be = get_backend(kind);
    auto ctx = be->create_context();
    EXPECT_THROW(be->upsample_anomaly(*ctx, up, {.scores = scores.data(), .num_classes = 2, .classes = bad,
                                                 .anomaly = out.data(), .scratch = scratch.data()}),
                 Error);
  }
}

}  // namespace
}  // namespace pixood
