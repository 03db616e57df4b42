// GraphBuilder: initializers, nodes and I/O on an onnx::GraphProto.
#include "export/onnx_graph.h"

#include <onnx/onnx_pb.h>

#include <cstring>

#include "core/check.h"
#include "core/half.h"

namespace pixood::onnx_export {

namespace {

void set_shape(onnx::ValueInfoProto& v, Elem type, const Dims& shape) {
  auto* t = v.mutable_type()->mutable_tensor_type();
  t->set_elem_type(static_cast<int>(type));
  auto* s = t->mutable_shape();
  for (int64_t d : shape) s->add_dim()->set_dim_value(d);
}

int64_t count(const Dims& shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

}  // namespace

std::string GraphBuilder::unique(const std::string& hint) {
  const std::string base = hint.empty() ? "t" : hint;
  const int n = used_[base]++;
  return n == 0 ? base : base + "_" + std::to_string(n);
}

std::string GraphBuilder::input(const std::string& name, Elem type, const Dims& shape) {
  PIXOOD_CHECK(used_[name]++ == 0, "onnx export: duplicate value name '{}'", name);
  set_shape(*g_.add_input(), type, shape);
  g_.mutable_input(g_.input_size() - 1)->set_name(name);
  types_[name] = type;
  return name;
}

void GraphBuilder::output(const std::string& value, Elem type, const Dims& shape) {
  auto* v = g_.add_output();
  v->set_name(value);
  set_shape(*v, type, shape);
}

std::string GraphBuilder::constant(const std::string& hint, const std::vector<float>& values, const Dims& shape,
                                   Elem type) {
  PIXOOD_CHECK(static_cast<int64_t>(values.size()) == count(shape), "onnx export: constant '{}' has {} values for {}",
               hint, values.size(), count(shape));
  PIXOOD_CHECK(type == Elem::F32 || type == Elem::F16, "onnx export: float constant '{}' of a non-float type", hint);
  const std::string name = unique(hint);
  onnx::TensorProto* t = g_.add_initializer();
  t->set_name(name);
  t->set_data_type(static_cast<int>(type));
  for (int64_t d : shape) t->add_dims(d);
  std::string raw;
  if (type == Elem::F32) {
    raw.resize(values.size() * sizeof(float));
    std::memcpy(raw.data(), values.data(), raw.size());
  } else {
    raw.resize(values.size() * sizeof(uint16_t));
    for (size_t i = 0; i < values.size(); ++i) {
      const uint16_t h = f32_to_f16(values[i]);
      std::memcpy(raw.data() + 2 * i, &h, 2);
    }
  }
  initializer_bytes_ += raw.size();
  t->set_raw_data(std::move(raw));  // raw_data is little-endian, as this machine
  types_[name] = type;
  return name;
}

std::string GraphBuilder::scalar(const std::string& hint, float value, Elem type) {
  return constant(hint, {value}, {}, type);
}

std::string GraphBuilder::constant_i64(const std::string& hint, const std::vector<int64_t>& values,
                                       const Dims& shape) {
  PIXOOD_CHECK(static_cast<int64_t>(values.size()) == count(shape), "onnx export: constant '{}' has {} values", hint,
               values.size());
  const std::string name = unique(hint);
  onnx::TensorProto* t = g_.add_initializer();
  t->set_name(name);
  t->set_data_type(static_cast<int>(Elem::I64));
  for (int64_t d : shape) t->add_dims(d);
  std::string raw(values.size() * sizeof(int64_t), '\0');
  std::memcpy(raw.data(), values.data(), raw.size());
  initializer_bytes_ += raw.size();
  t->set_raw_data(std::move(raw));
  types_[name] = Elem::I64;
  return name;
}

std::string GraphBuilder::shape_const(const Dims& shape) {
  return constant_i64("shape", shape, {static_cast<int64_t>(shape.size())});
}

std::vector<std::string> GraphBuilder::node_n(const std::string& op, const std::vector<std::string>& inputs,
                                              int outputs, const std::vector<Attr>& attrs, const std::string& hint) {
  onnx::NodeProto* n = g_.add_node();
  n->set_op_type(op);
  for (const std::string& in : inputs) n->add_input(in);
  std::vector<std::string> outs;
  for (int i = 0; i < outputs; ++i) {
    outs.push_back(unique(hint.empty() ? op : hint));
    n->add_output(outs.back());
  }
  // Node names = their first output's (unique) name: TensorRT names its layers after them, so precision
  // constraints can address e.g. "blocks.3.attn.softmax" (docs/deploy.md).
  n->set_name(outs.front());
  for (const Attr& a : attrs) {
    onnx::AttributeProto* p = n->add_attribute();
    p->set_name(a.name);
    if (const auto* i = std::get_if<int64_t>(&a.value)) {
      p->set_type(onnx::AttributeProto::INT);
      p->set_i(*i);
    } else if (const auto* f = std::get_if<float>(&a.value)) {
      p->set_type(onnx::AttributeProto::FLOAT);
      p->set_f(*f);
    } else if (const auto* s = std::get_if<std::string>(&a.value)) {
      p->set_type(onnx::AttributeProto::STRING);
      p->set_s(*s);
    } else {
      p->set_type(onnx::AttributeProto::INTS);
      for (int64_t v : std::get<std::vector<int64_t>>(a.value)) p->add_ints(v);
    }
  }
  // The element type of the outputs, for later casts.
  Elem t = inputs.empty() ? Elem::F32 : type_of(inputs[0]);
  if (op == "Cast") {
    for (const Attr& a : attrs)
      if (a.name == "to") t = static_cast<Elem>(std::get<int64_t>(a.value));
  } else if (op == "Less" || op == "LessOrEqual" || op == "Greater" || op == "GreaterOrEqual" || op == "Equal" ||
             op == "Not" || op == "And" || op == "Or" || op == "IsNaN") {
    t = Elem::Bool;
  } else if (op == "Where") {
    t = type_of(inputs.at(1));
  }
  for (const std::string& o : outs) types_[o] = t;
  return outs;
}

std::string GraphBuilder::node(const std::string& op, const std::vector<std::string>& inputs,
                               const std::vector<Attr>& attrs, const std::string& hint, const std::string& out) {
  std::string name = node_n(op, inputs, 1, attrs, hint).front();
  if (!out.empty()) {
    // Rename the output to the exact name asked for (a graph-level name such as "logits").
    PIXOOD_CHECK(used_[out]++ == 0, "onnx export: duplicate value name '{}'", out);
    g_.mutable_node(g_.node_size() - 1)->set_output(0, out);
    types_[out] = types_[name];
    name = out;
  }
  return name;
}

Elem GraphBuilder::type_of(const std::string& value) const {
  auto it = types_.find(value);
  PIXOOD_CHECK(it != types_.end(), "onnx export: unknown value '{}'", value);
  return it->second;
}

std::string GraphBuilder::reshape(const std::string& x, const Dims& shape, const std::string& hint) {
  return node("Reshape", {x, shape_const(shape)}, {}, hint.empty() ? x + "_r" : hint);
}

std::string GraphBuilder::transpose(const std::string& x, const Dims& perm, const std::string& hint) {
  return node("Transpose", {x}, {{"perm", perm}}, hint.empty() ? x + "_t" : hint);
}

std::string GraphBuilder::cast(const std::string& x, Elem type, const std::string& hint) {
  if (type_of(x) == type) return x;
  const char* suffix = type == Elem::F16 ? "_f16" : type == Elem::F32 ? "_f32" : "_cast";
  return node("Cast", {x}, {{"to", static_cast<int64_t>(type)}}, hint.empty() ? x + suffix : hint);
}

std::string GraphBuilder::slice(const std::string& x, int64_t axis, int64_t begin, int64_t end,
                                const std::string& hint) {
  return node("Slice",
              {x, constant_i64("starts", {begin}, {1}), constant_i64("ends", {end}, {1}), constant_i64("axes", {axis}, {1})},
              {}, hint.empty() ? x + "_s" : hint);
}

}  // namespace pixood::onnx_export
