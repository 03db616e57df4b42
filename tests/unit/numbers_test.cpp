// The one parse of user-typed numbers (include/pixood/numbers.h): strict syntax, the target type's range never
// exceeded (no wrap, no truncation), the range in every message.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <string>

#include "core/limits.h"
#include "pixood/numbers.h"
#include "pixood/runtime.h"
#include "support/test_support.h"

namespace pixood {
namespace {

TEST(Numbers, IntegersAreDecimalAndWhole) {
  EXPECT_EQ(parse_number<int>("42", "--x"), 42);
  EXPECT_EQ(parse_number<int>("-7", "--x"), -7);
  EXPECT_EQ(parse_number<int>("010", "--x"), 10);  // decimal, not CLI11's octal 8
  EXPECT_EQ(parse_number<uint64_t>("18446744073709551615", "--x"), std::numeric_limits<uint64_t>::max());
  for (const char* bad : {"", " 4", "4 ", "+4", "0x10", "1e3", "1.5", "4k", "--", "-", "1'000", "٣"})
    test::expect_error([&] { parse_number<int>(bad, "--x"); }, "is not an integer");
}

TEST(Numbers, NothingWrapsOrTruncates) {
  // 2^44 MiB shifted to bytes was 0 (no limit); 2^44 + 1 was 1 MiB: now each is refused by the bound it passes.
  test::expect_error([] { parse_number<uint64_t>("17592186044417", "--max-frame-mib", 0, 1 << 24); },
                     "--max-frame-mib: 17592186044417 is outside 0..16777216");
  test::expect_error([] { parse_number<int>("99999999999", "--size", 1); },
                     "--size: 99999999999 is too large (at most 2147483647)");
  test::expect_error([] { parse_number<int>("-99999999999", "--size", 1); }, "--size: -99999999999 is below 1");
  test::expect_error([] { parse_number<uint32_t>("-1", "--seed"); }, "--seed: -1 is below 0");
  test::expect_error([] { parse_number<uint64_t>("18446744073709551616", "--seed"); },
                     "--seed: 18446744073709551616 is too large (at most 18446744073709551615)");
  test::expect_error([] { parse_number<int>("100000", "--threads", 0, 64); }, "--threads: 100000 is outside 0..64");
}

TEST(Numbers, RealsAreFiniteAndInRange) {
  EXPECT_DOUBLE_EQ(parse_number<double>("1e-4", "--lr"), 1e-4);
  EXPECT_FLOAT_EQ(parse_number<float>("0.5", "--threshold", 0, 1), 0.5f);
  for (const char* bad : {"nan", "inf", "-inf", "NaN"})
    test::expect_error([&] { parse_number<double>(bad, "--t"); }, "is not a finite number");
  for (const char* bad : {"", "0x1p3", " 1", "1,5", "+1", "one"})
    test::expect_error([&] { parse_number<double>(bad, "--t"); }, "is not a number");
  test::expect_error([] { parse_number<float>("1e39", "--t"); }, "--t: 1e39 over- or underflows a 32-bit float");
  test::expect_error([] { parse_number<float>("1.5", "--threshold", 0, 1); }, "--threshold: 1.5 is outside 0..1");
}

TEST(Numbers, TypedValuesGiveTheSameMessages) {
  EXPECT_NO_THROW(check_in_range(5, "x", 0, 10));
  test::expect_error([] { check_in_range(int64_t{100000}, "random model: --depth", 0, 128); },
                     "random model: --depth: 100000 is outside 0..128");
  test::expect_error([] { check_in_range(1e300, "slope", 0.0, 1e6); }, "slope: 1e+300 is outside 0..1e+06");
  test::expect_error([] { check_in_range(std::numeric_limits<double>::quiet_NaN(), "lr", 0.0, 1.0); },
                     "lr: nan is not a finite number");
}

TEST(Numbers, ThreadCountsAreBounded) {
  // 100 000 threads crashed libgomp; 20 000 took 27 s on a 64x48 image.
  EXPECT_GE(max_threads(), 64);
  EXPECT_NO_THROW(check_thread_count(0, "t"));
  EXPECT_NO_THROW(check_thread_count(max_threads(), "t"));
  test::expect_error([] { check_thread_count(100000, "SessionOptions::threads"); },
                     "SessionOptions::threads: 100000 is outside 0..");
  test::expect_error([] { check_thread_count(-1, "t"); }, "t: -1 is outside 0..");
  test::expect_error([] { set_default_threads(100000); }, "set_default_threads: 100000 is outside 0..");
}

}  // namespace
}  // namespace pixood
