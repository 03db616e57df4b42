// stages/resample: tables, API and bad arguments (the numerics against torch are in parity/resample_parity_test).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <numeric>

#include "backend/resample.h"
#include "pixood/error.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;
using ::testing::ThrowsMessage;

// Weights of every output sum to 1 (up to float rounding) and indices stay inside the input, for all modes.
TEST(ResampleAxis, WeightsAreNormalisedAndIndicesInRange) {
  for (ResampleMode m : {ResampleMode::Bilinear, ResampleMode::BilinearAA, ResampleMode::Bicubic,
                         ResampleMode::BicubicAA})
    for (auto [in, out] : {std::pair{2048, 630}, {37, 22}, {37, 45}, {5, 1}, {1, 7}, {10, 10}}) {
      const ResampleAxis ax = plan_resample_axis(m, in, out);
      for (int o = 0; o < out; ++o) {
        double sum = 0;
        for (int k = 0; k < ax.count[static_cast<size_t>(o)]; ++k) {
          const size_t at = static_cast<size_t>(o * ax.taps + k);
          ASSERT_GE(ax.index[at], 0);
          ASSERT_LT(ax.index[at], in);
          sum += ax.weight[at];
        }
        ASSERT_NEAR(sum, 1.0, 1e-5) << static_cast<int>(m) << " " << in << "->" << out << " o=" << o;
      }
    }
}

// Antialiasing widens the support by in/out when shrinking: 2048 -> 630 reads ~7 inputs per output.
TEST(ResampleAxis, AntialiasSupportScalesWithTheRatio) {
  EXPECT_EQ(plan_resample_axis(ResampleMode::BilinearAA, 2048, 630).taps, 9);  // 2·ceil(3.25) + 1
  EXPECT_EQ(plan_resample_axis(ResampleMode::BicubicAA, 37, 22).taps, 2 * 4 + 1);
  EXPECT_EQ(plan_resample_axis(ResampleMode::BilinearAA, 100, 300).taps, 3);
  EXPECT_EQ(plan_resample_axis(ResampleMode::Bilinear, 2048, 630).taps, 2);
  EXPECT_TRUE(plan_resample_axis(ResampleMode::Bicubic, 37, 37).identity);
  EXPECT_FALSE(plan_resample_axis(ResampleMode::Bicubic, 37, 37, 1.01).identity);
}

TEST(ResampleAxis, ScaledSizeIsFloor) {
  EXPECT_EQ(scaled_size(37, 22.1 / 37), 22);
  EXPECT_EQ(scaled_size(37, 45.1 / 37), 45);
  EXPECT_EQ(scaled_size(13, 2.3), 29);
  EXPECT_THAT([] { scaled_size(37, 0.01); }, ThrowsMessage<Error>(HasSubstr("turns size 37 into 0")));
  EXPECT_THAT([] { scaled_size(37, -1.0); }, ThrowsMessage<Error>(HasSubstr("bad scale factor")));
}

// A constant image stays constant under every mode (weights sum to one; no border darkening).
TEST(Resampler, ConstantStaysConstant) {
  const std::vector<float> src(2 * 9 * 11, 0.25f);
  for (ResampleMode m : {ResampleMode::Bilinear, ResampleMode::BilinearAA, ResampleMode::Bicubic,
                         ResampleMode::BicubicAA}) {
    Resampler r(m, {2, 9, 11}, 5, 23);
    for (float v : r.run(src)) ASSERT_NEAR(v, 0.25f, 1e-6);
  }
}

TEST(Resampler, ReusableAcrossInputs) {
  Resampler r(ResampleMode::BilinearAA, {1, 4, 4}, 2, 2);
  std::vector<float> a(16), b(16, 1.0f);
  std::iota(a.begin(), a.end(), 0.0f);
  const std::vector<float> ya = r.run(a), yb = r.run(b), ya2 = r.run(a);
  EXPECT_EQ(ya, ya2);
  for (float v : yb) EXPECT_FLOAT_EQ(v, 1.0f);
  // 4 -> 2: scale 2 widens the triangle to support 2; output 0 reads inputs 0..2 with weights 0.75, 0.75, 0.25
  // normalised to 3/7, 3/7, 1/7 on each axis, so for a[r][c] = 4r + c it is 25/7.
  EXPECT_NEAR(ya[0], 25.0 / 7.0, 1e-5);
}

TEST(Resampler, BadArgumentsAreErrors) {
  EXPECT_THAT([] { Resampler(ResampleMode::Bilinear, {1, 4, 4}, 0, 2); },
              ThrowsMessage<Error>(HasSubstr("sizes must be positive")));
  EXPECT_THAT([] { Resampler(ResampleMode::Bilinear, {0, 4, 4}, 2, 2); },
              ThrowsMessage<Error>(HasSubstr("empty input")));
  Resampler r(ResampleMode::Bilinear, {1, 4, 4}, 2, 2);
  std::vector<float> src(15), dst(4);
  EXPECT_THAT([&] { r.run(src, dst); }, ThrowsMessage<Error>(HasSubstr("15 input values")));
  src.resize(16);
  dst.resize(5);
  EXPECT_THAT([&] { r.run(src, dst); }, ThrowsMessage<Error>(HasSubstr("5 output values")));
}

TEST(Resampler, TensorFormKeepsLeadingDims) {
  Tensor x = Tensor::zeros(DType::F32, {2, 3, 8, 6});
  float* p = x.mutable_data_as<float>();
  for (int64_t i = 0; i < x.numel(); ++i) p[i] = static_cast<float>(i % 7);
  const Tensor y = resample(x, ResampleMode::BicubicAA, 4, 9);
  EXPECT_EQ(y.shape(), (Shape{2, 3, 4, 9}));
  const std::vector<float> flat = resize_bicubic_aa({p, static_cast<size_t>(x.numel())}, {6, 8, 6}, 4, 9);
  EXPECT_EQ(y.to_f32_vector(), flat);
  EXPECT_THAT([] { resample(Tensor::zeros(DType::F16, {2, 2}), ResampleMode::Bilinear, 1, 1); },
              ThrowsMessage<Error>(HasSubstr("expected an F32 tensor")));
}

}  // namespace
}  // namespace pixood
