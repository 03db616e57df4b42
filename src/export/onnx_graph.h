// A thin layer over the ONNX C++ library's GraphProto: named initializers (float32, float16, int64), nodes with
// attributes and graph inputs/outputs, with unique tensor names and each value's element type tracked, so the
// graph builders read as the computation they export.
#pragma once
#include <cstdint>
#include <map>
#include <string>
#include <variant>
#include <vector>

namespace onnx {
class GraphProto;
}

namespace pixood::onnx_export {

// Element types the exported graphs use (ONNX TensorProto_DataType values).
enum class Elem : int { F32 = 1, I64 = 7, Bool = 9, F16 = 10 };

using Dims = std::vector<int64_t>;

struct Attr {
  std::string name;
  std::variant<int64_t, float, std::string, std::vector<int64_t>> value;
};

class GraphBuilder {
 public:
  explicit GraphBuilder(onnx::GraphProto& graph) : g_(graph) {}

  // Graph inputs and outputs with static shapes.
  std::string input(const std::string& name, Elem type, const Dims& shape);
  void output(const std::string& value, Elem type, const Dims& shape);

  // Initializers. `type` F16 rounds the float values to nearest even (core/half.h).
  std::string constant(const std::string& hint, const std::vector<float>& values, const Dims& shape,
                       Elem type = Elem::F32);
  std::string scalar(const std::string& hint, float value, Elem type = Elem::F32);
  std::string constant_i64(const std::string& hint, const std::vector<int64_t>& values, const Dims& shape);
  std::string shape_const(const Dims& shape);  // an int64 [rank] tensor holding `shape`

  // One node; returns its output's name (`out` names it exactly when given, else a unique name from `hint`).
  std::string node(const std::string& op, const std::vector<std::string>& inputs, const std::vector<Attr>& attrs = {},
                   const std::string& hint = "", const std::string& out = "");
  // Nodes with several outputs.
  std::vector<std::string> node_n(const std::string& op, const std::vector<std::string>& inputs, int outputs,
                                  const std::vector<Attr>& attrs = {}, const std::string& hint = "");

  // Element type of a value (graph input, initializer or node output); the output type of a node is its first
  // input's unless the op says otherwise (Cast, comparisons, ReduceSum of Bool is not used).
  Elem type_of(const std::string& value) const;
  void set_type(const std::string& value, Elem type) { types_[value] = type; }

  // Shorthands.
  std::string add(const std::string& a, const std::string& b, const std::string& hint = "") { return node("Add", {a, b}, {}, hint); }
  std::string sub(const std::string& a, const std::string& b, const std::string& hint = "") { return node("Sub", {a, b}, {}, hint); }
  std::string mul(const std::string& a, const std::string& b, const std::string& hint = "") { return node("Mul", {a, b}, {}, hint); }
  std::string div(const std::string& a, const std::string& b, const std::string& hint = "") { return node("Div", {a, b}, {}, hint); }
  std::string matmul(const std::string& a, const std::string& b, const std::string& hint = "") { return node("MatMul", {a, b}, {}, hint); }
  std::string reshape(const std::string& x, const Dims& shape, const std::string& hint = "");
  std::string transpose(const std::string& x, const Dims& perm, const std::string& hint = "");
  // Cast to `type`; returns x itself when it already has that type.
  std::string cast(const std::string& x, Elem type, const std::string& hint = "");
  // Slice along one axis [begin, end).
  std::string slice(const std::string& x, int64_t axis, int64_t begin, int64_t end, const std::string& hint = "");

  size_t initializer_bytes() const { return initializer_bytes_; }

 private:
  std::string unique(const std::string& hint);

  onnx::GraphProto& g_;
  std::map<std::string, int> used_;
  std::map<std::string, Elem> types_;
  size_t initializer_bytes_ = 0;
};

}  // namespace pixood::onnx_export
