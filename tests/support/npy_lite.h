// A minimal .npy reader for the tests (little-endian f4/f8/u1/u2, C order); src/io/npy.h will replace it.
#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace pixood::test {

struct NpyArray {
  std::string descr;           // "<f4", "<f8", "|u1", "<u2"
  std::vector<int64_t> shape;  // C order
  std::vector<double> values;  // every supported dtype is exact in double

  std::vector<float> f32() const { return {values.begin(), values.end()}; }
};

// Throws std::runtime_error naming the file on anything it does not support.
NpyArray read_npy(const std::filesystem::path& path);

}  // namespace pixood::test
