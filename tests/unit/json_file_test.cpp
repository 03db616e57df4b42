// JSON read by pixood: nesting bounded (200 000 levels overflowed the stack when a model's settings were copied),
// duplicate keys refused, values read as their own type (no silent 2^40 -> 0, 1.5 -> 1, 1e300 -> inf).
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <array>
#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include "io/json_file.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using nlohmann::json;

std::string nested(int depth) {
  return std::string(static_cast<size_t>(depth), '[') + std::string(static_cast<size_t>(depth), ']');
}

TEST(JsonFile, NestingIsBoundedBeforeAnythingRecursive) {
  EXPECT_NO_THROW(parse_json(nested(64), "x"));
  test::expect_error([] { parse_json(nested(66), "m.pixood: settings"); },
                     "m.pixood: settings: JSON nests deeper than 64 levels (the limit is 64 levels; set "
                     "PIXOOD_MAX_JSON_DEPTH to raise it)");
  // The case that crashed: far beyond the stack, refused during the (iterative) parse.
  test::expect_error([] { parse_json("{\"a\":" + nested(200000) + "}", "x"); }, "JSON nests deeper than 64");
  test::expect_error([] { parse_json(nested(10), "header", 8); }, "header: JSON nests deeper than 8 levels");
}

TEST(JsonFile, DuplicateKeysAndBadTextAreRefused) {
  test::expect_error([] { parse_json(R"({"a": 1, "b": {"c": 1, "c": 2}})", "cfg"); },
                     "cfg: duplicate key 'c' (a key may appear once per object)");
  EXPECT_NO_THROW(parse_json(R"({"a": {"c": 1}, "b": {"c": 2}})", "cfg"));
  test::expect_error([] { parse_json("{\"a\": ", "cfg"); }, "cfg: not valid JSON");
}

TEST(JsonFile, FilesMustBeRegular) {
  test::TempDir tmp;
  test::expect_error([&] { read_json_file(tmp.path(), "classes file"); }, "is a folder, not a file");
  const auto fifo = tmp / "pipe.json";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  test::expect_error([&] { read_json_file(fifo, "config.json"); }, "is a FIFO (named pipe), not a regular file");
  EXPECT_TRUE(read_json_or_null(fifo).is_null());
  std::ofstream(tmp / "ok.json") << R"({"a": [1, 2]})";
  EXPECT_EQ(read_json_file(tmp / "ok.json", "f")["a"][1], 2);
}

TEST(JsonFile, ValuesAreReadAsTheirOwnType) {
  const json j = json::parse(R"({"big": 1099511627776, "half": 1.5, "neg": -3, "huge": 1e300, "s": "x",
                                 "v": [1, 2, 3], "a3": [0.5, 1, 2], "t": true, "u": 18446744073709551615})");
  EXPECT_EQ(json_as<int64_t>(j["big"], "big"), int64_t{1} << 40);
  test::expect_error([&] { json_as<int>(j["big"], "m: schema_version"); },
                     "m: schema_version holds 1099511627776, outside -2147483648..2147483647");
  test::expect_error([&] { json_as<int>(j["half"], "k"); }, "k holds 1.5, not an integer");
  test::expect_error([&] { json_as<uint32_t>(j["neg"], "k"); }, "k holds -3, outside 0..4294967295");
  EXPECT_EQ(json_as<uint64_t>(j["u"], "u"), UINT64_MAX);
  test::expect_error([&] { json_as<int64_t>(j["u"], "k"); }, "outside");
  test::expect_error([&] { json_as<float>(j["huge"], "std"); }, "std holds 1e+300, not a finite 32-bit float");
  EXPECT_DOUBLE_EQ(json_as<double>(j["huge"], "d"), 1e300);
  test::expect_error([&] { json_as<bool>(j["neg"], "b"); }, "b holds -3, not true or false");
  test::expect_error([&] { json_as<std::string>(j["neg"], "s"); }, "s holds -3, not a string");
  EXPECT_EQ((json_as<std::vector<int>>(j["v"], "v")), (std::vector<int>{1, 2, 3}));
  test::expect_error([&] { json_as<std::vector<int>>(j["a3"], "taps"); }, "taps[0] holds 0.5, not an integer");
  EXPECT_EQ((json_as<std::array<float, 3>>(j["a3"], "mean")), (std::array<float, 3>{0.5f, 1, 2}));
  test::expect_error([&] { json_as<std::array<float, 2>>(j["a3"], "m"); }, "m holds [0.5,1,2], not a list of 2");
  EXPECT_EQ(json_get_or<int>(j, "absent", 7, "obj"), 7);
  test::expect_error([&] { json_get_or<int>(j, "half", 7, "obj"); }, "obj.half holds 1.5, not an integer");
}

}  // namespace
}  // namespace pixood
