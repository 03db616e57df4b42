// Shared by the io tests: the fixtures' expected.json, exact tensor comparison, and capturing pixood::Error messages.
#pragma once
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/half.h"
#include "core/tensor.h"
#include "pixood/error.h"
#include "support/test_support.h"

namespace pixood::test {

inline std::string io_fixture(const std::string& name) { return fixture("io/" + name).string(); }

inline const nlohmann::json& io_expected() {
  static const nlohmann::json j = [] {
    std::ifstream f(io_fixture("expected.json"));
    return nlohmann::json::parse(f);
  }();
  return j;
}

// Every element as a double, exactly (the fixtures hold no integer beyond 2^53).
inline std::vector<double> exact_values(const Tensor& t) {
  std::vector<double> out;
  for (int64_t i = 0; i < t.numel(); ++i) {
    switch (t.dtype()) {
      case DType::F64: out.push_back(t.data_as<double>()[i]); break;
      case DType::F32: out.push_back(t.data_as<float>()[i]); break;
      case DType::F16: out.push_back(f16_to_f32(t.data_as<uint16_t>()[i])); break;
      case DType::BF16: out.push_back(bf16_to_f32(t.data_as<uint16_t>()[i])); break;
      case DType::I64: out.push_back(static_cast<double>(t.data_as<int64_t>()[i])); break;
      case DType::I32: out.push_back(t.data_as<int32_t>()[i]); break;
      case DType::I16: out.push_back(t.data_as<int16_t>()[i]); break;
      case DType::U16: out.push_back(t.data_as<uint16_t>()[i]); break;
      case DType::I8: out.push_back(t.data_as<int8_t>()[i]); break;
      case DType::U8:
      case DType::Bool: out.push_back(t.data_as<uint8_t>()[i]); break;
    }
  }
  return out;
}

// spec: {"dtype": "F32", "shape": [...], "values": [...]} as scripts/make_io_fixtures.py writes it.
inline void expect_tensor(const Tensor& t, const nlohmann::json& spec, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(dtype_name(t.dtype()), spec.at("dtype").get<std::string>());
  EXPECT_EQ(t.shape(), spec.at("shape").get<Shape>());
  EXPECT_EQ(exact_values(t), spec.at("values").get<std::vector<double>>());
}

// An owning tensor with the spec's dtype, shape and values.
inline Tensor tensor_from_spec(const nlohmann::json& spec) {
  const DType dtype = *dtype_from_name(spec.at("dtype").get<std::string>());
  Tensor t = Tensor::zeros(dtype, spec.at("shape").get<Shape>());
  const auto values = spec.at("values").get<std::vector<double>>();
  auto* p = static_cast<std::byte*>(t.mutable_data());
  for (size_t i = 0; i < values.size(); ++i) {
    const double v = values[i];
    std::byte* q = p + i * dtype_size(dtype);
    const auto put = [q](auto x) { std::memcpy(q, &x, sizeof(x)); };
    switch (dtype) {
      case DType::F64: put(v); break;
      case DType::F32: put(static_cast<float>(v)); break;
      case DType::F16: put(f32_to_f16(static_cast<float>(v))); break;
      case DType::BF16: put(f32_to_bf16(static_cast<float>(v))); break;
      case DType::I64: put(static_cast<int64_t>(v)); break;
      case DType::I32: put(static_cast<int32_t>(v)); break;
      case DType::I16: put(static_cast<int16_t>(v)); break;
      case DType::U16: put(static_cast<uint16_t>(v)); break;
      case DType::I8: put(static_cast<int8_t>(v)); break;
      case DType::U8:
      case DType::Bool: put(static_cast<uint8_t>(v)); break;
    }
  }
  return t;
}

inline std::vector<std::byte> file_bytes(const std::string& path) {
  const auto b = read_file(path);
  std::vector<std::byte> out(b.size());
  if (!b.empty()) std::memcpy(out.data(), b.data(), b.size());
  return out;
}

inline std::vector<std::byte> to_bytes(std::string_view s) {
  std::vector<std::byte> out(s.size());
  if (!s.empty()) std::memcpy(out.data(), s.data(), s.size());
  return out;
}


}  // namespace pixood::test
