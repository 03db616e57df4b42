// A restricted unpickler for torch.save's data.pkl: builds plain values and tensor references, executes nothing.
#pragma once
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/tensor.h"

namespace pixood {

// What torch._utils._rebuild_tensor_v2 would build: a strided view of a storage saved as `data/<storage_key>`.
struct TensorRef {
  std::string storage_key;
  DType dtype = DType::F32;  // the storage's element type
  std::string location;      // "cpu", "cuda:0", ... (informational)
  int64_t storage_numel = 0;  // elements in the whole storage
  int64_t storage_offset = 0;  // in elements
  Shape size;
  std::vector<int64_t> stride;  // in elements
};

struct PickleValue {
  enum class Kind { None, Bool, Int, Float, Str, Bytes, Tuple, List, Dict, Tensor };
  using Ptr = std::shared_ptr<const PickleValue>;

  Kind kind = Kind::None;
  bool b = false;
  int64_t i = 0;
  double f = 0;
  std::string s;                             // Str (valid UTF-8) or Bytes
  std::vector<Ptr> items;                    // Tuple, List
  std::vector<std::pair<Ptr, Ptr>> entries;  // Dict, in insertion order; keys are Str or Int
  TensorRef tensor;                          // Tensor (also what a torch.nn.Parameter unpickles to)

  // The value stored under the string key `key` of a Dict, or nullptr.
  const PickleValue* find(std::string_view key) const;
};

std::string_view kind_name(PickleValue::Kind kind);

// Unpickles protocol 2-5 as torch.save writes it. Allowed globals: collections.OrderedDict,
// torch._utils._rebuild_tensor_v2, _rebuild_parameter, _rebuild_parameter_with_state, torch.<Type>Storage,
// torch.device; persistent ids only of the form ('storage', torch.<Type>Storage, key, location, numel). Any other
// global or opcode is refused with a pixood::Error naming it and `name_for_errors`. Values may be shared (a tensor
// saved twice); cycles are refused.
PickleValue::Ptr unpickle(std::span<const std::byte> bytes, const std::string& name_for_errors);

}  // namespace pixood
