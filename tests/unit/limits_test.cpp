// Size limits: every parser refuses a declared size over its limit before allocating, naming the limit and the
// environment variable; each variable raises or lowers it; a bad value is a clear error.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

#include "core/limits.h"
#include "io/npy.h"
#include "io/pth.h"
#include "io/safetensors.h"
#include "pixood/image.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;

// Sets an environment variable for the scope.
struct Env {
  std::string name;
  Env(const char* n, const char* v) : name(n) { ::setenv(n, v, 1); }
  ~Env() { ::unsetenv(name.c_str()); }
};

TEST(Limits, DefaultsEnvironmentOverridesAndBadValues) {
  EXPECT_EQ(limit_value(Limit::ImagePixels), uint64_t{1} << 26);
  EXPECT_EQ(limit_value(Limit::TensorBytes), uint64_t{8} << 30);
  EXPECT_EQ(limit_value(Limit::HeaderBytes), 100'000'000u);
  EXPECT_EQ(limit_value(Limit::Rank), 64u);
  EXPECT_EQ(limit_note(Limit::ImagePixels), "the limit is 67108864 pixels; set PIXOOD_MAX_IMAGE_PIXELS to raise it");
  {
    Env e("PIXOOD_MAX_TENSOR_BYTES", "1000");
    EXPECT_EQ(limit_value(Limit::TensorBytes), 1000u);
  }
  // One parse for every number a user types (pixood/numbers.h): no wrap, no suffix, no hex, the range said.
  for (const auto& [bad, why] : std::vector<std::pair<std::string, std::string>>{
           {"lots", "'lots' is not an integer"},
           {"0", "0 is below 1"},
           {"-5", "-5 is below 1"},
           {"12k", "'12k' is not an integer"},
           {"0x10", "'0x10' is not an integer"},
           {" 7", "' 7' is not an integer"},
           {"18446744073709551616", "18446744073709551616 is too large (at most 18446744073709551615)"}}) {
    Env e("PIXOOD_MAX_TENSOR_BYTES", bad.c_str());
    test::expect_error([] { limit_value(Limit::TensorBytes); }, "PIXOOD_MAX_TENSOR_BYTES: " + why);
  }
  EXPECT_EQ(limit_value(Limit::JsonDepth), 64u);
}

TEST(Limits, ImagesAreRefusedFromTheirHeader) {
  Env e("PIXOOD_MAX_IMAGE_PIXELS", "4");
  for (const char* f : {"rgb8.png", "photo420.jpg"}) {
    test::expect_error([&] { read_image(test::fixture(std::string("images/") + f).string()); },
                       "pixels; the limit is 4 pixels; set PIXOOD_MAX_IMAGE_PIXELS to raise it");
  }
  // Raised, the default refusal of a 100000x100000 header goes away (and the decoder then finds the data missing).
  Env big("PIXOOD_MAX_IMAGE_PIXELS", "100000000000");
  const std::string msg = test::error_of([] { read_image(test::fixture("images/huge.png").string()); });
  EXPECT_THAT(msg, ::testing::Not(HasSubstr("too large")));
}

TEST(Limits, TensorsArraysAndStoragesAreRefusedBeforeAllocating) {
  Env e("PIXOOD_MAX_TENSOR_BYTES", "4");
  test::expect_error([] { read_npy(test::fixture("io/f8.npy").string()); },
                     "(the limit is 4 bytes; set PIXOOD_MAX_TENSOR_BYTES to raise it)");
  test::expect_error([] { read_safetensors(test::fixture("io/python_written.safetensors").string()); },
                     "bytes (the limit is 4 bytes; set PIXOOD_MAX_TENSOR_BYTES to raise it)");
  test::expect_error([] { read_pth(test::fixture("io/state_dict.pth").string()); },
                     "bytes (the limit is 4 bytes; set PIXOOD_MAX_TENSOR_BYTES to raise it)");
}

TEST(Limits, HeadersAndRanks) {
  {
    Env e("PIXOOD_MAX_HEADER_BYTES", "16");
    test::expect_error([] { read_npy(test::fixture("io/f4.npy").string()); }, "npy file");
    test::expect_error([] { read_npy(test::fixture("io/f4.npy").string()); }, "set PIXOOD_MAX_HEADER_BYTES");
    test::expect_error([] { read_safetensors(test::fixture("io/python_written.safetensors").string()); },
                       "set PIXOOD_MAX_HEADER_BYTES");
    test::expect_error([] { read_pth(test::fixture("io/state_dict.pth").string()); }, "data.pkl' is");
  }
  Env r("PIXOOD_MAX_RANK", "2");
  test::expect_error([] { read_npy(test::fixture("io/rank4.npy").string()); },
                     "the array has 4 dimensions (the limit is 2 dimensions; set PIXOOD_MAX_RANK to raise it)");
}

}  // namespace
}  // namespace pixood
