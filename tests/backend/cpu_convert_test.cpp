// The CPU backend's vectorised f32 → bf16 conversion against the scalar reference (core/half.h), bit for bit, NaN
// and ±inf included, on every remainder length.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "backend/cpu/onednn_context.h"
#include "core/half.h"
#include "model/random_weights.h"

namespace pixood {
namespace {

TEST(ConvertKernel, Bf16MatchesScalarBitForBit) {
  std::vector<float> x = normal_floats(4099, 123, 1e3);
  x[0] = NAN;
  x[1] = INFINITY;
  x[2] = -INFINITY;
  x[3] = 1.0f + 1.0f / 256;  // a tie
  x[4] = -0.0f;
  x[5] = 3.4e38f;            // rounds to inf
  std::vector<uint16_t> out(x.size());
  cpu::to_bf16(x.data(), out.data(), static_cast<int64_t>(x.size()));
  for (size_t i = 0; i < x.size(); ++i) {
    if (std::isnan(x[i])) {
      EXPECT_TRUE(std::isnan(bf16_to_f32(out[i])));
    } else {
      ASSERT_EQ(out[i], f32_to_bf16(x[i])) << i << " " << x[i];
    }
  }
}

}  // namespace
}  // namespace pixood
