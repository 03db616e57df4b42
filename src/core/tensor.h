// Tensor: a dtype, a shape (row-major, contiguous) and bytes that are either owned (64-byte aligned) or borrowed
// from something kept alive with them (an mmapped file). The container every loader and writer speaks.
#pragma once
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace pixood {

// U16 comes last so the earlier values keep their numbers.
enum class DType : uint8_t { F64, F32, F16, BF16, I64, I32, I16, I8, U8, Bool, U16 };

size_t dtype_size(DType dtype);
// Names as safetensors writes them: "F32", "BF16", "I64", "BOOL", ...
std::string_view dtype_name(DType dtype);
std::optional<DType> dtype_from_name(std::string_view name);
bool is_floating(DType dtype);

using Shape = std::vector<int64_t>;
std::string shape_str(const Shape& shape);
// Product of the dimensions; throws pixood::Error on a negative dimension or overflow.
int64_t shape_numel(const Shape& shape);

class Tensor {
 public:
  Tensor() = default;
  // Owning, zero-filled, 64-byte aligned.
  static Tensor zeros(DType dtype, Shape shape);
  // Borrowed: `data` must stay valid while `keep_alive` (or any copy of the tensor) lives.
  static Tensor borrow(DType dtype, Shape shape, const void* data, std::shared_ptr<const void> keep_alive);
  // Owning copy of float data.
  static Tensor from_f32(Shape shape, std::span<const float> values);

  DType dtype() const { return dtype_; }
  const Shape& shape() const { return shape_; }
  int rank() const { return static_cast<int>(shape_.size()); }
  // Dimension i (negative: from the end); a pixood::Error naming the shape when there is no such dimension.
  int64_t dim(int i) const;
  int64_t numel() const { return numel_; }
  size_t nbytes() const { return static_cast<size_t>(numel_) * dtype_size(dtype_); }
  bool empty() const { return data_ == nullptr; }

  const void* data() const { return data_; }
  // Writable only for owning tensors (throws for borrowed ones).
  void* mutable_data();
  template <class T>
  const T* data_as() const { return reinterpret_cast<const T*>(data_); }
  template <class T>
  T* mutable_data_as() { return static_cast<T*>(mutable_data()); }

  // Same bytes, new shape of equal element count.
  Tensor reshaped(Shape shape) const;
  // Rows [begin, end) of the first dimension, sharing the bytes (and their owner) with this tensor.
  Tensor slice_rows(int64_t begin, int64_t end) const;
  // Values converted to float32 (F64/F32/F16/BF16/integers); a fresh owning tensor.
  Tensor to_f32() const;
  // This tensor if it is already F32 (same bytes, no copy), else to_f32().
  Tensor as_f32() const;
  std::vector<float> to_f32_vector() const;

 private:
  DType dtype_ = DType::F32;
  Shape shape_;
  int64_t numel_ = 0;
  std::shared_ptr<const void> holder_;
  const std::byte* data_ = nullptr;
  bool owned_ = false;
};

// Name -> tensor, ordered by name (the order safetensors files list them in).
using TensorMap = std::map<std::string, Tensor>;

}  // namespace pixood
