// Tensor storage, dtype names and conversions to float32.
#include "core/tensor.h"

#include <cstdlib>
#include <cstring>
#include <limits>

#include "core/check.h"
#include "core/half.h"

namespace pixood {

size_t dtype_size(DType dtype) {
  switch (dtype) {
    case DType::F64:
    case DType::I64: return 8;
    case DType::F32:
    case DType::I32: return 4;
    case DType::F16:
    case DType::BF16:
    case DType::I16:
    case DType::U16: return 2;
    case DType::I8:
    case DType::U8:
    case DType::Bool: return 1;
  }
  return 0;
}

std::string_view dtype_name(DType dtype) {
  switch (dtype) {
    case DType::F64: return "F64";
    case DType::F32: return "F32";
    case DType::F16: return "F16";
    case DType::BF16: return "BF16";
    case DType::I64: return "I64";
    case DType::I32: return "I32";
    case DType::I16: return "I16";
    case DType::U16: return "U16";
    case DType::I8: return "I8";
    case DType::U8: return "U8";
    case DType::Bool: return "BOOL";
  }
  return "?";
}

std::optional<DType> dtype_from_name(std::string_view name) {
  for (DType d : {DType::F64, DType::F32, DType::F16, DType::BF16, DType::I64, DType::I32, DType::I16, DType::I8,
                  DType::U8, DType::Bool, DType::U16}) {
    if (dtype_name(d) == name) return d;
  }
  return std::nullopt;
}

bool is_floating(DType dtype) {
  return dtype == DType::F64 || dtype == DType::F32 || dtype == DType::F16 || dtype == DType::BF16;
}

std::string shape_str(const Shape& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i) s += ", ";
    s += std::to_string(shape[i]);
  }
  return s + "]";
}

int64_t shape_numel(const Shape& shape) {
  int64_t n = 1;
  for (int64_t d : shape) {
    PIXOOD_CHECK(d >= 0, "negative dimension in shape {}", shape_str(shape));
    PIXOOD_CHECK(d == 0 || n <= std::numeric_limits<int64_t>::max() / d, "shape {} overflows", shape_str(shape));
    n *= d;
  }
  return n;
}

int64_t Tensor::dim(int i) const {
  const int k = i < 0 ? i + rank() : i;
  PIXOOD_CHECK(k >= 0 && k < rank(), "a tensor of shape {} has no dimension {}", shape_str(shape_), i);
  return shape_[static_cast<size_t>(k)];
}

Tensor Tensor::zeros(DType dtype, Shape shape) {
  Tensor t;
  t.dtype_ = dtype;
  t.numel_ = shape_numel(shape);
  t.shape_ = std::move(shape);
  const size_t bytes = (t.nbytes() + 63) / 64 * 64;
  void* p = std::aligned_alloc(64, bytes == 0 ? 64 : bytes);
  PIXOOD_CHECK(p != nullptr, "out of memory allocating a tensor of {} bytes", bytes);
  std::memset(p, 0, bytes == 0 ? 64 : bytes);
  t.holder_ = std::shared_ptr<const void>(p, [](const void* q) { std::free(const_cast<void*>(q)); });
  t.data_ = static_cast<const std::byte*>(p);
  t.owned_ = true;
  return t;
}

Tensor Tensor::borrow(DType dtype, Shape shape, const void* data, std::shared_ptr<const void> keep_alive) {
  Tensor t;
  t.dtype_ = dtype;
  t.numel_ = shape_numel(shape);
  t.shape_ = std::move(shape);
  t.holder_ = std::move(keep_alive);
  t.data_ = static_cast<const std::byte*>(data);
  t.owned_ = false;
  return t;
}

Tensor Tensor::from_f32(Shape shape, std::span<const float> values) {
  Tensor t = zeros(DType::F32, std::move(shape));
  PIXOOD_CHECK(static_cast<int64_t>(values.size()) == t.numel(), "from_f32: {} values for shape {}", values.size(),
               shape_str(t.shape()));
  std::memcpy(t.mutable_data(), values.data(), values.size() * sizeof(float));
  return t;
}

void* Tensor::mutable_data() {
  PIXOOD_CHECK(owned_, "tensor is a read-only view of a file");
  return const_cast<std::byte*>(data_);
}

Tensor Tensor::reshaped(Shape shape) const {
  PIXOOD_CHECK(shape_numel(shape) == numel_, "cannot reshape {} to {}", shape_str(shape_), shape_str(shape));
  Tensor t = *this;
  t.shape_ = std::move(shape);
  return t;
}

Tensor Tensor::slice_rows(int64_t begin, int64_t end) const {
  PIXOOD_CHECK(rank() >= 1 && 0 <= begin && begin <= end && end <= shape_[0], "slice_rows [{}, {}) of {}", begin, end,
               shape_str(shape_));
  Tensor t = *this;
  t.shape_[0] = end - begin;
  t.numel_ = shape_numel(t.shape_);
  const int64_t row = shape_[0] == 0 ? 0 : numel_ / shape_[0];
  t.data_ = data_ + static_cast<size_t>(begin * row) * dtype_size(dtype_);
  return t;
}

Tensor Tensor::to_f32() const {
  Tensor out = zeros(DType::F32, shape_);
  float* o = out.mutable_data_as<float>();
  const int64_t n = numel_;
  switch (dtype_) {
    case DType::F32: std::memcpy(o, data_, nbytes()); break;
    case DType::F64: {
      const double* s = data_as<double>();
      for (int64_t i = 0; i < n; ++i) o[i] = static_cast<float>(s[i]);
      break;
    }
    case DType::F16: {
      const uint16_t* s = data_as<uint16_t>();
      for (int64_t i = 0; i < n; ++i) o[i] = f16_to_f32(s[i]);
      break;
    }
    case DType::BF16: {
      const uint16_t* s = data_as<uint16_t>();
      for (int64_t i = 0; i < n; ++i) o[i] = bf16_to_f32(s[i]);
      break;
    }
    case DType::I64: {
      const int64_t* s = data_as<int64_t>();
      for (int64_t i = 0; i < n; ++i) o[i] = static_cast<float>(s[i]);
      break;
    }
    case DType::I32: {
      const int32_t* s = data_as<int32_t>();
      for (int64_t i = 0; i < n; ++i) o[i] = static_cast<float>(s[i]);
      break;
    }
    case DType::I16: {
      const int16_t* s = data_as<int16_t>();
      for (int64_t i = 0; i < n; ++i) o[i] = static_cast<float>(s[i]);
      break;
    }
    case DType::U16: {
      const uint16_t* s = data_as<uint16_t>();
      for (int64_t i = 0; i < n; ++i) o[i] = static_cast<float>(s[i]);
      break;
    }
    case DType::I8: {
      const int8_t* s = data_as<int8_t>();
      for (int64_t i = 0; i < n; ++i) o[i] = static_cast<float>(s[i]);
      break;
    }
    case DType::U8:
    case DType::Bool: {
      const uint8_t* s = data_as<uint8_t>();
      for (int64_t i = 0; i < n; ++i) o[i] = static_cast<float>(s[i]);
      break;
    }
  }
  return out;
}

Tensor Tensor::as_f32() const { return dtype_ == DType::F32 ? *this : to_f32(); }

std::vector<float> Tensor::to_f32_vector() const {
  Tensor f = to_f32();
  const float* p = f.data_as<float>();
  return std::vector<float>(p, p + numel_);
}

}  // namespace pixood
