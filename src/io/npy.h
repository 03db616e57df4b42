// NumPy .npy arrays: read format versions 1.0, 2.0 and 3.0; write 1.0 (2.0 when the header needs it) like np.save.
#pragma once
#include <cstddef>
#include <memory>
#include <span>
#include <string>

#include "core/tensor.h"

namespace pixood {

// dtypes: <f8 <f4 <f2 <i8 <i4 <i2 |i1 |u1 <u2 |b1, C order only. Errors (pixood::Error, naming the file) for
// fortran_order True, big-endian, object or structured dtypes, a malformed header, truncated or trailing data.
// The tensor borrows the mapped file when its data is aligned (np.save aligns to 64 bytes) and copies otherwise.
Tensor read_npy(const std::string& path);
Tensor parse_npy(std::span<const std::byte> bytes, std::shared_ptr<const void> keep_alive,
                 const std::string& name_for_errors);
// Same bytes as np.save for the same array (numpy >= 1.24 header layout). BF16 has no NumPy dtype and is refused.
void write_npy(const std::string& path, const Tensor& tensor);

}  // namespace pixood
