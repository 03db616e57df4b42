// PyTorch checkpoints (torch.save's zip format, PyTorch >= 1.6) read without executing any pickled code.
#pragma once
#include <cstddef>
#include <span>
#include <string>

#include "core/tensor.h"

namespace pixood {

// Returns the checkpoint's state dict as name -> tensor.
// - The state dict is the top-level dict when every value in it is a tensor; otherwise its "model", "state_dict" or
//   "teacher" entry (the first present, in that order) if that is a dict.
// - Every entry of the chosen dict must be a tensor with a str key: anything else (an int, a nested dict) is an error
//   naming the entry. DINOv2/DINOv3 checkpoints hold only tensors, and silently dropping entries could hide a wrong
//   file.
// - Storages are read once into owned, aligned buffers; contiguous tensors borrow from their storage's buffer (which
//   they keep alive, so a small view keeps its whole storage), non-contiguous ones are copied into contiguous form.
//   Copies may total the file's size plus 64 MiB (stride-0 views expand), beyond which loading fails.
// - The legacy (pre-1.6, non-zip) format and TorchScript archives are refused with an error saying what to do.
TensorMap read_pth(const std::string& path);
TensorMap parse_pth(std::span<const std::byte> bytes, const std::string& name_for_errors);

}  // namespace pixood
