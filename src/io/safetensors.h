// safetensors reader (mmapped, tensors borrowed) and writer, following the official format rules.
#pragma once
#include <cstddef>
#include <map>
#include <memory>
#include <span>
#include <string>

#include "core/tensor.h"

namespace pixood {

struct SafetensorsFile {
  TensorMap tensors;
  std::map<std::string, std::string> metadata;  // the optional "__metadata__" object
};

// Maps the file; tensors borrow its bytes and keep the mapping alive. Throws pixood::Error naming the file and key.
SafetensorsFile read_safetensors(const std::string& path);
// Parses a whole file held in `bytes`; tensors borrow from it and hold `keep_alive`. Tensors whose bytes are not
// aligned to their element size (a header length that is not a multiple of 8) are copied instead.
SafetensorsFile parse_safetensors(std::span<const std::byte> bytes, std::shared_ptr<const void> keep_alive,
                                  const std::string& name_for_errors);
// Writes the layout the official `safetensors` package writes, byte for byte: tensors sorted by descending element
// size then name, so each is aligned; header padded with spaces to a multiple of 8; "__metadata__" first, only when
// non-empty. Writes a temporary file and renames it over `path`.
void write_safetensors(const std::string& path, const TensorMap& tensors,
                       const std::map<std::string, std::string>& metadata = {});

}  // namespace pixood
