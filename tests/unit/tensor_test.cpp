// Tensor storage and half-precision conversions.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "core/half.h"
#include "core/tensor.h"
#include "pixood/error.h"

namespace pixood {
namespace {

TEST(Tensor, ZerosIsAlignedAndZero) {
  Tensor t = Tensor::zeros(DType::F32, {3, 5});
  EXPECT_EQ(t.numel(), 15);
  EXPECT_EQ(t.nbytes(), 60u);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(t.data()) % 64, 0u);
  for (int i = 0; i < 15; ++i) EXPECT_EQ(t.data_as<float>()[i], 0.0f);
}

TEST(Tensor, ReshapeChecksCount) {
  Tensor t = Tensor::zeros(DType::F32, {4, 6});
  EXPECT_EQ(t.reshaped({2, 12}).dim(1), 12);
  EXPECT_THROW(t.reshaped({5, 5}), Error);
}

TEST(Tensor, BorrowedIsReadOnly) {
  static const float data[4] = {1, 2, 3, 4};
  Tensor t = Tensor::borrow(DType::F32, {4}, data, nullptr);
  EXPECT_THROW(t.mutable_data(), Error);
  EXPECT_EQ(t.to_f32_vector()[3], 4.0f);
}

TEST(Tensor, U16NameSizeAndConversion) {
  EXPECT_EQ(dtype_size(DType::U16), 2u);
  EXPECT_EQ(dtype_name(DType::U16), "U16");
  EXPECT_EQ(dtype_from_name("U16"), DType::U16);
  static const uint16_t data[3] = {0, 513, 65535};
  Tensor t = Tensor::borrow(DType::U16, {3}, data, nullptr);
  EXPECT_EQ(t.to_f32_vector(), (std::vector<float>{0.0f, 513.0f, 65535.0f}));
}

TEST(Tensor, NegativeDimensionRejected) { EXPECT_THROW(Tensor::zeros(DType::F32, {2, -1}), Error); }

TEST(Half, Bf16RoundTripAndRounding) {
  EXPECT_EQ(bf16_to_f32(f32_to_bf16(1.0f)), 1.0f);
  // 1 + 2^-8 is a tie between 1 and 1 + 2^-7: rounds to even (1).
  EXPECT_EQ(bf16_to_f32(f32_to_bf16(1.0f + 1.0f / 256)), 1.0f);
  EXPECT_EQ(bf16_to_f32(f32_to_bf16(1.0f + 3.0f / 256)), 1.0f + 4.0f / 256);
  EXPECT_TRUE(std::isnan(bf16_to_f32(f32_to_bf16(NAN))));
}

TEST(Half, F16MatchesKnownBitPatterns) {
  EXPECT_EQ(f32_to_f16(1.0f), 0x3c00);
  EXPECT_EQ(f32_to_f16(-2.0f), 0xc000);
  EXPECT_EQ(f32_to_f16(65504.0f), 0x7bff);
  EXPECT_EQ(f32_to_f16(65520.0f), 0x7c00);         // rounds up to inf
  EXPECT_EQ(f32_to_f16(std::ldexp(1.0f, -24)), 0x0001);  // smallest subnormal
  EXPECT_EQ(f32_to_f16(std::ldexp(1.0f, -25)), 0x0000);  // tie -> even (0)
  EXPECT_EQ(f32_to_f16(std::ldexp(3.0f, -25)), 0x0002);  // 1.5 ulp -> 2
  EXPECT_EQ(f16_to_f32(0x0001), std::ldexp(1.0f, -24));
  EXPECT_EQ(f16_to_f32(0x3555), 0.333251953125f);
  // Every finite half survives a round trip through float.
  for (uint32_t h = 0; h < 0x10000; ++h) {
    if ((h & 0x7c00) == 0x7c00) continue;
    ASSERT_EQ(f32_to_f16(f16_to_f32(static_cast<uint16_t>(h))), h) << h;
  }
}

}  // namespace
}  // namespace pixood
